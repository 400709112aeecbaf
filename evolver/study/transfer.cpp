#include "softgait/evolve/transfer.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/parallel.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/ga.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/run.h"

namespace softgait::evolve {

namespace {

using json::Json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::uint64_t kMaxSeed = 1ULL << 53;  // as `eval --seed`
constexpr size_t kMaxSeeds = 100000;

std::string fmt(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

// A seed of a seed list: decimal digits only, at most kMaxSeed.
std::uint64_t parse_seed(const std::string& token, const std::string& list) {
  std::uint64_t v = 0;
  const char* end = token.data() + token.size();
  const auto [p, ec] = std::from_chars(token.data(), end, v);
  if (token.empty() || ec != std::errc() || p != end || v > kMaxSeed)
    throw Error("--seeds \"" + list + "\": \"" + token + "\" is not a seed, expected an integer in [0, 2^53]");
  return v;
}

std::string trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

// A number the checkpoint writes as text ("%.17g": exact, and nan or inf as the simulation left it;
// checkpoints of the first version wrote finite JSON numbers).
double number_of(const Json& row, json::Object& o, const std::string& key, const std::string& where) {
  if (row.contains(key) && row.at(key).is_number()) return o.number(key);
  const std::string text = o.string(key);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0') throw Error(where + ": " + key + ": \"" + text + "\" is not a number");
  return v;
}

// The checkpoint of a transfer writing `out`: every evaluation done so far, one JSON object a line
// after a first line {"key": K} that identifies the measurement's bundle, settings and nudge. Each
// evaluation is filed under its genome's identity ("seed:N", or "genome:" and the hash of the
// genome file's text), its density and whether it was nudged, so a run started again continues
// where the last one stopped, and one with more genomes or densities evaluates only those. It is
// kept after the CSV is written.
struct Checkpoint {
  struct Entry {
    Evaluation result;
    double cpu_seconds = 0;  // process CPU time of the entry's batch, per evaluation
  };
  std::string path, key, text;
  std::map<std::tuple<std::string, std::string, bool>, Entry> done;  // (genome identity, density, nudged)

  void load() {
    if (path.empty() || !std::filesystem::exists(path)) return;
    const std::string all = read_file(path);
    size_t line = 0, at = 0;
    while (at < all.size()) {
      const size_t end = all.find('\n', at);
      if (end == std::string::npos) break;  // a torn last line: written again below
      const std::string row = all.substr(at, end - at);
      ++line;
      const std::string where = path + ": line " + std::to_string(line);
      const Json j = json::parse(row, where);
      json::Object o(j, where, "");
      if (line == 1) {
        if (o.string("key") != key)
          throw Error(where + ": made with other settings (bundle, config, steps or nudge) or by another version, " +
                      "expected the same as this command's; delete the file to start over");
      } else {
        const std::string genome = o.string("genome");
        Entry e;
        e.result.fitness = number_of(j, o, "fitness", where);
        e.result.distance = number_of(j, o, "distance", where);
        e.result.diverged = o.boolean("diverged", false);
        e.result.reason = o.string("reason");
        e.result.substeps = static_cast<int>(o.integer("substeps", 0, 1 << 20));
        e.result.discarded_steps = static_cast<long>(o.integer("discarded_steps", 0, 1LL << 50));
        e.cpu_seconds = o.number("cpu_seconds");
        done[{genome, o.string("density"), o.boolean("nudged", false)}] = e;
      }
      o.finish();
      text += row + "\n";
      at = end + 1;
    }
  }
  const Entry* find(const std::string& genome, const std::string& density, bool nudged) const {
    auto it = done.find({genome, density, nudged});
    return it == done.end() ? nullptr : &it->second;
  }
  void add(const std::string& genome, const std::string& density, bool nudged, const Entry& e) {
    if (!done.emplace(std::make_tuple(genome, density, nudged), e).second) return;  // a genome given twice
    if (path.empty()) return;
    if (text.empty()) text = Json{{"key", key}}.dump() + "\n";  // one object a line
    Json row{{"genome", genome}, {"density", density}, {"nudged", nudged}, {"fitness", fmt("%.17g", e.result.fitness)},
             {"distance", fmt("%.17g", e.result.distance)}, {"diverged", e.result.diverged}, {"reason", e.result.reason},
             {"substeps", e.result.substeps}, {"discarded_steps", e.result.discarded_steps},
             {"cpu_seconds", e.cpu_seconds}};
    text += row.dump() + "\n";
  }
  void save() const {
    if (!path.empty()) write_file_atomic(path, text);
  }
};

// Steps of the run that counts: simulate() words a divergence "step N: why".
long steps_done(const Evaluation& e, long steps) {
  if (!e.diverged) return steps;
  long n = 0;
  const char* s = e.reason.data() + 5;
  if (e.reason.rfind("step ", 0) != 0 || std::from_chars(s, e.reason.data() + e.reason.size(), n).ec != std::errc())
    return 0;
  return n;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

Json number_or_null(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

DivergedKind diverged_kind(const std::string& reason) {
  // simulate.cpp: "centre of mass at height ... falling at up to G g", with " (faster than L g:
  // numerical)" appended when the fall was too fast to be the body giving way.
  const bool sank = reason.find("centre of mass at height") != std::string::npos;
  return sank && reason.find(": numerical)") == std::string::npos ? DivergedKind::Collapse : DivergedKind::Numerical;
}

TransferRow compare_to_reference(const std::vector<Evaluation>& runs, const std::vector<Evaluation>& reference,
                                 bool chaos) {
  if (runs.size() != reference.size())
    throw Error("transfer: " + std::to_string(runs.size()) + " runs against " + std::to_string(reference.size()) +
                " reference runs, expected one per genome on both sides");
  TransferRow row;
  row.chaos = chaos;
  row.genomes = static_cast<long>(runs.size());
  // fitness is the distance when ok and kDivergedFitness, below any distance, when diverged.
  std::vector<double> a, b, values;
  for (size_t i = 0; i < runs.size(); ++i) {
    const Evaluation& r = runs[i];
    const Evaluation& ref = reference[i];
    a.push_back(r.diverged ? kDivergedFitness : r.distance);
    b.push_back(ref.diverged ? kDivergedFitness : ref.distance);
    if (r.diverged) {
      ++row.diverged;
      ++(diverged_kind(r.reason) == DivergedKind::Collapse ? row.collapsed : row.numerical);
    }
    if (r.diverged || ref.diverged || !(ref.distance > 0)) continue;
    values.push_back(chaos ? std::fabs(r.distance - ref.distance) / ref.distance : r.distance / ref.distance);
  }
  row.spearman = spearman(a, b);
  row.median = median(values);
  row.compared = static_cast<long>(values.size());
  return row;
}

std::vector<std::uint64_t> parse_seed_list(const std::string& text) {
  std::vector<std::uint64_t> seeds;
  if (trim(text) == "none") return seeds;
  if (trim(text).empty()) throw Error("--seeds: empty, expected a seed list like 1-24 or 1,3,7-9, or none");
  std::set<std::uint64_t> seen;
  size_t start = 0;
  for (;;) {
    const size_t comma = text.find(',', start);
    const std::string token = trim(text.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (token.empty())
      throw Error("--seeds \"" + text + "\": an empty item, expected a seed list like 1-24 or 1,3,7-9");
    const size_t dash = token.find('-');
    const std::uint64_t lo = parse_seed(trim(token.substr(0, dash)), text);
    const std::uint64_t hi = dash == std::string::npos ? lo : parse_seed(trim(token.substr(dash + 1)), text);
    if (hi < lo) throw Error("--seeds \"" + text + "\": range " + token + " is reversed, expected low-high");
    if (hi - lo >= kMaxSeeds || seeds.size() + (hi - lo) >= kMaxSeeds)
      throw Error("--seeds \"" + text + "\": more than " + std::to_string(kMaxSeeds) + " seeds");
    for (std::uint64_t s = lo;; ++s) {
      if (!seen.insert(s).second)
        throw Error("--seeds \"" + text + "\": seed " + std::to_string(s) + " is listed twice, expected each once");
      seeds.push_back(s);
      if (s == hi) break;
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return seeds;
}

namespace {

// The densities to measure (--densities, or all of the bundle's), each once and in the bundle, and
// the reference among them.
std::vector<std::string> measured_densities(const Bundle& bundle, const TransferOptions& o, std::string* reference) {
  std::vector<std::string> available;
  for (const Density& d : bundle.densities) available.push_back(d.name);
  std::vector<std::string> densities = o.densities.empty() ? available : o.densities;
  for (size_t i = 0; i < densities.size(); ++i) {
    if (std::find(available.begin(), available.end(), densities[i]) == available.end())
      throw Error(o.bundle + ": no density \"" + densities[i] + "\", expected one of: " + join(available));
    if (std::find(densities.begin(), densities.begin() + static_cast<long>(i), densities[i]) !=
        densities.begin() + static_cast<long>(i))
      throw Error("--densities: \"" + densities[i] + "\" is listed twice, expected each once");
  }
  *reference = o.reference.empty() ? densities.back() : o.reference;
  if (std::find(densities.begin(), densities.end(), *reference) == densities.end())
    throw Error("--reference \"" + *reference + "\": not among the densities measured (" + join(densities) +
                "), expected one of them");
  return densities;
}

// The reference's muscle names, which every measured density must share (so a genome runs on all).
std::vector<std::string> shared_muscles(const Bundle& bundle, const std::vector<std::string>& densities,
                                        const std::string& reference, const std::string& bundle_dir) {
  auto muscle_names = [&](const std::string& density) {
    std::vector<std::string> names;
    for (const Muscle& m : bundle.density(density).muscles) names.push_back(m.name);
    return names;
  };
  const std::vector<std::string> muscles = muscle_names(reference);
  for (const std::string& d : densities)
    if (muscle_names(d) != muscles)
      throw Error(bundle_dir + ": density \"" + d + "\" has other muscles than \"" + reference + "\" (" +
                  std::to_string(muscle_names(d).size()) + " vs " + std::to_string(muscles.size()) +
                  "), expected the same muscles in the same order, so that a genome runs on both");
  return muscles;
}

// The genomes measured: `eval --seed` draws of the seeds, then the genome files. `names` are the
// report's (seed:N or the path), `identities` the checkpoint's (seed:N or genome:<hash of the file>).
std::vector<Candidate> measured_genomes(const TransferOptions& o, const std::vector<std::string>& muscles,
                                        std::vector<std::string>& names, std::vector<std::string>& identities) {
  std::vector<Candidate> batch;
  for (const std::uint64_t seed : o.seeds) {
    batch.push_back(eval_seed_candidate(seed, muscles.size()));
    names.push_back("seed:" + std::to_string(seed));
    identities.push_back(names.back());
  }
  for (const std::string& path : o.genomes) {
    const Genome g = read_genome(path, muscles);
    batch.push_back({g.gait, g.properties});
    names.push_back(path);
    identities.push_back("genome:" + content_hash(read_file(path)));
  }
  return batch;
}

// The options checked before anything is read: fail now, not after the evaluations.
void check_options(const TransferOptions& o) {
  if (o.seeds.empty() && o.genomes.empty()) throw Error("transfer: no genomes, expected --seeds or --genome");
  if (const std::string e = thread_request_error(o.threads); !e.empty()) throw Error("--threads: " + e);
  if (!std::isfinite(o.nudge) || std::fabs(o.nudge) > 1)
    throw Error("--nudge " + fmt("%g", o.nudge) + ": expected a shift in m within [-1, 1]");
  if (!o.out.empty()) {
    const std::filesystem::path dir = std::filesystem::path(o.out).parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir))
      throw Error("-o " + o.out + ": folder " + dir.string() + " does not exist, expected an existing folder");
  }
}

// A SerialEvaluator for 1 thread, else a ThreadEvaluator (0: one per usable CPU); never MPI.
std::unique_ptr<Evaluator> local_evaluator(int threads) {
  if (threads == 1) return std::make_unique<SerialEvaluator>();
  return std::make_unique<ThreadEvaluator>(threads);
}

// The checkpoint beside `out` as loaded (none without `out`); its key names the bundle, the
// simulation settings and the nudge.
Checkpoint open_checkpoint(const TransferOptions& o, const Bundle& bundle, const SimSettings& sim) {
  Checkpoint checkpoint;
  if (o.out.empty()) return checkpoint;
  checkpoint.path = o.out + ".checkpoint";
  ExperimentSettings identity;
  identity.sim = sim;
  std::string key = bundle_hash(bundle.manifest) + "\n" + format_experiment(identity) + "\n" + fmt("%.17g", o.nudge);
  for (const ModelRevision& r : model_revisions(sim))  // their results changed at each revision
    key += "\n" + std::string(r.key) + " " + std::to_string(r.revision);
  checkpoint.key = content_hash(key);
  checkpoint.load();
  return checkpoint;
}

// The genomes measured and where their evaluations run and are kept.
struct Work {
  const std::vector<Candidate>& batch;
  const std::vector<std::string>& identities;  // per genome, its checkpoint entries' name
  Evaluator& evaluator;
  Checkpoint& checkpoint;
};

// Every genome on `density` (the ones the checkpoint lacks in batches of one per worker, each
// batch checkpointed), and the process CPU time (every thread's) per evaluation.
std::vector<Evaluation> run_batch(Work& w, const Problem& p, const std::string& density, bool is_nudged,
                                  double* cpu_seconds) {
  std::vector<size_t> missing;
  for (size_t g = 0; g < w.batch.size(); ++g)
    if (!w.checkpoint.find(w.identities[g], density, is_nudged)) missing.push_back(g);
  const size_t chunk = static_cast<size_t>(std::max(1, w.evaluator.workers()));
  for (size_t a = 0; a < missing.size(); a += chunk) {
    std::vector<Candidate> part;
    for (size_t k = a; k < std::min(missing.size(), a + chunk); ++k) part.push_back(w.batch[missing[k]]);
    const std::clock_t c0 = std::clock();
    const std::vector<Evaluation> out = w.evaluator.evaluate(p, density, part);
    const double each = double(std::clock() - c0) / CLOCKS_PER_SEC / double(part.size());
    for (size_t k = 0; k < part.size(); ++k)
      w.checkpoint.add(w.identities[missing[a + k]], density, is_nudged, {out[k], each});
    w.checkpoint.save();
  }
  std::vector<Evaluation> out;
  double cpu = 0;
  for (size_t g = 0; g < w.batch.size(); ++g) {
    const Checkpoint::Entry* e = w.checkpoint.find(w.identities[g], density, is_nudged);
    out.push_back(e->result);
    cpu += e->cpu_seconds;
  }
  *cpu_seconds = cpu / double(w.batch.size());
  return out;
}

// The progress line of a row done, the `index`th of `total`.
void tell(const TransferOptions& o, const TransferRow& row, size_t index, size_t total) {
  if (!o.progress) return;
  char b[256];
  std::snprintf(b, sizeof b, ": %ld runs, %.3g CPU s each, %ld diverged (%zu/%zu)", row.genomes, row.cpu_seconds,
                row.diverged, index + 1, total);
  o.progress("transfer: " + row.density + (row.chaos ? " nudged " + fmt("%g", o.nudge) + " m" : "") + b);
}

// Appends each genome's run on `density` to the report's evaluations.
void record(TransferReport& report, const std::string& density, bool is_nudged, const std::vector<Evaluation>& runs,
            const SimSettings& sim) {
  for (size_t g = 0; g < runs.size(); ++g) {
    TransferEvaluation e;
    e.genome = report.genomes[g];
    e.density = density;
    e.nudged = is_nudged;
    e.result = runs[g];
    e.steps_done = steps_done(runs[g], sim.steps);
    e.sim_seconds = double(e.steps_done) * sim.dt;
    report.evaluations.push_back(e);
  }
}

// Every density on `problem`, then the reference on `chaos_problem`, each compared to the
// reference: fills the report's rows, chaos row and evaluations.
void measure(Work& w, const Problem& problem, const Problem& chaos_problem, const std::vector<std::string>& densities,
             const SimSettings& sim, const TransferOptions& o, TransferReport& report) {
  const std::string& reference = report.reference;
  const size_t total = densities.size() + 1;
  // The reference first, so that every other density can be compared as soon as it is done.
  std::vector<std::vector<Evaluation>> runs(densities.size());
  const size_t ref_index =
      static_cast<size_t>(std::find(densities.begin(), densities.end(), reference) - densities.begin());
  std::vector<size_t> order{ref_index};
  for (size_t i = 0; i < densities.size(); ++i)
    if (i != ref_index) order.push_back(i);
  report.rows.resize(densities.size());
  for (size_t k = 0; k < order.size(); ++k) {
    const size_t i = order[k];
    double cpu = 0;
    runs[i] = run_batch(w, problem, densities[i], false, &cpu);
    TransferRow& row = report.rows[i];
    row = compare_to_reference(runs[i], runs[ref_index], false);
    row.density = densities[i];
    row.vertices = problem.model(densities[i]).vertex_count();
    row.cpu_seconds = cpu;
    tell(o, row, k, total);
  }
  double chaos_cpu = 0;
  const std::vector<Evaluation> chaos_runs = run_batch(w, chaos_problem, reference, true, &chaos_cpu);
  report.chaos = compare_to_reference(chaos_runs, runs[ref_index], true);
  report.chaos.density = reference;
  report.chaos.vertices = chaos_problem.model(reference).vertex_count();
  report.chaos.cpu_seconds = chaos_cpu;
  tell(o, report.chaos, total - 1, total);

  for (size_t i = 0; i < densities.size(); ++i) record(report, densities[i], false, runs[i], sim);
  record(report, reference, true, chaos_runs, sim);
}

}  // namespace

TransferReport run_transfer(const TransferOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  check_options(o);
  const Bundle bundle = read_bundle(o.bundle);
  std::string reference;
  const std::vector<std::string> densities = measured_densities(bundle, o, &reference);

  const SimSettings sim = settings_with_steps(o.config, o.steps).sim;
  // The genomes and muscles first: a typo fails before any mesh is compiled.
  const std::vector<std::string> muscles = shared_muscles(bundle, densities, reference, o.bundle);

  TransferReport report;
  report.bundle = o.bundle;
  report.reference = reference;
  report.steps = sim.steps;
  report.nudge = o.nudge;
  std::vector<std::string> identities;  // per genome, its checkpoint entries' name
  const std::vector<Candidate> batch = measured_genomes(o, muscles, report.genomes, identities);

  const Problem problem(bundle, densities, sim);
  SimSettings nudged = sim;
  nudged.start_offset = Vec3{o.nudge, 0, 0};
  const Problem chaos_problem(bundle, {reference}, nudged);
  const std::unique_ptr<Evaluator> evaluator = local_evaluator(o.threads);
  Checkpoint checkpoint = open_checkpoint(o, bundle, sim);
  Work work{batch, identities, *evaluator, checkpoint};
  measure(work, problem, chaos_problem, densities, sim, o, report);

  report.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!o.out.empty()) {
    write_file_atomic(o.out, format_transfer_csv(report));
  }
  return report;
}

std::string format_transfer_csv(const TransferReport& r) {
  std::string out = "genome,density,nudge,distance,status,reason,substeps,discarded_steps,steps_done,sim_seconds\n";
  for (const TransferEvaluation& e : r.evaluations) {
    out += csv_field(e.genome) + "," + csv_field(e.density) + "," + fmt("%.10g", e.nudged ? r.nudge : 0.0) + "," +
           fmt("%.17g", e.result.distance) + "," + (e.result.diverged ? "diverged" : "ok") + "," +
           csv_field(e.result.reason) + "," + std::to_string(e.result.substeps) + "," +
           std::to_string(e.result.discarded_steps) + "," + std::to_string(e.steps_done) + "," +
           fmt("%.17g", e.sim_seconds) + "\n";
  }
  return out;
}

std::string format_transfer_report(const TransferReport& r, bool as_json) {
  if (as_json) {
    auto row_json = [](const TransferRow& row) {
      Json o = Json::object();
      o["density"] = row.density;
      o["vertices"] = row.vertices;
      o["genomes"] = row.genomes;
      o["spearman"] = row.spearman;
      o[row.chaos ? "median_relative_change" : "median_ratio"] = number_or_null(row.median);
      o["compared"] = row.compared;
      o["diverged"] = row.diverged;
      o["collapsed"] = row.collapsed;
      o["numerical"] = row.numerical;
      o["cpu_seconds_per_evaluation"] = row.cpu_seconds;
      return o;
    };
    Json o = Json::object();
    o["bundle"] = r.bundle;
    o["reference"] = r.reference;
    o["steps"] = r.steps;
    o["genomes"] = r.genomes;
    Json rows = Json::array();
    for (const TransferRow& row : r.rows) rows.push_back(row_json(row));
    o["densities"] = rows;
    Json chaos = row_json(r.chaos);
    chaos["nudge"] = r.nudge;
    o["chaos"] = chaos;
    o["wall_seconds"] = r.wall_seconds;
    return o.dump() + "\n";
  }
  std::string out = "transfer of " + std::to_string(r.genomes.size()) + " genomes, " + std::to_string(r.steps) +
                    " steps, to " + r.reference + " (" + r.bundle + ")\n\n";
  out += "| density | vertices | Spearman vs " + r.reference +
         " | median ratio (n) | diverged (collapse/numerical) | CPU s/eval |\n";
  out += "|---|---:|---:|---:|---:|---:|\n";
  auto line = [&](const TransferRow& row, const std::string& name) {
    const std::string median = std::isfinite(row.median) ? fmt("%.4g", row.median) : std::string("-");
    char b[256];
    std::snprintf(b, sizeof b, " | %d | %.3f | %s%s (%ld) | %ld (%ld/%ld) | %.3g |\n", row.vertices, row.spearman,
                  row.chaos ? "change " : "", median.c_str(), row.compared, row.diverged, row.collapsed, row.numerical,
                  row.cpu_seconds);
    out += "| " + name + b;
  };
  for (const TransferRow& row : r.rows) line(row, row.density);
  line(r.chaos, r.chaos.density + ", start +" + fmt("%g", r.nudge) + " m x");
  out += "\nSpearman: over all genomes, a diverged run ranked lowest. Median ratio: distance / " + r.reference +
         " distance, over the genomes ok on both (n). The last row is " + r.reference +
         " again with the start shifted: its Spearman and median |relative change| are the noise floor.\n";
  return out;
}

}  // namespace softgait::evolve
