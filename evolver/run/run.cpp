#include "softgait/evolve/run.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {

namespace fs = std::filesystem;
using json::Json;

namespace {

constexpr const char* kLogHeader = "generation,phase,density,best,mean,diverged,evaluations,wall_seconds";

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string join(const std::string& dir, const std::string& name) { return (fs::path(dir) / name).string(); }

// ---- checkpoint (de)serialisation -------------------------------------------------------------

Json gait_json(const Gait& gait) {
  Json a = Json::array();
  for (const MuscleWave& w : gait) a.push_back(Json::array({w.period, w.duty, w.phase}));
  return a;
}
Json material_json(const Material& m) {
  return Json::array({m.shear_modulus, m.poisson_ratio, m.damping, m.friction});
}
Json individual_json(const Individual& ind) {
  Json o = Json::object();
  o["id"] = ind.id;
  o["gait"] = gait_json(ind.gait);
  o["properties"] = material_json(ind.properties);
  o["fitness"] = ind.fitness;
  o["evaluated"] = ind.evaluated;
  return o;
}
Json population_json(const Population& p) {
  Json o = Json::object();
  o["next_id"] = p.next_id;
  Json m = Json::array();
  for (const Individual& ind : p.members) m.push_back(individual_json(ind));
  o["members"] = m;
  o["best"] = individual_json(p.best);
  return o;
}

// A checkpoint is our own output: a reader that throws on any surprise, naming the element.
struct Reader {
  std::string file;
  [[noreturn]] void fail(const std::string& where, const std::string& what) const { throw Error(file, 0, where + ": " + what); }
  double number(const Json& v, const std::string& where) const {
    if (!v.is_number()) fail(where, "expected a number");
    return v.get<double>();
  }
  const Json& array(const Json& v, const std::string& where) const {
    if (!v.is_array()) fail(where, "expected an array");
    return v;
  }
  Gait gait(const Json& v, const std::string& where) const {
    Gait g;
    const Json& a = array(v, where);
    for (size_t i = 0; i < a.size(); ++i) {
      const Json& w = array(a[i], json::item(where, i));
      if (w.size() != 3) fail(json::item(where, i), "expected [period, duty, phase]");
      g.push_back({number(w[0], where), number(w[1], where), number(w[2], where)});
    }
    return g;
  }
  Material material(const Json& v, const std::string& where) const {
    const Json& a = array(v, where);
    if (a.size() != 4) fail(where, "expected [shear_modulus, poisson_ratio, damping, friction]");
    return Material{number(a[0], where), number(a[1], where), number(a[2], where), number(a[3], where)};
  }
  Individual individual(const Json& v, const std::string& where) const {
    json::Object o(v, file, where);
    Individual ind;
    ind.id = o.integer("id", 0, 1LL << 55);
    ind.gait = gait(o.at("gait"), o.where("gait"));
    ind.properties = material(o.at("properties"), o.where("properties"));
    ind.fitness = o.number("fitness");
    ind.evaluated = o.boolean("evaluated", false);
    o.finish();
    return ind;
  }
  void population(json::Object& parent, const std::string& key, Population& p) const {
    json::Object o = parent.object(key);
    p.next_id = o.integer("next_id", 0, 1LL << 55);
    const Json& m = array(o.at("members"), o.where("members"));
    p.members.clear();
    for (size_t i = 0; i < m.size(); ++i) p.members.push_back(individual(m[i], json::item(o.where("members"), i)));
    p.best = individual(o.at("best"), o.where("best"));
    o.finish();
  }
};

std::string format_checkpoint(const EvolutionState& s, const std::string& bundle_hash) {
  Json o = Json::object();
  o["format"] = "softgait-checkpoint";
  o["version"] = 1;
  o["bundle_hash"] = bundle_hash;
  o["generation"] = s.generation;
  o["density"] = s.density;
  o["elapsed_seconds"] = s.elapsed_seconds;
  o["simulations"] = s.simulations;
  // Every random draw comes from a stream seeded by (run seed, generation, id, purpose), so the
  // generation counter is the whole RNG state: nothing else is carried between generations.
  o["rng"] = "streams derived from (seed, generation, individual id, purpose); no carried state";
  o["populations"] = {{"gait", population_json(s.gaits)},
                      {"properties", population_json(s.properties)},
                      {"joint", population_json(s.joint)}};
  o["partner"] = {{"gait", gait_json(s.partner.gait)}, {"properties", material_json(s.partner.properties)}};
  Json best = Json::object();
  best["valid"] = s.best.valid;
  best["gait"] = gait_json(s.best.gait);
  best["properties"] = material_json(s.best.properties);
  best["fitness"] = s.best.fitness;
  best["density"] = s.best.density;
  best["generation"] = s.best.generation;
  o["best"] = best;
  Json cache = Json::array();
  for (const auto& [key, e] : s.cache) cache.push_back(Json::array({key, e.fitness, e.distance, e.diverged, e.reason}));
  o["cache"] = cache;
  return o.dump() + "\n";
}

EvolutionState parse_checkpoint(const std::string& text, const std::string& file, const std::string& bundle_hash) {
  const Json root = json::parse(text, file);
  Reader r{file};
  json::Object o(root, file, "");
  if (o.string("format") != "softgait-checkpoint") o.fail("format", "expected \"softgait-checkpoint\"");
  o.integer("version", 1, 1);
  if (o.string("bundle_hash") != bundle_hash)
    o.fail("bundle_hash", "does not match the bundle's hash " + bundle_hash + ", expected the run's bundle");
  o.string("rng");
  EvolutionState s;
  s.generation = o.integer("generation", 0, 1LL << 55);
  s.density = o.string("density");
  s.elapsed_seconds = o.number("elapsed_seconds");
  s.simulations = o.integer("simulations", 0, 1LL << 55);
  json::Object pops = o.object("populations");
  s.gaits.genes = GeneSet::Gait;
  s.properties.genes = GeneSet::Properties;
  s.joint.genes = GeneSet::Both;
  r.population(pops, "gait", s.gaits);
  r.population(pops, "properties", s.properties);
  r.population(pops, "joint", s.joint);
  pops.finish();
  json::Object partner = o.object("partner");
  s.partner.gait = r.gait(partner.at("gait"), "partner.gait");
  s.partner.properties = r.material(partner.at("properties"), "partner.properties");
  partner.finish();
  json::Object best = o.object("best");
  s.best.valid = best.boolean("valid", false);
  s.best.gait = r.gait(best.at("gait"), "best.gait");
  s.best.properties = r.material(best.at("properties"), "best.properties");
  s.best.fitness = best.number("fitness");
  s.best.density = best.string("density");
  s.best.generation = best.integer("generation", 0, 1LL << 55);
  best.finish();
  const Json& cache = r.array(o.at("cache"), "cache");
  for (size_t i = 0; i < cache.size(); ++i) {
    const Json& c = cache[i];
    if (!c.is_array() || c.size() != 5 || !c[0].is_string() || !c[3].is_boolean() || !c[4].is_string())
      r.fail(json::item("cache", i), "expected [key, fitness, distance, diverged, reason]");
    Evaluation e;
    e.fitness = r.number(c[1], json::item("cache", i));
    e.distance = r.number(c[2], json::item("cache", i));
    e.diverged = c[3].get<bool>();
    e.reason = c[4].get<std::string>();
    s.cache[c[0].get<std::string>()] = e;
  }
  o.finish();
  return s;
}

// ---- run folder ---------------------------------------------------------------------------------

struct RunFiles {
  std::string dir;
  std::vector<std::string> log;     // rows without the header
  std::vector<std::string> events;  // lines

  void write_logs() const {
    std::string csv = std::string(kLogHeader) + "\n";
    for (const std::string& row : log) csv += row + "\n";
    write_file_atomic(join(dir, "log.csv"), csv);
    std::string ev;
    for (const std::string& line : events) ev += line + "\n";
    write_file_atomic(join(dir, "events.jsonl"), ev);
  }
};

std::string log_row(const GenerationRecord& r, double wall_seconds) {
  char wall[32];
  std::snprintf(wall, sizeof wall, "%.3f", wall_seconds);
  return std::to_string(r.generation) + "," + to_string(r.phase) + "," + r.density + "," + g17(r.best) + "," +
         g17(r.mean) + "," + std::to_string(r.diverged) + "," + std::to_string(r.evaluations) + "," + wall;
}

void write_best(const std::string& dir, const BestGenome& best, const std::vector<std::string>& muscles) {
  if (!best.valid) return;
  Genome g{muscles, best.gait, best.properties};
  Json extra = Json::object();
  extra["fitness"] = best.fitness;
  extra["density"] = best.density;
  extra["generation"] = best.generation;
  write_file_atomic(join(dir, "best.json"), format_genome(g, extra.dump()));
}

void write_checkpoint(const std::string& dir, const EvolutionState& state, const std::string& hash) {
  const std::string current = join(dir, "checkpoint.json");
  const std::string text = format_checkpoint(state, hash);
  std::error_code ec;
  if (fs::exists(current)) {
    fs::rename(current, join(dir, "checkpoint.prev.json"), ec);
    if (ec) throw Error(current, 0, "cannot keep it as checkpoint.prev.json: " + ec.message());
  }
  write_file_atomic(current, text);
}

std::vector<std::string> density_names(const ExperimentSettings& s) {
  std::vector<std::string> names;
  for (const ScheduleEntry& e : s.evolution.schedule) names.push_back(e.density);
  return names;
}

RunSummary evolve_loop(RunFiles& files, const ExperimentSettings& settings, const Problem& problem,
                       const std::string& hash, EvolutionState& state, Evaluator& evaluator,
                       const ProgressCallback& progress, long long stop_after) {
  const Evolution evolution(settings.evolution, problem, evaluator);
  const std::vector<std::string> muscles = problem.muscle_names(settings.evolution.schedule.front().density);
  RunSummary summary;
  while (!evolution.done(state) && (stop_after < 0 || summary.generations_run < stop_after)) {
    const auto t0 = std::chrono::steady_clock::now();
    const GenerationRecord rec = evolution.step(state);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.elapsed_seconds += seconds;
    files.log.push_back(log_row(rec, state.elapsed_seconds));
    files.events.insert(files.events.end(), rec.events.begin(), rec.events.end());
    // Logs first, checkpoint last: a kill in between leaves logs that resume cuts back.
    files.write_logs();
    write_best(files.dir, state.best, muscles);
    write_checkpoint(files.dir, state, hash);
    ++summary.generations_run;
    if (progress) {
      Progress p;
      p.record = rec;
      p.generations = settings.evolution.generations;
      p.evaluations_per_second = seconds > 0 ? static_cast<double>(rec.evaluations) / seconds : 0;
      const double per_gen = state.elapsed_seconds / static_cast<double>(state.generation);
      p.seconds_left = per_gen * static_cast<double>(settings.evolution.generations - state.generation);
      if (settings.evolution.hours > 0)
        p.seconds_left = std::min(p.seconds_left, settings.evolution.hours * 3600.0 - state.elapsed_seconds);
      p.seconds_left = std::max(0.0, p.seconds_left);
      progress(p);
    }
  }
  summary.next_generation = state.generation;
  summary.finished = evolution.done(state);
  summary.best = state.best;
  return summary;
}

}  // namespace

RunConfig read_run_config(const std::string& path) {
  const Json root = json::read(path);
  if (!root.is_object()) throw Error(path, 0, "top level: expected an object");
  Json experiment = root;
  RunConfig rc;
  json::Object o(root, path, "");
  rc.bundle = o.string("bundle");
  rc.bundle_hash = o.string("bundle_hash");
  rc.version = o.string("version");
  experiment.erase("bundle");
  experiment.erase("bundle_hash");
  experiment.erase("version");
  rc.settings = parse_experiment(experiment.dump(), path);
  return rc;
}

ExperimentSettings resolve_settings(const RunOptions& options) {
  ExperimentSettings s = options.config.empty() ? ExperimentSettings{} : read_experiment(options.config);
  if (options.seed) s.evolution.seed = *options.seed;
  if (options.generations) {
    if (*options.generations < 0) throw Error("--generations: expected a non-negative integer");
    s.evolution.generations = *options.generations;
  }
  if (options.hours) {
    if (!(*options.hours >= 0)) throw Error("--hours: expected a non-negative number");
    s.evolution.hours = *options.hours;
  }
  if (options.steps) {
    if (*options.steps < 1) throw Error("--steps: expected a positive integer");
    s.sim.steps = *options.steps;
  }
  return s;
}

RunSummary start_run(const RunOptions& options) {
  if (options.out.empty()) throw Error("-o: expected a run folder");
  const ExperimentSettings settings = resolve_settings(options);
  std::error_code ec;
  if (fs::exists(options.out, ec)) {
    if (!fs::is_directory(options.out, ec)) throw Error(options.out, 0, "exists and is not a folder, expected a new run folder");
    if (!fs::is_empty(options.out, ec))
      throw Error(options.out, 0, "run folder exists and is not empty, expected a new folder (use `softgait-evolve resume`)");
  }
  const Bundle bundle = read_bundle(options.bundle);
  const std::string hash = bundle_hash(bundle.manifest);
  // Build the problem and the initial state before creating anything, so a bad schedule leaves no
  // folder behind.
  const Problem problem(bundle, density_names(settings), settings.sim);
  std::unique_ptr<Evaluator> evaluator = make_evaluator(options.threads);
  EvolutionState state = Evolution(settings.evolution, problem, *evaluator).initial_state();
  fs::create_directories(options.out, ec);
  if (ec) throw Error(options.out, 0, "cannot create the run folder: " + ec.message());
  Json extra = Json::object();
  extra["bundle"] = fs::absolute(options.bundle).lexically_normal().string();
  extra["bundle_hash"] = hash;
  extra["version"] = SOFTGAIT_VERSION;
  write_file_atomic(join(options.out, "config.json"), format_experiment(settings, extra.dump()));
  RunFiles files{options.out, {}, {}};
  files.write_logs();
  return evolve_loop(files, settings, problem, hash, state, *evaluator, options.progress, options.stop_after);
}

RunSummary resume_run(const std::string& run_dir, int threads, const ProgressCallback& progress, long long stop_after) {
  const RunConfig rc = read_run_config(join(run_dir, "config.json"));
  const Bundle bundle = read_bundle(rc.bundle);
  const std::string hash = bundle_hash(bundle.manifest);
  if (hash != rc.bundle_hash)
    throw Error(join(run_dir, "config.json"), 0,
                "bundle_hash: the bundle " + rc.bundle + " now hashes to " + hash + ", expected " + rc.bundle_hash);
  EvolutionState state;
  const std::string current = join(run_dir, "checkpoint.json"), prev = join(run_dir, "checkpoint.prev.json");
  try {
    state = parse_checkpoint(read_file(current), current, hash);
  } catch (const Error&) {
    if (!fs::exists(prev)) throw;
    state = parse_checkpoint(read_file(prev), prev, hash);
  }
  // Cut the logs back to the checkpoint: rows and events of generations it does not contain go.
  RunFiles files{run_dir, {}, {}};
  {
    std::istringstream csv(fs::exists(join(run_dir, "log.csv")) ? read_file(join(run_dir, "log.csv")) : "");
    std::string line;
    std::getline(csv, line);
    while (std::getline(csv, line)) {
      if (line.empty()) continue;
      if (std::stoll(line.substr(0, line.find(','))) < state.generation) files.log.push_back(line);
    }
    std::istringstream ev(fs::exists(join(run_dir, "events.jsonl")) ? read_file(join(run_dir, "events.jsonl")) : "");
    long n = 0;
    while (std::getline(ev, line)) {
      ++n;
      if (line.empty()) continue;
      const Json e = json::parse(line, join(run_dir, "events.jsonl") + ":" + std::to_string(n));
      if (e.contains("generation") && e["generation"].is_number_integer() &&
          e["generation"].get<long long>() < state.generation)
        files.events.push_back(line);
    }
  }
  files.write_logs();
  const Problem problem(bundle, density_names(rc.settings), rc.settings.sim);
  std::unique_ptr<Evaluator> evaluator = make_evaluator(threads);
  write_best(run_dir, state.best, problem.muscle_names(rc.settings.evolution.schedule.front().density));
  return evolve_loop(files, rc.settings, problem, hash, state, *evaluator, progress, stop_after);
}

ExperimentSettings read_settings_file(const std::string& path) {
  // A run folder's config.json carries bundle, hash and version besides the experiment keys.
  const Json root = json::read(path);
  if (root.is_object() && root.contains("bundle_hash")) return read_run_config(path).settings;
  return parse_experiment(root.dump(), path);
}

EvalReport evaluate_genome(const EvalOptions& options) {
  const Bundle bundle = read_bundle(options.bundle);
  const std::string density = options.density.empty() ? bundle.manifest.densities.front().name : options.density;
  SimSettings sim;
  if (!options.config.empty()) sim = read_settings_file(options.config).sim;
  if (options.steps) {
    if (*options.steps < 1) throw Error("--steps: expected a positive integer");
    sim.steps = *options.steps;
  }
  if (!options.muscles) sim.muscles.strength = 0;
  const Problem problem(bundle, {density}, sim);
  EvalReport report;
  report.density = density;
  report.steps = sim.steps;
  const std::vector<std::string> muscles = problem.muscle_names(density);
  if (!options.genome.empty()) {
    report.genome = read_genome(options.genome, muscles);
  } else {
    Rng rng(options.seed, 0, 0, RngPurpose::EvalCommand);
    report.genome.muscles = muscles;
    report.genome.gait = random_gait(rng, muscles.size());
    report.genome.properties = random_material(rng);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Evaluation e = problem.evaluate(density, Candidate{report.genome.gait, report.genome.properties});
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.fitness = e.fitness;
  report.distance = e.distance;
  report.status = e.diverged ? "diverged" : "ok";
  report.reason = e.reason;
  return report;
}

std::string format_eval_report(const EvalReport& r, bool as_json) {
  if (as_json) {
    Json o = Json::object();
    o["density"] = r.density;
    o["steps"] = r.steps;
    o["fitness"] = r.fitness;
    o["distance"] = r.distance;
    o["status"] = r.status;
    if (!r.reason.empty()) o["reason"] = r.reason;
    o["seconds"] = r.seconds;
    return o.dump() + "\n";
  }
  char b[256];
  std::snprintf(b, sizeof b, "density %s, %ld steps: fitness %.6g, distance %.6g m, status %s, %.3f s", r.density.c_str(),
                r.steps, r.fitness, r.distance, r.status.c_str(), r.seconds);
  std::string out = b;
  if (!r.reason.empty()) out += " (" + r.reason + ")";
  return out + "\n";
}

}  // namespace softgait::evolve
