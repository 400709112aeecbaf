// Run folder: determinism of log.csv/best.json, resume after a stop, after a lost checkpoint and
// after SIGKILL of a real softgait-evolve process; config and genome errors; the CLI's one-line
// errors and eval of a run's best.json.
#include "softgait/evolve/run.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/version.h"
#include "softgait/evolve/voxel_robot.h"
#include "run_test_util.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;
namespace fs = std::filesystem;

namespace {

// Run the CLI; returns the exit status and the combined output.
std::pair<int, std::string> cli(const std::string& args) {
  const std::string cmd = std::string(SOFTGAIT_EVOLVE_EXE) + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[512];
  while (size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace

TEST(Run, SameSeedSameLogAndSerialEqualsThreads) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kSmallRunConfig);
  start_run(options(bundle, config, t / "a", 1));
  start_run(options(bundle, config, t / "b", 2));
  EXPECT_EQ(log_without_time(t / "a"), log_without_time(t / "b"));
  EXPECT_EQ(text(t / "a/best.json"), text(t / "b/best.json"));
  EXPECT_EQ(text(t / "a/events.jsonl"), text(t / "b/events.jsonl"));
  EXPECT_EQ(individuals_without_time(t / "a"), individuals_without_time(t / "b"));
  EXPECT_EQ(text(t / "a/genomes.jsonl"), text(t / "b/genomes.jsonl"));
  // 6 rows and a header; the switch to medlow happened at generation 5 and was logged.
  const std::string log = log_without_time(t / "a");
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 7);
  EXPECT_NE(log.find("\n5,gait,medlow,"), std::string::npos) << log;
  EXPECT_NE(log.find("\n4,gait,low,"), std::string::npos) << log;
  EXPECT_NE(log.find("\n3,properties,low,"), std::string::npos) << log;
  EXPECT_NE(text(t / "a/events.jsonl").find(R"("generation":5,"event":"mesh","from":"low","to":"medlow")"),
            std::string::npos);
  // Another seed, another run.
  RunOptions other = options(bundle, config, t / "c");
  other.overrides.seed = 99;
  start_run(other);
  EXPECT_NE(log_without_time(t / "a"), log_without_time(t / "c"));
  // The folder records seed, bundle hash, version and commit.
  const json::Json c = json::read(t / "c/config.json");
  EXPECT_EQ(c["seed"], 99);
  EXPECT_EQ(c["bundle_hash"], bundle_hash(read_bundle(bundle).manifest));
  EXPECT_EQ(c["version"], kVersion);
  EXPECT_EQ(c["commit"], build_commit());
  EXPECT_EQ(read_run_config(t / "c/config.json").commit, build_commit());
  EXPECT_EQ(c["ground_contact"], "coulomb");
  EXPECT_EQ(c["coulomb_contact_revision"], 3);
  EXPECT_EQ(c["nodal_damping_revision"], 1);
  // A folder written before a setting was recorded ran under that day's default: it is refused in
  // one line naming the key and the commit that began recording it, not read as today's.
  for (const auto& [key, since] : std::vector<std::pair<std::string, std::string>>{
           {"linear_solver", "ead739a"}, {"elasticity", "0d5d6e7"}, {"ground_contact", "208e535"}}) {
    json::Json old = c;
    old.erase(key);
    std::ofstream(t / "old.json") << old.dump();
    const std::string what = error_of([&] { read_run_config(t / "old.json"); });
    EXPECT_EQ(what.rfind(t / "old.json", 0), 0u) << what;
    EXPECT_NE(what.find("no \"" + key + "\": made by a softgait before commit " + since), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
    EXPECT_EQ(error_of([&] { read_settings_file(t / "old.json"); }), what);  // eval --config, replays
  }
  // The recorded runs in docs/results were made before: refused alike.
  const std::string shipped = std::string(SOFTGAIT_SOURCE_DIR) + "/docs/results/reference-2026-12-15/config.json";
  EXPECT_NE(error_of([&] { read_run_config(shipped); }).find("no \"linear_solver\""), std::string::npos);
  // Under "coulomb" without the revision a run ran the active set that gripped too hard, and with
  // revision 2 ADMM rounds that stalled at their cap: neither can go on as it ran, and each is
  // refused in one line naming the commit.
  const std::string since = all_model_revisions()[0].since;
  for (const int recorded : {0, 2}) {
    json::Json former = c;
    if (recorded == 0)
      former.erase("coulomb_contact_revision");
    else
      former["coulomb_contact_revision"] = recorded;
    std::ofstream(t / "former.json") << former.dump();
    try {
      read_run_config(t / "former.json");
      ADD_FAILURE() << "a Coulomb run of a former contact was read (revision " << recorded << ")";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(t / "former.json"), std::string::npos) << what;
      EXPECT_NE(what.find("ground_contact: \"coulomb\" was recorded without coulomb_contact_revision 3, by a "
                          "softgait before commit " + since),
                std::string::npos)
          << what;
      EXPECT_EQ(what.find('\n'), std::string::npos);
    }
  }
  // A config under a revised part without its revision is refused in one line that names the
  // setting, the revision key and the commit since which records carry it.
  auto expect_refused = [&](const json::Json& config, const std::string& name, const std::string& setting,
                            const ModelRevision& r) {
    std::ofstream(t / name) << config.dump();
    const std::string what = error_of([&] { read_run_config(t / name); });
    EXPECT_EQ(what.rfind(t / name, 0), 0u) << what;
    EXPECT_NE(what.find(setting + " was recorded without " + r.key + " " + std::to_string(r.revision) +
                        ", by a softgait before commit " + r.since),
              std::string::npos)
        << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
  };
  // Under "nodal" without the damping's revision a run was damped per tet (coarse meshes over-damped).
  json::Json per_tet_damping = c;
  per_tet_damping.erase("nodal_damping_revision");
  expect_refused(per_tet_damping, "per_tet_damping.json", "elasticity: \"nodal\"", all_model_revisions()[1]);
  // Under "cg" (and "nodal") without the iterated solve's revision the CG converged to another
  // answer (the body sank): refused; a "direct" or "auto" run does not carry it.
  EXPECT_FALSE(c.contains("iterated_solve_revision"));
  json::Json iterated = c;
  iterated["linear_solver"] = "cg";
  expect_refused(iterated, "iterated.json", "linear_solver: \"cg\" under elasticity: \"nodal\"", all_model_revisions()[2]);
  iterated["iterated_solve_revision"] = 1;
  std::ofstream(t / "iterated.json") << iterated.dump();
  EXPECT_EQ(read_run_config(t / "iterated.json").settings.sim.solver.linear, LinearSolve::Cg);
}

TEST(Run, ResumeGivesTheUninterruptedRun) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kSmallRunConfig);
  start_run(options(bundle, config, t / "whole"));

  RunOptions part = options(bundle, config, t / "part");
  part.stop_after = 2;
  RunSummary s = start_run(part);
  EXPECT_EQ(s.next_generation, 2);
  EXPECT_FALSE(s.finished);
  s = resume_run(t / "part", 2, {}, 3);  // 2 threads now: must not matter
  EXPECT_EQ(s.next_generation, 5);
  // Lose the newest checkpoint (a kill between the logs and the checkpoint): resume falls back
  // to checkpoint.prev.json and cuts log.csv and events.jsonl back to generation 4 (so the mesh
  // switch at 5 is run again after the fall-back).
  fs::remove(t / "part/checkpoint.json");
  s = resume_run(t / "part", 1);
  EXPECT_TRUE(s.finished);
  EXPECT_EQ(s.next_generation, 6);
  expect_same_run(t / "whole", t / "part");
  // A finished run resumes to nothing.
  EXPECT_EQ(resume_run(t / "part", 1).generations_run, 0);
}

// resume --generations extends a finished run to the run it would have been with that budget;
// resume --bundle finds a moved bundle (the same by its hash). Both are recorded.
TEST(Run, ResumeExtendsTheBudgetAndFollowsAMovedBundle) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kSmallRunConfig);
  start_run(options(bundle, config, t / "whole"));  // 6 generations
  RunOptions short_run = options(bundle, config, t / "short");
  short_run.overrides.generations = 4;
  EXPECT_TRUE(start_run(short_run).finished);
  EXPECT_EQ(error_of([&] { resume_run(t / "short", 1, {}, -1, {}, {"", 3LL, std::nullopt}); }),
            "resume: --generations 3: the run has done 4 generations, expected a larger budget");
  EXPECT_EQ(error_of([&] { resume_run(t / "short", 1, {}, -1, {}, {"", -1LL, std::nullopt}); }),
            "resume: generations: expected an integer in [0, 100000000], found -1");

  // Move the bundle: resume says where it was and how to go on.
  fs::rename(bundle, t / "moved.bundle");
  const std::string e = error_of([&] { resume_run(t / "short", 1); });
  EXPECT_NE(e.find("config.json: bundle: the run's bundle " + bundle + " is missing (moved?): give its place with "
                   "`softgait-evolve resume " + t / "short" + " --bundle PATH`"),
            std::string::npos)
      << e;
  // Another bundle is refused by its hash.
  std::string other = t / "other.bundle";
  {
    Bundle b = read_bundle(t / "moved.bundle");
    b.manifest.source_hash = content_hash("another model");
    write_bundle(other, b.manifest, b.densities);
  }
  EXPECT_NE(error_of([&] { resume_run(t / "short", 1, {}, -1, {}, {other, 6LL, std::nullopt}); })
                .find(other + ": this bundle hashes to "),
            std::string::npos);

  const RunSummary s = resume_run(t / "short", 1, {}, -1, {}, {t / "moved.bundle", 6LL, std::nullopt});
  EXPECT_EQ(s.next_generation, 6);
  EXPECT_EQ(log_without_time(t / "whole"), log_without_time(t / "short"));
  EXPECT_EQ(text(t / "whole/best.json"), text(t / "short/best.json"));
  const RunConfig rc = read_run_config(t / "short/config.json");
  EXPECT_EQ(rc.bundle, t / "moved.bundle");
  EXPECT_EQ(rc.settings.evolution.generations, 6);
  const std::string events = text(t / "short/events.jsonl");
  const std::string resumed = "{\"generation\":4,\"event\":\"resume\",\"bundle\":{\"from\":\"" + bundle +
                              "\",\"to\":\"" + t / "moved.bundle" + "\"},\"generations\":{\"from\":4,\"to\":6}}\n";
  const size_t at = events.find(resumed);
  ASSERT_NE(at, std::string::npos) << events;
  // The run's other events are the uninterrupted run's.
  EXPECT_EQ(text(t / "whole/events.jsonl"), std::string(events).erase(at, resumed.size()));
  EXPECT_EQ(resume_run(t / "short", 1).generations_run, 0);  // the new place is the recorded one now
}

TEST(Run, ARunMovedWithItsBundleFindsItByTheRelativePath) {
  TempDir t;
  fs::create_directories(t / "project/runs");
  const std::string bundle = write_voxel_bundle(t / "project/voxel.bundle"), config = write_config(t, kSmallRunConfig);
  RunOptions o = options(bundle, config, t / "project/runs/a");
  o.overrides.generations = 2;
  start_run(o);
  EXPECT_EQ(json::read(t / "project/runs/a/config.json")["bundle_relative"].get<std::string>(),
            "../../" + fs::path(bundle).filename().string());
  fs::rename(t / "project", t / "moved");
  const std::string moved_bundle = t / ("moved/" + fs::path(bundle).filename().string());
  EXPECT_EQ(read_run_config(t / "moved/runs/a/config.json").bundle, moved_bundle);
  const RunSummary s = resume_run(t / "moved/runs/a", 1, {}, -1, {}, {"", 3LL, std::nullopt});
  EXPECT_EQ(s.next_generation, 3);
  const RunConfig rc = read_run_config(t / "moved/runs/a/config.json");
  EXPECT_EQ(rc.recorded_bundle, moved_bundle);
  EXPECT_NE(text(t / "moved/runs/a/events.jsonl").find("\"bundle\":{\"from\":\"" + bundle + "\",\"to\":\"" + moved_bundle),
            std::string::npos);
}

TEST(Run, SigkilledProcessResumesToTheUninterruptedRun) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const std::string config = write_config(t, R"({
    "population": 4, "generations": 6, "generations_per_phase": 3, "steps": 40,
    "schedule": [ {"density": "low", "start_generation": 0} ] })");
  const std::string run = t / "killed";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::freopen("/dev/null", "w", stderr);
    ::execl(SOFTGAIT_EVOLVE_EXE, SOFTGAIT_EVOLVE_EXE, "run", bundle.c_str(), "--config", config.c_str(), "-o",
            run.c_str(), "--threads", "1", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Kill it once two generations are logged.
  long rows = 0;
  for (int i = 0; i < 60000 && rows < 3; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
    std::error_code ec;
    if (!fs::exists(run + "/log.csv", ec)) continue;
    const std::string log = read_file(run + "/log.csv");
    rows = std::count(log.begin(), log.end(), '\n');
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the child finished before it was killed";
  const json::Json cp = json::read(run + "/checkpoint.json");
  EXPECT_LT(cp["generation"].get<long long>(), 6);
  EXPECT_GE(cp["generation"].get<long long>(), 1);  // the kill may land between the logs and the checkpoint
  // Resume in a fresh process, as a user would.
  const auto [code, out] = cli("resume " + run + " --threads 2");
  EXPECT_EQ(code, 0) << out;
  start_run(options(bundle, config, t / "whole"));
  EXPECT_EQ(log_without_time(t / "whole"), log_without_time(run));
  EXPECT_EQ(text(t / "whole/best.json"), text(run + "/best.json"));
}

TEST(Run, ExistingFolderIsAnError) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kSmallRunConfig);
  fs::create_directories(t / "used");
  std::ofstream(t / "used/x") << "x";
  EXPECT_NE(error_of([&] { start_run(options(bundle, config, t / "used")); }).find("not empty"), std::string::npos);
  fs::create_directories(t / "empty");
  RunOptions o = options(bundle, config, t / "empty");
  o.overrides.generations = 1;
  EXPECT_EQ(start_run(o).next_generation, 1);  // an empty folder is fine
}

// A bundle without muscles (softgait-author tetra) has no gait to evolve: refused before the folder exists.
TEST(Run, ABundleWithoutMusclesIsRefused) {
  TempDir t;
  Manifest m;
  m.model_name = "voxel.obj";
  m.source_hash = content_hash("voxel quadruped");
  Density d;
  d.name = "low";
  d.tet = voxel_quadruped(1).mesh;
  d.surface = boundary_surface(d.tet);
  write_bundle(t / "bare.bundle", m, {d});
  const std::string config = write_config(t, R"({"population": 4, "generations": 2, "steps": 20,
                                                "schedule": [{"density": "low", "start_generation": 0}]})");
  EXPECT_EQ(error_of([&] { start_run(options(t / "bare.bundle", config, t / "run")); }),
            t / "bare.bundle" + ": density \"low\" has no muscles, so there is no gait to evolve (place them with "
                                "`softgait-author muscles BUNDLE SPEC`)");
  EXPECT_FALSE(fs::exists(t / "run"));
}

TEST(Run, ConfigErrorsNameTheFileAndTheKey) {
  TempDir t;
  auto err = [&](const std::string& body) {
    const std::string path = write_config(t, body);
    return error_of([&] { read_experiment(path); });
  };
  const std::string f = t / "exp.json";
  EXPECT_EQ(err(R"({"populaton": 40})"), f + ": populaton: unknown key");
  EXPECT_EQ(err(R"({"population": 1})"), f + ": population: expected an integer in [2, 100000], found 1");
  EXPECT_EQ(err(R"({"mode": "solo"})"),
            f + ": mode: is \"solo\", expected \"coevolution\", \"joint\", \"gait-only\" or \"properties-only\"");
  EXPECT_EQ(err(R"({"schedule": [{"density": "low", "start_generation": 0}, {"density": "med", "start_generation": 0}]})"),
            f + ": schedule[1].start_generation: expected a later start than the entry before");
  EXPECT_EQ(err(R"({"schedule": [{"density": "low", "start_generation": 0, "when": 2}]})"),
            f + ": schedule[0].when: unknown key");
  EXPECT_EQ(err(R"({"initial_properties": {"friction": 9}})").rfind(f + ": initial_properties.friction: expected a number in", 0), 0u);
  EXPECT_EQ(err(R"({"steps": 10.5})"), f + ": steps: expected an integer");
  EXPECT_EQ(err(R"({"linear_solver": "lu"})"), f + ": linear_solver: is \"lu\", expected \"auto\", \"cg\" or \"direct\"");
  EXPECT_EQ(err(R"({"elasticity": "hex"})"), f + ": elasticity: is \"hex\", expected \"tet\" or \"nodal\"");
  EXPECT_EQ(err(R"({"substeps": 4, "max_substeps": 2})"),
            f + ": max_substeps: is 2, expected 0 (no retry) or at least substeps (4)");
  EXPECT_EQ(err(R"({"muscle_model": "newtons"})"), f + ": muscle_model: is \"newtons\", expected \"stiffness\" or \"force\"");
  EXPECT_EQ(err(R"({"muscle_model": "force", "muscle_strength": 0.1})"),
            f + ": muscle_strength: is not used with muscle_model \"force\" (expected muscle_force)");
  EXPECT_EQ(err(R"({"muscle_force": 60})"),
            f + ": muscle_force: is not used with muscle_model \"stiffness\" (expected muscle_strength)");
  EXPECT_EQ(err(R"({"muscle_model": "force", "muscle_force": -1})").rfind(f + ": muscle_force: expected a number in", 0), 0u);
  // The muscle model and its one key round-trip.
  const ExperimentSettings force = parse_experiment(R"({"muscle_model": "force", "muscle_force": 42.5})", "x");
  EXPECT_EQ(force.sim.muscles.model, MuscleModel::Force);
  EXPECT_EQ(force.sim.muscles.force, 42.5);
  EXPECT_EQ(format_experiment(parse_experiment(format_experiment(force), "x")), format_experiment(force));
  // The shipped config is valid and holds the thesis's parameters.
  const ExperimentSettings shipped = read_experiment(std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/experiment.json");
  EXPECT_EQ(shipped.evolution.ga.population, 40);
  EXPECT_EQ(shipped.evolution.generations_per_phase, 10);
  EXPECT_EQ(shipped.evolution.ga.cull_fraction, 0.5);
  EXPECT_EQ(shipped.sim.steps, 8000);
  // The reference run's config is the same experiment on low only for 100 generations.
  const ExperimentSettings reference = read_experiment(std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/reference.json");
  EXPECT_EQ(reference.evolution.generations, 100);
  ASSERT_EQ(reference.evolution.schedule.size(), 1u);
  EXPECT_EQ(reference.evolution.schedule[0].density, "low");
  ExperimentSettings same = reference;
  same.evolution.generations = shipped.evolution.generations;
  same.evolution.schedule = shipped.evolution.schedule;
  EXPECT_EQ(format_experiment(same), format_experiment(shipped));
  // The first recorded reference run is kept with the experiment file it was made with, whose
  // Bullet contact of that day (no full correction, Bullet's contact test) is retired: refused in
  // one line naming the key and the commit to build. A config that sets the retired keys true
  // (today's only behaviour), as the run folders written since the switches existed do, reads as before.
  const std::string old_reference = std::string(SOFTGAIT_SOURCE_DIR) + "/docs/results/reference-2026-12-15/experiment.json";
  const std::string refused = error_of([&] { read_experiment(old_reference); });
  EXPECT_EQ(refused, old_reference + ": full_contact_correction: false (Bullet's contact of the first recorded runs) "
                                     "was retired after commit 7eb9000, expected true or no key (to reproduce such a "
                                     "run, build that commit)");
  EXPECT_NE(error_of([&] { parse_experiment(R"({"contact_on_solved_velocity": false})", "x"); }).find("retired"),
            std::string::npos);
  EXPECT_EQ(format_experiment(parse_experiment(R"({"full_contact_correction": true, "contact_on_solved_velocity": true})", "x")),
            format_experiment(ExperimentSettings{}));
  // The second recorded reference run, made before the damping systems were factored: all iterated.
  const ExperimentSettings cg_reference =
      read_experiment(std::string(SOFTGAIT_SOURCE_DIR) + "/docs/results/reference-2026-12-17/experiment.json");
  EXPECT_EQ(cg_reference.sim.solver.linear, LinearSolve::Cg);
  EXPECT_EQ(reference.sim.solver.linear, LinearSolve::Auto);
  ExperimentSettings same_solver = cg_reference;
  same_solver.sim.solver.linear = LinearSolve::Auto;
  EXPECT_EQ(format_experiment(same_solver), format_experiment(reference));
  EXPECT_EQ(parse_experiment(R"({"linear_solver": "direct"})", "x").sim.solver.linear, LinearSolve::Direct);
  // The element formulation and the ground contact: nodal and Coulomb unless asked, and they
  // round-trip.
  EXPECT_EQ(shipped.sim.elasticity, Elasticity::NodalBlend);
  EXPECT_EQ(shipped.sim.ground_contact, GroundContact::Coulomb);
  const ExperimentSettings tet = parse_experiment(R"({"elasticity": "tet", "ground_contact": "bullet"})", "x");
  EXPECT_EQ(tet.sim.elasticity, Elasticity::Tet);
  EXPECT_EQ(tet.sim.ground_contact, GroundContact::Bullet);
  EXPECT_EQ(parse_experiment(format_experiment(tet), "x").sim.elasticity, Elasticity::Tet);
  EXPECT_EQ(parse_experiment(format_experiment(tet), "x").sim.ground_contact, GroundContact::Bullet);
  EXPECT_EQ(parse_experiment(format_experiment(shipped), "x").sim.elasticity, Elasticity::NodalBlend);
  EXPECT_EQ(parse_experiment(format_experiment(shipped), "x").sim.ground_contact, GroundContact::Coulomb);
  // The recorded runs in docs/results were made before the elastic formulation or the ground
  // contact was recorded: their folders are refused, naming the commit (results.md names the
  // commit that made each).
  const std::string results = std::string(SOFTGAIT_SOURCE_DIR) + "/docs/results/";
  for (const char* run : {"reference", "reference-2026-12-22", "reference-2026-12-17", "reference-2026-12-15"})
    EXPECT_NE(error_of([&] { read_run_config(results + run + "/config.json"); }).find("made by a softgait before commit"),
              std::string::npos)
        << run;
  // Formatting round-trips, max_substeps too.
  const ExperimentSettings back = parse_experiment(format_experiment(shipped), "x");
  EXPECT_EQ(format_experiment(back), format_experiment(shipped));
  ExperimentSettings plain = shipped;
  plain.sim.max_substeps = 0;
  EXPECT_EQ(parse_experiment(format_experiment(plain), "x").sim.max_substeps, 0);
  // And the fall limit.
  plain.sim.limits.max_fall_g = 3.0;
  EXPECT_EQ(parse_experiment(format_experiment(plain), "x").sim.limits.max_fall_g, 3.0);
  EXPECT_EQ(shipped.sim.limits.max_fall_g, 2.0);
  // Absent, max_substeps is 16, or substeps where a config raises substeps above it (no retry).
  EXPECT_EQ(shipped.sim.max_substeps, 16);
  EXPECT_EQ(parse_experiment(R"({"substeps": 32})", "x").sim.max_substeps, 32);
  // Flags override the config.
  RunOptions o;
  o.config = write_config(t, kSmallRunConfig);
  o.overrides.seed = 5;
  o.overrides.steps = 12;
  o.overrides.generations = 3;
  const ExperimentSettings r = resolve_settings(o);
  EXPECT_EQ(r.evolution.seed, 5u);
  EXPECT_EQ(r.sim.steps, 12);
  EXPECT_EQ(r.evolution.generations, 3);
  EXPECT_EQ(r.evolution.ga.population, 4);
}

TEST(Run, EvalOfBestReproducesItsFitnessAndGenomeErrorsNameTheElement) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const std::string config = write_config(t, R"({"population": 4, "generations": 3, "steps": 30,
    "schedule": [{"density": "medlow", "start_generation": 0}]})");
  start_run(options(bundle, config, t / "r"));
  const json::Json best = json::read(t / "r/best.json");
  // RUN/best.json alone brings its density (not the bundle's first) and the run's settings.
  EvalOptions e;
  e.bundle = bundle;
  e.genome = t / "r/best.json";
  const EvalReport report = evaluate_genome(e);
  EXPECT_EQ(report.fitness, best["fitness"].get<double>());
  EXPECT_EQ(report.density, "medlow");
  EXPECT_EQ(report.steps, 30);
  EXPECT_EQ(report.density_from, t / "r/best.json");
  EXPECT_EQ(report.config_from, t / "r/config.json");
  EXPECT_EQ(report.recorded_fitness, best["fitness"].get<double>());
  EXPECT_NE(format_eval_report(report, false).find("density from " + t / "r/best.json" + ", settings from " +
                                                   t / "r/config.json"), std::string::npos);
  // Flags override both; a density the bundle lacks is named with the ones it has.
  e.density = "low";
  e.steps = 20;
  const EvalReport overridden = evaluate_genome(e);
  EXPECT_EQ(overridden.density, "low");
  EXPECT_EQ(overridden.steps, 20);
  EXPECT_EQ(overridden.density_from, "the command line");
  e.density = "max";
  EXPECT_EQ(error_of([&] { evaluate_genome(e); }), "bundle " + bundle + " has no density \"max\", expected one of: low, medlow");
  e.density = "low";
  e.steps = 30;
  // A genome with a muscle removed, or a renamed muscle, or a value out of bounds.
  json::Json g = best;
  g["gait"].erase(g["gait"].size() - 1);
  std::ofstream(t / "short.json") << g.dump();
  e.genome = t / "short.json";
  EXPECT_EQ(error_of([&] { evaluate_genome(e); }),
            t / "short.json" + ": gait: has 7 muscle waves, expected 8 (one per muscle of the bundle)");
  g = best;
  g["gait"][2]["muscle"] = "tail";
  std::ofstream(t / "renamed.json") << g.dump();
  e.genome = t / "renamed.json";
  EXPECT_EQ(error_of([&] { evaluate_genome(e); }), t / "renamed.json" + ": gait[2].muscle: is \"tail\", expected \"" +
                                                       best["gait"][2]["muscle"].get<std::string>() +
                                                       "\" (the bundle's muscle 2)");
  g = best;
  g["properties"]["damping"] = 5.0;
  std::ofstream(t / "stiff.json") << g.dump();
  e.genome = t / "stiff.json";
  EXPECT_EQ(error_of([&] { evaluate_genome(e); }).rfind(t / "stiff.json" + ": properties.damping: 5 is out of bounds", 0), 0u);
  // The stiffest, least damped material at one substep blows up; eval reports the retry and the
  // steps of the attempt it discarded, which a plain run without retries ends at.
  g = best;
  g["properties"] = {{"shear_modulus", 3.0e4}, {"poisson_ratio", 0.45}, {"damping", 0.005}, {"friction", 0.8}};
  std::ofstream(t / "corner.json") << g.dump();
  e.genome = t / "corner.json";
  e.config = write_config(t, R"({"steps": 30, "substeps": 1, "max_substeps": 8})", "one_substep.json");
  const EvalReport retried = evaluate_genome(e);
  EXPECT_EQ(retried.status, "ok") << retried.reason;
  EXPECT_TRUE(retried.retried);
  EXPECT_GT(retried.substeps, 1);
  e.config = write_config(t, R"({"steps": 30, "substeps": 1, "max_substeps": 0})", "no_retry.json");
  const EvalReport plain = evaluate_genome(e);
  ASSERT_EQ(plain.status, "diverged");
  EXPECT_EQ(plain.discarded_steps, 0);
  EXPECT_EQ(retried.discarded_steps, std::stol(plain.reason.substr(5))) << plain.reason;  // "step N: ..."
  EXPECT_NE(format_eval_report(retried, true).find("\"discarded_steps\":" + std::to_string(retried.discarded_steps)),
            std::string::npos);
}

TEST(Run, CommandLineErrorsAreOneLine) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const std::string bad = write_config(t, R"({"populaton": 40})", "bad.json");
  auto one_line = [](const std::string& s) { return std::count(s.begin(), s.end(), '\n') == 1; };
  auto [code, out] = cli("run " + bundle + " --config " + bad + " -o " + (t / "x"));
  EXPECT_NE(code, 0);
  EXPECT_EQ(out, "softgait-evolve: " + bad + ": populaton: unknown key\n");
  std::tie(code, out) = cli("run " + bundle + " --bogus");
  EXPECT_NE(code, 0);
  EXPECT_TRUE(one_line(out)) << out;
  EXPECT_EQ(out.rfind("softgait-evolve: ", 0), 0u) << out;
  std::tie(code, out) = cli("eval " + (t / "missing.bundle"));
  EXPECT_NE(code, 0);
  EXPECT_TRUE(one_line(out)) << out;
  EXPECT_NE(out.find("missing.bundle"), std::string::npos) << out;
  std::tie(code, out) = cli("eval " + bundle + " --muscles maybe");
  EXPECT_NE(code, 0);
  EXPECT_TRUE(one_line(out)) << out;
  // --print-config: the resolved settings as JSON, flags applied.
  std::tie(code, out) = cli("run " + bundle + " --seed 12 --steps 77 --print-config");
  EXPECT_EQ(code, 0) << out;
  const json::Json c = json::parse(out, "stdout");
  EXPECT_EQ(c["seed"], 12);
  EXPECT_EQ(c["steps"], 77);
  // eval --json on a random genome.
  std::tie(code, out) = cli("eval " + bundle + " --seed 3 --steps 20 --json");
  EXPECT_EQ(code, 0) << out;
  const json::Json r = json::parse(out, "stdout");
  EXPECT_TRUE(r["status"] == "ok" || r["status"] == "diverged");
  EXPECT_EQ(r["steps"], 20);
  // A flag is checked as its experiment key is, with the key's bounds, in one short line.
  for (const auto& [args, expected] : std::vector<std::pair<std::string, std::string>>{
           {"run " + bundle + " --steps 0 --print-config", "steps: expected an integer in [1, 100000000], found 0"},
           {"run " + bundle + " --steps 1000000000 --print-config", "steps: expected an integer in [1, 100000000]"},
           {"run " + bundle + " --generations -1 --print-config", "generations: expected an integer in [0, 100000000]"},
           {"run " + bundle + " --hours -1 --print-config", "hours: expected a number in ["},
           {"run " + bundle + " --seed -3 --print-config", "seed: expected an integer in [0, 9007199254740992]"},
           {"eval " + bundle + " --steps -5", "steps: expected an integer in [1, 100000000], found -5"},
           {"transfer " + bundle + " --seeds 1 --steps 0", "steps: expected an integer in [1, 100000000]"}}) {
    std::tie(code, out) = cli(args);
    EXPECT_NE(code, 0) << args;
    EXPECT_TRUE(one_line(out)) << out;
    EXPECT_EQ(out.rfind("softgait-evolve: the command line: ", 0), 0u) << args << ": " << out;
    EXPECT_NE(out.find(expected), std::string::npos) << args << ": " << out;
    EXPECT_LT(out.size(), 200u) << out;
  }
}

// A bundle's muscle scales hold for the elastic formulation they were calibrated for: a Problem
// under another one is refused with a line naming the manifest's element and both formulations.
TEST(Run, ABundleCalibratedForAnotherElasticityIsRefused) {
  TempDir t;
  const std::string dir = write_voxel_bundle(t);
  Bundle b = read_bundle(dir);
  b.manifest.calibration = MuscleCalibration{"linear", "medlow", "", 0.0, Elasticity::NodalBlend};
  SimSettings sim;
  sim.elasticity = Elasticity::Tet;
  EXPECT_EQ(error_of([&] { Problem(b, {"low"}, sim); }),
            dir + "/bundle.json: muscle_calibration.elasticity: the muscles are calibrated for \"nodal\", the experiment's "
            "elasticity is \"tet\" (expected the same: set the experiment's, or rebuild the bundle with "
            "softgait-author build --elasticity tet)");
  sim.elasticity = Elasticity::NodalBlend;
  EXPECT_NO_THROW(Problem(b, {"low"}, sim));
  // A bundle calibrated per tet (every bundle built before the nodal default) under the default.
  b.manifest.calibration->elasticity = Elasticity::Tet;
  EXPECT_EQ(error_of([&] { Problem(b, {"low"}, SimSettings{}); }),
            dir + "/bundle.json: muscle_calibration.elasticity: the muscles are calibrated for \"tet\", the experiment's "
            "elasticity is \"nodal\" (expected the same: set the experiment's, or rebuild the bundle with "
            "softgait-author build --elasticity nodal; bundles built before commit b9ba38c are calibrated per tet)");
}

// individuals.csv holds every member of every generation's active population (twice at the mesh
// switch), its best is log.csv's best, its simulated rows are log.csv's evaluations, bred members
// name parents of the previous generation, and genomes.jsonl gives each genome once, which
// re-evaluated gives the row's fitness.
TEST(Run, IndividualsCsvAgreesWithTheLogAndItsGenomesReproduceTheirFitness) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kSmallRunConfig);
  start_run(options(bundle, config, t / "r", 2));
  struct Row {
    long long generation, id, parent_a, parent_b;
    std::string phase, density, status, genome;
    bool simulated;
    double fitness;
  };
  std::vector<Row> rows;
  {
    std::istringstream in(text(t / "r/individuals.csv"));
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "generation,phase,density,id,parent_a,parent_b,simulated,fitness,distance,status,substeps,seconds,genome");
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
      ASSERT_EQ(f.size(), 13u) << line;
      rows.push_back({std::stoll(f[0]), std::stoll(f[3]), f[4].empty() ? -1 : std::stoll(f[4]),
                      f[5].empty() ? -1 : std::stoll(f[5]), f[1], f[2], f[9], f[12], f[6] == "1",
                      f[7].empty() ? kDivergedFitness : std::stod(f[7])});
      EXPECT_EQ(f[10].empty(), f[6] == "0") << line;  // substeps only for a simulation
      EXPECT_EQ(f[11].empty(), f[6] == "0") << line;  // seconds likewise
    }
  }
  const std::vector<LogRow> log = read_run_log(t / "r/log.csv");
  ASSERT_EQ(log.size(), 6u);
  std::map<std::string, json::Json> genomes;
  {
    std::istringstream in(text(t / "r/genomes.jsonl"));
    for (std::string line; std::getline(in, line);) {
      const json::Json g = json::parse(line, "genomes.jsonl");
      EXPECT_TRUE(genomes.emplace(g["genome"].get<std::string>(), g).second) << "twice: " << line;
    }
  }
  for (const LogRow& l : log) {
    long members = 0, simulated = 0;
    double best = -1e300;
    for (const Row& r : rows) {
      if (r.generation != l.generation) continue;
      EXPECT_EQ(r.phase, l.phase);
      simulated += r.simulated;
      if (r.density == l.density) {
        ++members;
        best = std::max(best, r.fitness);
      }
      EXPECT_TRUE(genomes.count(r.genome)) << r.genome;
      // A member bred in this generation (not one carried over from the one before, which keeps the
      // parents it was bred from) names parents of the generation before, in its population.
      auto in_previous = [&](long long id) {
        return std::any_of(rows.begin(), rows.end(), [&](const Row& q) {
          return q.generation == r.generation - 1 && q.id == id && q.phase == r.phase;
        });
      };
      if (r.parent_a >= 0 && !in_previous(r.id)) {
        for (long long p : {r.parent_a, r.parent_b})
          EXPECT_TRUE(in_previous(p) || l.phase != log[static_cast<size_t>(l.generation) - 1].phase)
              << "generation " << r.generation << " id " << r.id << " parent " << p;
      }
    }
    EXPECT_EQ(members, 4) << "generation " << l.generation;
    EXPECT_EQ(best, l.best) << "generation " << l.generation;
    EXPECT_EQ(simulated, l.evaluations) << "generation " << l.generation;
  }
  // The mesh switch at generation 5 lists the population on low, then on medlow.
  EXPECT_EQ(std::count_if(rows.begin(), rows.end(), [](const Row& r) { return r.generation == 5 && r.density == "low"; }), 4);
  // A bred member's genome, read back from genomes.jsonl, evaluates to its row's fitness.
  const auto bred = std::find_if(rows.begin(), rows.end(), [](const Row& r) { return r.simulated && r.parent_a >= 0; });
  ASSERT_NE(bred, rows.end());
  const std::string file = write_text(t / "bred.json", genomes.at(bred->genome).dump());
  EvalOptions e;
  e.bundle = bundle;
  e.genome = file;
  e.density = bred->density;
  e.config = t / "r/config.json";
  EXPECT_EQ(evaluate_genome(e).fitness, bred->fitness);
  json::Json tampered = genomes.at(bred->genome);
  tampered["genome"] = std::string(32, '0');
  e.genome = write_text(t / "tampered.json", tampered.dump());
  EXPECT_EQ(error_of([&] { evaluate_genome(e); }), e.genome + ": genome: is " + std::string(32, '0') +
                                                       ", but the genes hash to " + bred->genome +
                                                       ", expected the hash of these genes");
}
