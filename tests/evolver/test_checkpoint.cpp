// Checkpoints (evolver/run/checkpoint.cpp): the version 2 format round-trips (NaN and infinities
// too), every truncation and every single-bit flip is detected, a damaged newest checkpoint falls
// back to checkpoint.prev.json with one warning line, two damaged ones are a one-line error naming
// both, version 1 is still read; a full disk (RLIMIT_FSIZE, and a small tmpfs where mounting is
// allowed) ends the run with one error line and keeps the old checkpoint; a run whose individuals
// diverge (huge time step) completes and counts them; genomes at every corner of the bounds are
// ok or diverged, hand-edited ones beyond them are rejected, never a crash or a hang.
#include "checkpoint.h"

#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/resource.h>

#include <cmath>
#include <limits>
#include <map>

#include "run_test_util.h"
#include "softgait/error.h"
#include "softgait/evolve/material.h"
#include "softgait/json_reader.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

struct Fixture {
  TempDir t;
  std::string bundle = write_voxel_bundle(t / "voxel.bundle");
  std::string config = write_text(t / "exp.json", kSmallRunConfig);
  std::string hash = bundle_hash(read_bundle(bundle).manifest);
  // The uninterrupted run, the reference for every resumed one.
  std::string whole() {
    if (!fs::exists(t / "whole")) start_run(options(bundle, config, t / "whole"));
    return t / "whole";
  }
  // A run stopped after `generations` generations.
  std::string part(const std::string& name, long long generations) {
    RunOptions o = options(bundle, config, t / name);
    o.stop_after = generations;
    start_run(o);
    return t / name;
  }
};

void flip_byte(const std::string& path, size_t at) {
  std::string s = read_file(path);
  s.at(at) = static_cast<char>(s.at(at) ^ 0x10);
  write_text(path, s);
}

}  // namespace

TEST(Checkpoint, FormatRoundTripsIncludingNonFiniteNumbers) {
  Fixture f;
  const std::string run = f.part("part", 2);
  const std::string text = read_file(run + "/checkpoint.json");
  EXPECT_EQ(text.rfind("{\"format\":\"softgait-checkpoint\",\"version\":2,\"generation\":2,\"length\":", 0), 0u) << text.substr(0, 120);
  EXPECT_EQ(count_lines(text), 1);
  EXPECT_EQ(json::read(run + "/checkpoint.json")["generation"], 2);  // plain JSON for jq and friends
  EvolutionState s = parse_checkpoint(text, "cp", f.hash);
  EXPECT_EQ(format_checkpoint(s, f.hash), text);
  // A diverged simulation's distance can be NaN; JSON cannot say NaN, the checkpoint must.
  Evaluation e;
  e.fitness = -std::numeric_limits<double>::infinity();
  e.distance = std::numeric_limits<double>::quiet_NaN();
  e.diverged = true;
  e.reason = "step 3: non-finite node position";
  s.cache["nan-key"] = e;
  s.best.fitness = std::numeric_limits<double>::infinity();
  const EvolutionState back = parse_checkpoint(format_checkpoint(s, f.hash), "cp", f.hash);
  EXPECT_TRUE(std::isnan(back.cache.at("nan-key").distance));
  EXPECT_EQ(back.cache.at("nan-key").fitness, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(back.best.fitness, std::numeric_limits<double>::infinity());
  EXPECT_EQ(format_checkpoint(back, f.hash), format_checkpoint(s, f.hash));
}

TEST(Checkpoint, EveryTruncationAndEverySingleBitFlipIsDetected) {
  Fixture f;
  const std::string text = read_file(f.part("part", 2) + "/checkpoint.json");
  ASSERT_NO_THROW(parse_checkpoint(text, "cp", f.hash));
  long missed = 0;
  for (size_t n = 0; n < text.size(); ++n)
    if (error_of([&] { parse_checkpoint(text.substr(0, n), "cp", f.hash); }).empty()) ++missed;
  EXPECT_EQ(missed, 0) << "truncations read as a valid checkpoint";
  for (size_t i = 0; i < text.size(); ++i) {
    std::string bad = text;
    bad[i] = static_cast<char>(bad[i] ^ (1 << (i % 8)));
    if (error_of([&] { parse_checkpoint(bad, "cp", f.hash); }).empty()) ++missed;
  }
  EXPECT_EQ(missed, 0) << "bit flips read as a valid checkpoint";
  const std::string truncated = error_of([&] { parse_checkpoint(text.substr(0, text.size() / 2), "cp", f.hash); });
  EXPECT_NE(truncated.find("cp: truncated checkpoint"), std::string::npos) << truncated;
  std::string flipped = text;
  flipped[text.size() / 2] ^= 0x04;
  const std::string damaged = error_of([&] { parse_checkpoint(flipped, "cp", f.hash); });
  EXPECT_NE(damaged.find("cp: damaged checkpoint: state hashes to "), std::string::npos) << damaged;
}

TEST(Checkpoint, DamagedNewestFallsBackToPreviousWithOneWarningLine) {
  Fixture f;
  const std::string run = f.part("part", 3);
  flip_byte(run + "/checkpoint.json", read_file(run + "/checkpoint.json").size() / 2);
  const LoadedCheckpoint loaded = load_checkpoint(run, f.hash);
  EXPECT_EQ(loaded.state.generation, 2);
  EXPECT_EQ(loaded.file, run + "/checkpoint.prev.json");
  // The CLI prints the warning once, on one line, then finishes the run as if never damaged.
  const auto [code, out] = run_cli({"resume", run, "--threads", "1"});
  EXPECT_EQ(code, 0) << out;
  std::istringstream lines(out);
  std::string line, warning;
  while (std::getline(lines, line))
    if (line.find("warning") != std::string::npos) warning += line + "\n";
  EXPECT_EQ(count_lines(warning), 1) << out;
  EXPECT_NE(warning.find("softgait-evolve: warning: " + run + "/checkpoint.json: damaged checkpoint"), std::string::npos)
      << warning;
  EXPECT_NE(warning.find("resuming from checkpoint.prev.json (generation 2)"), std::string::npos) << warning;
  const std::string whole = f.whole();
  EXPECT_EQ(log_without_time(whole), log_without_time(run));
  EXPECT_EQ(read_file(whole + "/best.json"), read_file(run + "/best.json"));
  EXPECT_EQ(read_file(whole + "/events.jsonl"), read_file(run + "/events.jsonl"));
}

TEST(Checkpoint, BothDamagedIsOneErrorLineNamingBothFiles) {
  Fixture f;
  const std::string run = f.part("part", 3);
  flip_byte(run + "/checkpoint.json", 300);
  const std::string prev = read_file(run + "/checkpoint.prev.json");
  write_text(run + "/checkpoint.prev.json", prev.substr(0, prev.size() - 40));
  const auto [code, out] = run_cli({"resume", run, "--threads", "1"});
  EXPECT_NE(code, 0);
  EXPECT_EQ(count_lines(out), 1) << out;
  EXPECT_NE(out.find("softgait-evolve: no readable checkpoint: " + run + "/checkpoint.json: damaged checkpoint"),
            std::string::npos)
      << out;
  EXPECT_NE(out.find(run + "/checkpoint.prev.json: truncated checkpoint"), std::string::npos) << out;
  // Missing and damaged: still both named.
  fs::remove(run + "/checkpoint.json");
  const std::string e = error_of([&] { resume_run(run, 1); });
  EXPECT_NE(e.find(run + "/checkpoint.json: missing"), std::string::npos) << e;
  EXPECT_NE(e.find(run + "/checkpoint.prev.json: truncated"), std::string::npos) << e;
}

TEST(Checkpoint, NoCheckpointAtAllRestartsFromGenerationZero) {
  // A kill during generation 0 leaves config.json and empty logs but no checkpoint yet.
  Fixture f;
  const std::string run = f.part("part", 2);
  fs::remove(run + "/checkpoint.json");
  fs::remove(run + "/checkpoint.prev.json");
  std::vector<std::string> warnings;
  resume_run(run, 1, {}, -1, [&](const std::string& w) { warnings.push_back(w); });
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("no checkpoint yet"), std::string::npos) << warnings[0];
  EXPECT_EQ(log_without_time(f.whole()), log_without_time(run));
  EXPECT_EQ(read_file(f.whole() + "/best.json"), read_file(run + "/best.json"));
}

TEST(Checkpoint, Version1WithoutChecksumIsStillRead) {
  Fixture f;
  const std::string run = f.part("part", 2);
  // Version 1: the state's members at the top level after format and version, no checksum.
  const json::Json v2 = json::read(run + "/checkpoint.json");
  json::Json v1 = json::Json::object();
  v1["format"] = "softgait-checkpoint";
  v1["version"] = 1;
  for (const auto& [k, v] : v2["state"].items()) v1[k] = v;
  write_text(run + "/checkpoint.json", v1.dump() + "\n");
  fs::remove(run + "/checkpoint.prev.json");
  const LoadedCheckpoint loaded = load_checkpoint(run, f.hash);
  EXPECT_EQ(loaded.state.generation, 2);
  EXPECT_TRUE(loaded.warning.empty());
  resume_run(run, 1);
  EXPECT_EQ(log_without_time(f.whole()), log_without_time(run));
  // A future version is refused by name.
  std::string v3 = read_file(run + "/checkpoint.json");
  v3.replace(v3.find("\"version\":2"), 11, "\"version\":3");
  const std::string e = error_of([&] { parse_checkpoint(v3, "cp", f.hash); });
  EXPECT_NE(e.find("cp: checkpoint version 3, expected 1 or 2"), std::string::npos) << e;
}

namespace {

// Resume `run` in a child whose files may not grow beyond `limit` bytes (write() fails with EFBIG,
// as on a full disk); expects one error line naming `failing` and the old checkpoint untouched.
void expect_clean_full_disk_failure(Fixture& f, const std::string& run, rlim_t limit, const std::string& failing) {
  const std::string before = read_file(run + "/checkpoint.json");
  const std::string before_prev = read_file(run + "/checkpoint.prev.json");
  const auto [code, out] = run_cli({"resume", run, "--threads", "1"}, [limit] {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit r{limit, limit};
    ::setrlimit(RLIMIT_FSIZE, &r);
  });
  EXPECT_EQ(code, 1) << out;
  EXPECT_EQ(count_lines(out), 1) << out;
  EXPECT_NE(out.find("softgait-evolve: " + run + "/" + failing), std::string::npos) << out;
  EXPECT_NE(out.find("File too large"), std::string::npos) << out;
  EXPECT_EQ(read_file(run + "/checkpoint.json"), before);
  EXPECT_EQ(read_file(run + "/checkpoint.prev.json"), before_prev);
  EXPECT_NO_THROW(load_checkpoint(run, f.hash));
  for (const auto& e : fs::directory_iterator(run)) {
    const std::string name = e.path().filename().string();
    EXPECT_TRUE(name.find(".tmp-") == std::string::npos && name.find(".new") == std::string::npos)
        << "left behind: " << name;
  }
}

}  // namespace

TEST(Checkpoint, FullDiskKeepsTheOldCheckpointAndResumesOnceThereIsSpace) {
  Fixture f;
  const std::string run = f.part("part", 2);
  // The checkpoint grows every generation (the fitness cache): a limit just above the current one
  // lets the logs through and stops the next checkpoint. genomes.jsonl, appended before the
  // checkpoint, is larger still: a limit just above it stops its append first.
  expect_clean_full_disk_failure(f, run, static_cast<rlim_t>(fs::file_size(run + "/genomes.jsonl")) + 16,
                                 "genomes.jsonl: cannot append: File too large");
  // A folder from before individuals.csv and genomes.jsonl gets them, empty up to the checkpoint.
  fs::remove(run + "/individuals.csv");
  fs::remove(run + "/genomes.jsonl");
  const auto cp_size = static_cast<rlim_t>(fs::file_size(run + "/checkpoint.json"));
  expect_clean_full_disk_failure(f, run, cp_size + 16,
                                 "checkpoint.json: cannot write the new checkpoint (" + run +
                                     "/checkpoint.json.new: cannot write: File too large); the previous "
                                     "checkpoint is kept, resume once there is space");
  // A tiny limit stops the first file resume rewrites: log.csv, cut back to the checkpoint.
  expect_clean_full_disk_failure(f, run, 64, "log.csv: cannot write");
  // Space is back: the run resumes to the uninterrupted one.
  const auto [code, out] = run_cli({"resume", run, "--threads", "1"});
  EXPECT_EQ(code, 0) << out;
  EXPECT_EQ(log_without_time(f.whole()), log_without_time(run));
  EXPECT_EQ(read_file(f.whole() + "/best.json"), read_file(run + "/best.json"));
}

TEST(Checkpoint, FullTmpfsKeepsTheOldCheckpoint) {
  Fixture f;
  const std::string mnt = f.t / "tmpfs";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=2m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root): " << std::strerror(errno);
  struct Unmount {
    std::string dir;
    ~Unmount() { ::umount2(dir.c_str(), MNT_DETACH); }
  } unmount{mnt};
  const std::string run = mnt + "/run";
  {
    RunOptions o = options(f.bundle, f.config, run);
    o.stop_after = 2;
    start_run(o);
  }
  // Fill the file system to the last byte.
  {
    std::ofstream fill(mnt + "/fill", std::ios::binary);
    const std::string block(4096, 'x');
    while (fill.write(block.data(), block.size())) fill.flush();
  }
  {
    std::ofstream fill(mnt + "/fill", std::ios::binary | std::ios::app);
    while (fill.put('x')) fill.flush();
  }
  const std::string before = read_file(run + "/checkpoint.json");
  const auto [code, out] = run_cli({"resume", run, "--threads", "1"});
  EXPECT_EQ(code, 1) << out;
  EXPECT_EQ(count_lines(out), 1) << out;
  EXPECT_NE(out.find("No space left on device"), std::string::npos) << out;
  EXPECT_EQ(read_file(run + "/checkpoint.json"), before);
  EXPECT_NO_THROW(load_checkpoint(run, f.hash));
  fs::remove(mnt + "/fill");
  const auto [code2, out2] = run_cli({"resume", run, "--threads", "1"});
  EXPECT_EQ(code2, 0) << out2;
  EXPECT_EQ(log_without_time(f.whole()), log_without_time(run));
  EXPECT_EQ(read_file(f.whole() + "/best.json"), read_file(run + "/best.json"));
}

TEST(Checkpoint, RunWhoseIndividualsDivergeCompletesAndCountsThem) {
  // dt 0.5 s (the config allows up to 1 s) without retries: the explicit soft body blows up for
  // nearly everyone (with them, 16 substeps of 1/32 s hold the nodal body on the Coulomb ground).
  Fixture f;
  const std::string config = write_text(f.t / "diverge.json", R"({
    "mode": "coevolution", "population": 6, "generations": 4, "generations_per_phase": 2, "steps": 30,
    "dt": 0.5, "max_substeps": 0, "schedule": [ {"density": "low", "start_generation": 0} ] })");
  RunOptions o = options(f.bundle, config, f.t / "diverge");
  o.stop_after = 2;
  start_run(o);
  const auto [code, out] = run_cli({"resume", f.t / "diverge", "--threads", "2"});
  ASSERT_EQ(code, 0) << out;
  // log.csv's diverged column against events.jsonl's "diverged" events, generation by generation.
  std::istringstream log(read_file(f.t / "diverge/log.csv"));
  std::string line;
  std::getline(log, line);
  std::map<long long, long> logged;
  long total = 0, evaluations = 0;
  while (std::getline(log, line)) {
    std::vector<std::string> cols;
    std::istringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cols.push_back(c);
    ASSERT_EQ(cols.size(), 8u) << line;
    logged[std::stoll(cols[0])] = std::stol(cols[5]);
    total += std::stol(cols[5]);
    evaluations += std::stol(cols[6]);
  }
  EXPECT_EQ(logged.size(), 4u);
  EXPECT_GT(total, evaluations / 2) << "expected most individuals to diverge with dt 0.5";
  std::istringstream events(read_file(f.t / "diverge/events.jsonl"));
  long diverged_events = 0;
  while (std::getline(events, line)) {
    const json::Json e = json::parse(line, "events.jsonl");
    if (e.value("event", std::string()) != "diverged") continue;
    ++diverged_events;
    // Newly simulated diverged members of that generation (cached ones are counted in log.csv only).
    const long long g = e["generation"].get<long long>();
    EXPECT_EQ(e["ids"].size(), e["reasons"].size()) << line;
    EXPECT_LE(static_cast<long>(e["ids"].size()), logged[g]) << line;
    EXPECT_GT(e["ids"].size(), 0u) << line;
  }
  EXPECT_GT(diverged_events, 0);
  // The checkpoint carries the diverged individuals' cache entries and reads back.
  EXPECT_NO_THROW(load_checkpoint(f.t / "diverge", f.hash));
}

TEST(Checkpoint, GenomesAtTheBoundsAreOkOrDivergedAndBeyondThemRejected) {
  Fixture f;
  // best.json of a tiny run: a genome with the bundle's muscle names, to hand-edit.
  const json::Json genome = json::parse(read_file(f.part("part", 1) + "/best.json"), "best.json");
  const std::string huge_dt = write_text(f.t / "huge_dt.json", R"({ "dt": 1.0, "steps": 50 })");
  // Every corner of the property box, each with the fastest or the slowest gait at the extreme
  // duties, on the default and on a 1 s time step: ok or diverged, never a crash or a hang.
  long diverged = 0, ok = 0;
  for (int corner = 0; corner < 16; ++corner) {
    for (const bool big_dt : {false, true}) {
      json::Json g = genome;
      json::Json& p = g["properties"];
      p["shear_modulus"] = corner & 1 ? kShearModulusRange.hi : kShearModulusRange.lo;
      p["poisson_ratio"] = corner & 2 ? kPoissonRatioRange.hi : kPoissonRatioRange.lo;
      p["damping"] = corner & 4 ? kDampingRange.hi : kDampingRange.lo;
      p["friction"] = corner & 8 ? kFrictionRange.hi : kFrictionRange.lo;
      for (size_t i = 0; i < g["gait"].size(); ++i) {
        json::Json& w = g["gait"][i];
        w["period"] = (corner + i) % 2 ? 4.0 : 0.25;
        w["duty"] = (corner + i) % 3 ? 0.95 : 0.05;
        w["phase"] = i % 2 ? 0.0 : std::nextafter(w["period"].get<double>(), 0.0);
      }
      EvalOptions o;
      o.bundle = f.bundle;
      o.genome = write_text(f.t / "corner.json", g.dump(2));
      if (big_dt) o.config = huge_dt;
      else o.steps = 300;
      SCOPED_TRACE("corner " + std::to_string(corner) + (big_dt ? ", dt 1 s" : ""));
      const EvalReport r = evaluate_genome(o);
      EXPECT_TRUE(r.status == "ok" || r.status == "diverged") << r.status;
      (r.status == "diverged" ? diverged : ok) += 1;
      if (r.status == "ok") {
        EXPECT_TRUE(std::isfinite(r.fitness));
      }
    }
  }
  EXPECT_GT(diverged, 0) << "dt 1 s should make some diverge";
  EXPECT_GT(ok, 0);
  // Hand-edited genomes beyond the bounds (stiffness, Poisson ratio at the incompressible limit,
  // ...) never reach the simulator: `eval --genome` rejects them with one line naming the element.
  struct Case {
    const char* name;
    const char* element;
    std::function<void(json::Json&)> edit;
  };
  const std::vector<Case> cases = {
      {"shear_modulus 1e12", "properties.shear_modulus", [](json::Json& g) { g["properties"]["shear_modulus"] = 1e12; }},
      {"poisson_ratio 0.5", "properties.poisson_ratio", [](json::Json& g) { g["properties"]["poisson_ratio"] = 0.5; }},
      {"damping 0", "properties.damping", [](json::Json& g) { g["properties"]["damping"] = 0.0; }},
      {"period 1e-6", ".period", [](json::Json& g) { g["gait"][0]["period"] = 1e-6; }},
      {"phase 1e300", ".phase", [](json::Json& g) { g["gait"][0]["phase"] = 1e300; }},
  };
  for (const Case& c : cases) {
    json::Json g = genome;
    c.edit(g);
    const std::string path = write_text(f.t / "edited.json", g.dump(2));
    for (const std::string& cfg : {std::string(), huge_dt}) {
      std::vector<std::string> args{"eval", f.bundle, "--genome", path, "--json"};
      if (!cfg.empty()) args.insert(args.end(), {"--config", cfg});
      const auto [code, out] = run_cli(args, {}, std::chrono::seconds(120));
      SCOPED_TRACE(std::string(c.name) + (cfg.empty() ? "" : ", dt 1 s"));
      EXPECT_EQ(code, 1) << out;  // not -1 (a hang) or 128 + a signal (a crash)
      EXPECT_EQ(count_lines(out), 1) << out;
      EXPECT_NE(out.find(path + ": "), std::string::npos) << out;
      EXPECT_NE(out.find(c.element), std::string::npos) << out;
      EXPECT_NE(out.find("is out of bounds"), std::string::npos) << out;
    }
  }
}
