#include "softgait/evolve/run.h"

#include "checkpoint.h"

#include <charconv>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <cerrno>
#include <cstring>
#include <set>
#include <sstream>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/version.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/run_folder.h"
#include "softgait/evolve/simulate.h"

namespace softgait::evolve {

namespace fs = std::filesystem;
using json::Json;

namespace {

constexpr const char* kLogHeader = "generation,phase,density,best,mean,diverged,evaluations,wall_seconds";
constexpr const char* kIndividualsHeader =
    "generation,phase,density,id,parent_a,parent_b,simulated,fitness,distance,status,substeps,seconds,genome";

std::string g17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

// ---- run folder ---------------------------------------------------------------------------------

// What the run writes into its folder after every generation.
std::string absolute_path(const std::string& path) { return fs::absolute(path).lexically_normal().string(); }

// config.json: the experiment and what made the run.
std::string config_text(const ExperimentSettings& settings, const std::string& run_dir, const std::string& bundle,
                        const std::string& hash, const std::string& version, const std::string& commit) {
  Json extra = Json::object();
  extra["bundle"] = bundle;
  extra["bundle_relative"] = bundle_relative_to(run_dir, bundle);
  extra["bundle_hash"] = hash;
  extra["version"] = version;
  extra["commit"] = commit;
  for (const ModelRevision& r : model_revisions(settings.sim)) extra[r.key] = r.revision;
  return format_experiment(settings, extra.dump());
}

// Append `text` to `path` (individuals.csv, genomes.jsonl grow by appending: rewriting them every
// generation would cost the square of their length; resume cuts a line a kill left unfinished).
void append_file(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "ab");
  if (!f) throw Error(path, 0, std::string("cannot open to append: ") + std::strerror(errno));
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  const int error = errno;
  std::fclose(f);
  if (!written) throw Error(path, 0, std::string("cannot append: ") + std::strerror(error));
}

struct RunFiles {
  RunFolder folder;
  std::vector<std::string> log;     // rows without the header
  std::vector<std::string> events;  // lines
  std::set<std::string> genomes;    // the hashes genomes.jsonl holds

  // A generation's rows of individuals.csv and its new genomes in genomes.jsonl, appended before
  // its log rows and checkpoint are written.
  void append_individuals(const GenerationRecord& rec, const std::vector<std::string>& muscles) {
    std::string rows, lines;
    for (const IndividualRecord& r : rec.individuals) {
      const Evaluation& e = r.evaluation;
      const std::string hash = genome_hash(r.genome.gait, r.genome.properties);
      const auto id_or_empty = [](long long id) { return id < 0 ? std::string() : std::to_string(id); };
      char seconds[32] = "";
      if (r.simulated) std::snprintf(seconds, sizeof seconds, "%.4f", e.seconds);
      rows += std::to_string(rec.generation) + "," + to_string(rec.phase) + "," + r.density + "," +
              std::to_string(r.id) + "," + id_or_empty(r.parent_a) + "," + id_or_empty(r.parent_b) + "," +
              (r.simulated ? "1," : "0,") + (e.diverged ? "" : g17(e.fitness)) + "," + g17(e.distance) + "," +
              (e.diverged ? "diverged," : "ok,") + (r.simulated ? std::to_string(e.substeps) : "") + "," + seconds +
              "," + hash + "\n";
      if (!genomes.insert(hash).second) continue;
      Json line = json::parse(format_genome(Genome{muscles, r.genome.gait, r.genome.properties}), "genome");
      line["genome"] = hash;
      line["generation"] = rec.generation;
      lines += line.dump() + "\n";
    }
    append_file(folder.individuals_file(), rows);
    append_file(folder.genomes_file(), lines);
  }

  // Resume: individuals.csv and genomes.jsonl without the lines of generations from `generation` on
  // (and without a line a kill cut short), rewritten only when that drops a line; a folder from
  // before they existed gets them empty.
  void cut_individuals(long long generation) {
    std::error_code ec;
    std::string csv = std::string(kIndividualsHeader) + "\n", jsonl;
    bool cut_csv = true, cut_jsonl = true;
    const std::string individuals = folder.individuals_file(), genome_file = folder.genomes_file();
    if (fs::exists(individuals, ec)) {
      const std::string all = read_file(individuals);
      const std::vector<std::string> lines = complete_lines(all);
      for (size_t i = 1; i < lines.size(); ++i) {
        long long g = -1;
        const std::string& row = lines[i];
        const auto [end, err] = std::from_chars(row.data(), row.data() + row.size(), g);
        if (err != std::errc() || end == row.data() + row.size() || *end != ',')
          throw Error(individuals, static_cast<long>(i + 1), "expected a generation number and a comma at the start of the row");
        if (g < generation) csv += row + "\n";
      }
      cut_csv = csv != all;
    }
    if (fs::exists(genome_file, ec)) {
      const std::string all = read_file(genome_file);
      const std::vector<std::string> lines = complete_lines(all);
      for (size_t i = 0; i < lines.size(); ++i) {
        const Json line = json::parse(lines[i], genome_file + ":" + std::to_string(i + 1));
        if (!line.is_object() || !line.contains("generation") || !line["generation"].is_number_integer() ||
            !line.contains("genome") || !line["genome"].is_string())
          throw Error(genome_file, static_cast<long>(i + 1), "expected an object with \"generation\" and \"genome\"");
        if (line["generation"].get<long long>() >= generation) continue;
        genomes.insert(line["genome"].get<std::string>());
        jsonl += lines[i] + "\n";
      }
      cut_jsonl = jsonl != all;
    }
    if (cut_csv) write_file_atomic(individuals, csv);
    if (cut_jsonl) write_file_atomic(genome_file, jsonl);
  }

  void write_logs() const {
    std::string csv = std::string(kLogHeader) + "\n";
    for (const std::string& row : log) csv += row + "\n";
    write_file_atomic(folder.log_file(), csv);
    std::string ev;
    for (const std::string& line : events) ev += line + "\n";
    write_file_atomic(folder.events_file(), ev);
  }
};

std::string log_row(const GenerationRecord& r, double wall_seconds) {
  char wall[32];
  std::snprintf(wall, sizeof wall, "%.3f", wall_seconds);
  return std::to_string(r.generation) + "," + to_string(r.phase) + "," + r.density + "," + g17(r.best) + "," +
         g17(r.mean) + "," + std::to_string(r.diverged) + "," + std::to_string(r.evaluations) + "," + wall;
}

void write_best(const RunFolder& folder, const BestGenome& best, const std::vector<std::string>& muscles) {
  if (!best.valid) return;
  Genome g{muscles, best.gait, best.properties};
  Json extra = Json::object();
  extra["fitness"] = best.fitness;
  extra["density"] = best.density;
  extra["generation"] = best.generation;
  write_file_atomic(folder.best_file(), format_genome(g, extra.dump()));
}

std::vector<std::string> density_names(const ExperimentSettings& s) {
  std::vector<std::string> names;
  for (const ScheduleEntry& e : s.evolution.schedule) names.push_back(e.density);
  return names;
}

// Every density of the schedule exists in the bundle; the error names the config and the bundle.
void check_schedule_densities(const ExperimentSettings& s, const Bundle& bundle, const std::string& config,
                              const std::string& bundle_dir) {
  const auto& schedule = s.evolution.schedule;
  for (size_t i = 0; i < schedule.size(); ++i) {
    bool found = false;
    std::string names;
    for (const Density& d : bundle.densities) {
      found = found || d.name == schedule[i].density;
      names += (names.empty() ? "" : ", ") + d.name;
    }
    if (!found)
      throw Error(config, 0, "schedule[" + std::to_string(i) + "].density: \"" + schedule[i].density +
                                 "\" is not a density of the bundle " + bundle_dir + ", expected one of: " + names);
  }
}

// A stop request (request_stop) met at an evaluation boundary.
struct RunStopped {};

// The run's evaluator, which stops at the evaluation boundary a stop request falls on: a
// ThreadEvaluator skips the candidates it has not begun, a serial one is fed one candidate at a time.
class StoppingEvaluator : public Evaluator {
 public:
  explicit StoppingEvaluator(Evaluator& inner) : m_inner(inner) {}
  std::vector<Evaluation> evaluate(const Problem& problem, const std::string& density,
                                   const std::vector<Candidate>& batch) override {
    std::vector<Evaluation> out;
    if (m_inner.workers() > 1) {
      out = m_inner.evaluate(problem, density, batch);
    } else {
      for (const Candidate& c : batch) {
        if (stop_requested()) throw RunStopped{};
        out.push_back(m_inner.evaluate(problem, density, {c}).front());
      }
    }
    if (stop_requested()) throw RunStopped{};
    return out;
  }
  int workers() const override { return m_inner.workers(); }

 private:
  Evaluator& m_inner;
};

RunSummary evolve_loop(RunFiles& files, const ExperimentSettings& settings, const Problem& problem,
                       const std::string& hash, EvolutionState& state, Evaluator& evaluator,
                       const ProgressCallback& progress, long long stop_after) {
  StoppingEvaluator stopping(evaluator);
  const Evolution evolution(settings.evolution, problem, stopping);
  const std::vector<std::string> muscles = problem.muscle_names(settings.evolution.schedule.front().density);
  RunSummary summary;
  while (!evolution.done(state) && (stop_after < 0 || summary.generations_run < stop_after)) {
    const auto t0 = std::chrono::steady_clock::now();
    GenerationRecord rec;
    const BestGenome best_before = state.best;
    const long long generation_before = state.generation;
    try {
      if (stop_requested()) throw RunStopped{};
      rec = evolution.step(state);
    } catch (const RunStopped&) {
      // The generation is abandoned: the folder holds the last finished one, as a kill would leave it.
      summary.stopped_by = stop_requested();
      clear_stop();
      summary.next_generation = generation_before;
      summary.best = best_before;
      return summary;
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.elapsed_seconds += seconds;
    files.append_individuals(rec, muscles);
    files.log.push_back(log_row(rec, state.elapsed_seconds));
    for (const GenerationEvent& e : rec.events) files.events.push_back(format_event(rec.generation, e));
    // Logs first, checkpoint last: a kill in between leaves logs that resume cuts back.
    files.write_logs();
    write_best(files.folder, state.best, muscles);
    write_checkpoint(files.folder.dir(), state, hash);
    ++summary.generations_run;
    if (progress) {
      Progress p;
      p.record = rec;
      p.generations = settings.evolution.generations;
      p.hours = settings.evolution.hours;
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

std::string format_progress(const Progress& p) {
  const GenerationRecord& r = p.record;
  const long left = static_cast<long>(std::max(0.0, p.seconds_left));
  const std::string done = std::to_string(r.generation + 1) + (p.hours > 0 ? "" : "/" + std::to_string(p.generations));
  char b[320];
  std::snprintf(b, sizeof b, "gen %lld (%s done)  phase %s  density %s  best %.4g  mean %.4g  %.2f eval/s  %ldh%02ldm%02lds left",
                r.generation, done.c_str(), to_string(r.phase).c_str(), r.density.c_str(), r.best, r.mean,
                p.evaluations_per_second, left / 3600, left / 60 % 60, left % 60);
  return b;
}

ExperimentSettings resolve_settings(const RunOptions& options) {
  return apply_overrides(options.config.empty() ? ExperimentSettings{} : read_experiment(options.config),
                         options.overrides);
}

RunSummary start_run(const RunOptions& options) {
  // First, so that under MPI the workers are released (by its destructor) whatever fails below.
  std::unique_ptr<Evaluator> evaluator = make_evaluator(options.threads);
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
  check_schedule_densities(settings, bundle, options.config.empty() ? "schedule" : options.config, options.bundle);
  // Build the problem and the initial state before creating anything, so a bad schedule leaves no
  // folder behind.
  const Problem problem(bundle, density_names(settings), settings.sim);
  // Settings no genome can run on a scheduled mesh fail here, not at that mesh's first evaluation.
  for (const std::string& density : density_names(settings)) {
    if (problem.muscle_names(density).empty())
      throw Error(options.bundle, 0, "density \"" + density + "\" has no muscles, so there is no gait to evolve "
                                     "(place them with `softgait-author muscles BUNDLE SPEC`)");
    try {
      check_solver_settings(problem.model(density), settings.sim);
    } catch (const Error& e) {
      throw Error(options.config.empty() ? "settings" : options.config, 0, "density \"" + density + "\": " + e.what());
    }
  }
  evaluator->connect({fs::absolute(options.bundle).lexically_normal().string(), density_names(settings), settings.sim});
  EvolutionState state = Evolution(settings.evolution, problem, *evaluator).initial_state();
  fs::create_directories(options.out, ec);
  if (ec) throw Error(options.out, 0, "cannot create the run folder: " + ec.message());
  RunFiles files{RunFolder(options.out), {}, {}, {}};
  write_file_atomic(files.folder.config_file(),
                    config_text(settings, options.out, absolute_path(options.bundle), hash, kVersion, build_commit()));
  files.write_logs();
  files.cut_individuals(0);  // their headers
  return evolve_loop(files, settings, problem, hash, state, *evaluator, options.progress, options.stop_after);
}

RunSummary resume_run(const std::string& run_dir, int threads, const ProgressCallback& progress, long long stop_after,
                      const WarningCallback& warn, const ResumeChanges& changes) {
  // First, so that under MPI the workers are released (by its destructor) whatever fails below.
  std::unique_ptr<Evaluator> evaluator = make_evaluator(threads);
  const RunFolder folder(run_dir);
  RunConfig rc = folder.config();
  std::error_code ec;
  if (changes.bundle.empty() && !fs::exists(fs::path(rc.bundle) / "bundle.json", ec))
    throw Error(folder.config_file(), 0, "bundle: the run's bundle " + rc.bundle +
                                             " is missing (moved?): give its place with `softgait-evolve resume " +
                                             run_dir + " --bundle PATH`");
  const std::string bundle_dir = changes.bundle.empty() ? rc.bundle : absolute_path(changes.bundle);
  const Bundle bundle = read_bundle(bundle_dir);
  const std::string hash = bundle_hash(bundle.manifest);
  if (hash != rc.bundle_hash)
    throw Error(changes.bundle.empty() ? folder.config_file() : changes.bundle, 0,
                (changes.bundle.empty() ? "bundle_hash: the bundle " + rc.bundle + " now hashes to "
                                        : "this bundle hashes to ") +
                    hash + ", expected " + rc.bundle_hash + " (the bundle the run was made with)");
  // checkpoint.json, else checkpoint.prev.json (warned); neither file: the run stopped during
  // generation 0, whose initial state is a function of the config (set below, once the problem exists).
  const LoadedCheckpoint loaded = load_checkpoint(run_dir, hash);
  remove_stale_temporaries(run_dir);
  if (!loaded.warning.empty() && warn) warn(loaded.warning);
  EvolutionState state = loaded.state;
  // Cut the logs back to the checkpoint: rows and events of generations it does not contain go.
  RunFiles files{folder, {}, {}, {}};
  {
    std::istringstream csv(fs::exists(folder.log_file()) ? read_file(folder.log_file()) : "");
    std::string line;
    std::getline(csv, line);
    long row = 1;
    while (std::getline(csv, line)) {
      ++row;
      if (line.empty()) continue;
      long long generation = -1;
      const auto [end, ec] = std::from_chars(line.data(), line.data() + line.size(), generation);
      if (ec != std::errc() || end == line.data() + line.size() || *end != ',')
        throw Error(folder.log_file(), row, "expected a generation number and a comma at the start of the row");
      if (generation < state.generation) files.log.push_back(line);
    }
    std::istringstream ev(fs::exists(folder.events_file()) ? read_file(folder.events_file()) : "");
    long n = 0;
    while (std::getline(ev, line)) {
      ++n;
      if (line.empty()) continue;
      const Json e = json::parse(line, folder.events_file() + ":" + std::to_string(n));
      // A resume's changes stay in config.json, so their events stay too.
      const bool resume = e.contains("event") && e["event"] == "resume";
      if (e.contains("generation") && e["generation"].is_number_integer() &&
          (e["generation"].get<long long>() < state.generation ||
           (resume && e["generation"].get<long long>() <= state.generation)))
        files.events.push_back(line);
    }
  }
  // The changes: checked, written to config.json and recorded as an event of the generation the run
  // continues from.
  Json changed = Json::object();
  if (bundle_dir != rc.recorded_bundle) changed["bundle"] = {{"from", rc.recorded_bundle}, {"to", bundle_dir}};
  if (changes.generations || changes.hours) {
    Overrides o;
    o.generations = changes.generations;
    o.hours = changes.hours;
    o.source = "resume";
    const ExperimentSettings extended = apply_overrides(rc.settings, o);
    if (changes.generations && *changes.generations <= state.generation)
      throw Error("resume: --generations " + std::to_string(*changes.generations) + ": the run has done " +
                  std::to_string(state.generation) + " generations, expected a larger budget");
    if (changes.generations)
      changed["generations"] = {{"from", rc.settings.evolution.generations}, {"to", extended.evolution.generations}};
    if (changes.hours) changed["hours"] = {{"from", rc.settings.evolution.hours}, {"to", extended.evolution.hours}};
    rc.settings = extended;
  }
  if (!changed.empty()) {
    write_file_atomic(folder.config_file(), config_text(rc.settings, run_dir, bundle_dir, hash, rc.version, rc.commit));
    Json event = {{"generation", state.generation}, {"event", "resume"}};
    for (const auto& [key, value] : changed.items()) event[key] = value;
    files.events.push_back(event.dump());
    rc.bundle = bundle_dir;
  }
  files.write_logs();
  files.cut_individuals(state.generation);
  const Problem problem(bundle, density_names(rc.settings), rc.settings.sim);
  evaluator->connect({rc.bundle, density_names(rc.settings), rc.settings.sim});
  write_best(folder, state.best, problem.muscle_names(rc.settings.evolution.schedule.front().density));
  if (!loaded.found) {
    SerialEvaluator unused;  // initial_state() evaluates nothing
    state = Evolution(rc.settings.evolution, problem, unused).initial_state();
  }
  return evolve_loop(files, rc.settings, problem, hash, state, *evaluator, progress, stop_after);
}

ExperimentSettings settings_with_steps(const std::string& path, std::optional<long long> steps,
                                       const std::string& source) {
  Overrides overrides;
  overrides.steps = steps;
  overrides.source = source;
  return apply_overrides(path.empty() ? ExperimentSettings{} : read_settings_file(path), overrides);
}

ExperimentSettings read_settings_file(const std::string& path) {
  // A run folder's config.json carries bundle, hash and version besides the experiment keys.
  const Json root = json::read(path);
  if (root.is_object() && root.contains("bundle_hash")) return read_run_config(path).settings;
  return parse_experiment(root.dump(), path);
}

EvalReport evaluate_genome(const EvalOptions& options) {
  const Bundle bundle = read_bundle(options.bundle);
  EvalReport report;
  // A genome a run wrote brings its density and the run's settings; flags override them.
  const GenomeContext context = options.genome.empty() ? GenomeContext{} : genome_context(options.genome);
  std::string density = options.density, config = options.config;
  report.density_from = "the command line";
  report.config_from = options.config;
  if (density.empty() && !context.density.empty()) {
    density = context.density;
    report.density_from = options.genome;
  }
  if (density.empty()) {
    density = bundle.manifest.densities.front().name;
    report.density_from = "the bundle's first";
  }
  if (config.empty() && !context.config.empty()) {
    config = context.config;
    report.config_from = context.config;
  }
  if (config.empty()) report.config_from = "the defaults";
  report.recorded_fitness = context.fitness;
  bundle.density(density);  // the error names the bundle and its densities
  SimSettings sim = settings_with_steps(config, options.steps).sim;
  if (!options.muscles) sim.muscles.strength = sim.muscles.force = 0;
  const Problem problem(bundle, {density}, sim);
  report.density = density;
  report.steps = sim.steps;
  const std::vector<std::string> muscles = problem.muscle_names(density);
  if (!options.genome.empty()) {
    report.genome = read_genome(options.genome, muscles);
  } else {
    const Candidate c = eval_seed_candidate(options.seed, muscles.size());
    report.genome = Genome{muscles, c.gait, c.properties};
  }
  const auto t0 = std::chrono::steady_clock::now();
  // What Problem::evaluate runs, called directly to learn the substeps a retry ended with.
  const SimResult e = simulate(problem.model(density), report.genome.properties, report.genome.gait, problem.sim());
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.fitness = e.fitness;
  report.distance = e.distance;
  report.status = to_string(e.status);
  report.reason = e.diverged_reason;
  report.substeps = e.substeps;
  report.retried = e.substeps != sim.substeps;
  report.discarded_steps = e.discarded_steps;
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
    o["substeps"] = r.substeps;
    o["discarded_steps"] = r.discarded_steps;
    o["density_from"] = r.density_from;
    o["settings_from"] = r.config_from;
    if (r.recorded_fitness) o["recorded_fitness"] = *r.recorded_fitness;
    return o.dump() + "\n";
  }
  char b[256];
  std::snprintf(b, sizeof b, "density %s, %ld steps: fitness %.6g, distance %.6g m, status %s, %.3f s", r.density.c_str(),
                r.steps, r.fitness, r.distance, r.status.c_str(), r.seconds);
  std::string out = b;
  if (!r.reason.empty()) out += " (" + r.reason + ")";
  if (r.retried)
    out += ", retried at " + std::to_string(r.substeps) + " substeps (" + std::to_string(r.discarded_steps) +
           " steps of blown-up attempts discarded)";
  out += "\n  density from " + r.density_from + ", settings from " + r.config_from;
  if (r.recorded_fitness) {
    std::snprintf(b, sizeof b, "; recorded fitness %.6g", *r.recorded_fitness);
    out += b;
  }
  return out + "\n";
}

}  // namespace softgait::evolve
