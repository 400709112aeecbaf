// The experiment table (thesis Table 1): every run started or continued, each final best
// re-evaluated on one density, the runs read back (summarised in experiment_table_stats.cpp).
#include "softgait/evolve/experiment_table.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <mutex>

#include "experiment_table_parts.h"

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/parallel.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/plot.h"
#include "softgait/evolve/run.h"

namespace softgait::evolve {

using namespace table_detail;

namespace {

namespace fs = std::filesystem;

// The first place where two JSON values differ, as an element path; "" when equal.
std::string first_difference(const Json& a, const Json& b, const std::string& path) {
  if (a.is_object() && b.is_object()) {
    for (const auto& item : a.items()) {
      const std::string p = path.empty() ? item.key() : path + "." + item.key();
      if (!b.contains(item.key())) return p;
      const std::string d = first_difference(item.value(), b[item.key()], p);
      if (!d.empty()) return d;
    }
    for (const auto& item : b.items())
      if (!a.contains(item.key())) return path.empty() ? item.key() : path + "." + item.key();
    return "";
  }
  if (a.is_array() && b.is_array()) {
    for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
      const std::string d = first_difference(a[i], b[i], json::item(path, i));
      if (!d.empty()) return d;
    }
    return a.size() == b.size() ? "" : path + " (length)";
  }
  return a == b ? "" : path;
}

const Json* value_at(const Json& root, const std::string& path) {
  const Json* v = &root;
  size_t i = 0;
  while (i < path.size() && v) {
    if (path[i] == '.') { ++i; continue; }
    if (path[i] == '[') {
      const size_t end = path.find(']', i);
      const size_t k = std::stoul(path.substr(i + 1, end - i - 1));
      v = v->is_array() && k < v->size() ? &(*v)[k] : nullptr;
      i = end + 1;
      continue;
    }
    const size_t end = path.find_first_of(".[", i);
    const std::string key = path.substr(i, end == std::string::npos ? std::string::npos : end - i);
    v = v->is_object() && v->contains(key) ? &(*v)[key] : nullptr;
    i = end == std::string::npos ? path.size() : end;
  }
  return v;
}

struct EvalRecord {
  bool valid = false;
  double fitness = 0;
  bool diverged = false;
};

std::string eval_file(const std::string& dir, const PlannedRun& run) { return join(join(dir, "evals"), run.name + ".json"); }

// The cached re-evaluation of a run's best.json, valid only for that exact best.json, density and steps.
EvalRecord read_eval(const std::string& path, const std::string& best_hash, const std::string& density, long steps) {
  EvalRecord r;
  std::error_code ec;
  if (!fs::exists(path, ec)) return r;
  try {
    const Json e = json::read(path);
    if (e.value("format", "") != kEvalFormat || e.value("best_hash", "") != best_hash ||
        e.value("density", "") != density || e.value("steps", -1L) != steps || !e["fitness"].is_number())
      return r;
    r.fitness = e["fitness"].get<double>();
    r.diverged = e.value("status", "") == "diverged";
    r.valid = true;
  } catch (const std::exception&) {
    // A damaged cache entry is evaluated again.
  }
  return r;
}

double best_fitness(const std::string& best_path) {
  const Json b = json::read(best_path);
  if (!b.is_object() || !b.contains("fitness") || !b["fitness"].is_number())
    throw Error(best_path, 0, "fitness: missing, expected the run's best fitness");
  return b["fitness"].get<double>();
}

using Say = std::function<void(const std::string&)>;

// A new or empty folder, or one this table made (its table.json equals the plan, the spec path
// aside), with its runs/, experiments/ and evals/ folders and table.json.
void open_table_folder(const std::string& dir, const std::string& plan_text, const std::string& spec) {
  const std::string plan_path = join(dir, "table.json");
  std::error_code ec;
  bool have_plan = false;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) throw Error(dir, 0, "exists and is not a folder, expected a table folder");
    // A folder another call (a job array's task) is creating holds only the table's subfolders so far.
    bool being_created = !fs::exists(plan_path, ec);
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      being_created = being_created && (name == "runs" || name == "experiments" || name == "evals" ||
                                        name.rfind("table.json.tmp-", 0) == 0);
    }
    if (!fs::is_empty(dir, ec) && !being_created) {
      if (!fs::exists(plan_path, ec))
        throw Error(dir, 0, "exists, is not empty and is not a table folder (no table.json), expected a new or empty "
                            "folder, or a table folder to continue");
      Json had = json::read(plan_path), now = json::parse(plan_text, plan_path);
      if (!had.is_object() || had.value("format", "") != kPlanFormat)
        throw Error(plan_path, 0, "format: expected \"" + std::string(kPlanFormat) + "\" (is " + dir + " a table folder?)");
      had.erase("spec");
      now.erase("spec");
      const std::string d = first_difference(had, now, "");
      if (!d.empty()) {
        const Json* a = value_at(had, d);
        const Json* b = value_at(now, d);
        throw Error(plan_path, 0, d + ": " + (a ? a->dump() : "absent") + " in this table folder, " +
                                      (b ? b->dump() : "absent") + " from " + spec +
                                      " and the flags; expected the same table to continue it (use a new folder "
                                      "for a changed table)");
      }
      have_plan = true;
    }
  }
  fs::create_directories(join(dir, "runs"), ec);
  fs::create_directories(join(dir, "experiments"), ec);
  fs::create_directories(join(dir, "evals"), ec);
  if (ec) throw Error(dir, 0, "cannot create the table folder: " + ec.message());
  if (!have_plan) write_file_atomic(plan_path, plan_text);
}

// Start every run of the plan that has no folder and continue every other one (skipped when it
// finished before); one result each, in plan order. True when every run has finished.
bool run_every_run(const TableOptions& options, const TablePlan& plan, std::vector<TableRunResult>& results,
                   const Say& say, int& stopped_by) {
  const std::string& dir = options.out;
  const size_t total = plan.runs.size();
  std::error_code ec;
  bool all_finished = true;
  if (options.only_run && (*options.only_run < 1 || *options.only_run > static_cast<long long>(total)))
    throw Error("experiment: --run " + std::to_string(*options.only_run) + ": the table has runs 1 to " +
                std::to_string(total) + " (--list-runs lists them)");
  for (size_t i = 0; i < total; ++i) {
    if (options.only_run && static_cast<long long>(i) + 1 != *options.only_run) continue;
    const PlannedRun& run = plan.runs[i];
    const std::string label = std::to_string(i + 1) + "/" + std::to_string(total) + " " + run.configuration + " s" +
                              std::to_string(run.seed);
    const std::string run_dir = join(join(dir, "runs"), run.name);
    const std::string experiment = join(join(dir, "experiments"), run.name + ".json");
    const std::string experiment_text = format_experiment(run.settings);
    if (!fs::exists(experiment, ec) || read_file(experiment) != experiment_text) write_file_atomic(experiment, experiment_text);
    const bool by_hours = run.settings.evolution.hours > 0;
    ProgressCallback progress = [&](const Progress& p) { say("[" + label + "]  " + format_progress(p)); };

    // A folder without config.json holds at most a killed writer's temporaries: start again.
    if (fs::exists(run_dir, ec) && !fs::exists(RunFolder(run_dir).config_file(), ec)) {
      for (const auto& entry : fs::directory_iterator(run_dir))
        if (entry.path().filename().string().find(".tmp-") == std::string::npos)
          throw Error(run_dir, 0, "has no config.json but holds " + entry.path().filename().string() +
                                      ", expected a run folder of this table; remove it to start the run again");
      fs::remove_all(run_dir, ec);
    }
    RunSummary summary;
    std::string status;
    if (!fs::exists(run_dir, ec)) {
      const long long g = run.settings.evolution.generations;
      say("run " + label + ": start runs/" + run.name +
          (by_hours ? fmt(" (%g h)", run.settings.evolution.hours) : " (" + std::to_string(g) + " generations)"));
      RunOptions ro;
      ro.bundle = plan.bundle;
      ro.config = experiment;
      ro.out = run_dir;
      ro.threads = options.threads;
      ro.stop_after = options.stop_after;
      ro.progress = progress;
      summary = start_run(ro);
      status = "started";
    } else {
      const RunConfig rc = RunFolder(run_dir).config();
      if (format_experiment(rc.settings) != experiment_text)
        throw Error(RunFolder(run_dir).config_file(), 0,
                    "is not the experiment this table plans for the run (" + experiment +
                        "), expected the run folder this table made; remove it to run it again");
      summary = resume_run(run_dir, options.threads, progress, options.stop_after,
                           [&](const std::string& w) { say("[" + label + "] warning: " + w); });
      status = summary.generations_run == 0 && summary.finished ? "skipped" : "resumed";
      if (status == "resumed") say("run " + label + ": resumed runs/" + run.name);
    }
    TableRunResult r;
    r.configuration = run.configuration;
    r.name = run.name;
    r.seed = run.seed;
    r.status = status;
    r.finished = summary.finished;
    all_finished = all_finished && summary.finished;
    const std::string what = status == "skipped" ? "finished before, skipped" : summary.finished ? "finished" : "stopped";
    say("run " + label + ": " + what + ", " + std::to_string(summary.next_generation) + " generations (" +
        std::to_string(summary.generations_run) + " now), best " + fmt("%.4g", summary.best.fitness) + " on " +
        summary.best.density);
    results.push_back(r);
    if (summary.stopped_by) {  // a stop request stops the table, not only this run
      stopped_by = summary.stopped_by;
      return false;
    }
  }
  return all_finished;
}

// Every run's final best re-evaluated on the plan's eval density, cached in evals/ by the exact
// best.json; in plan order.
std::vector<EvalRecord> reevaluate_bests(const TableOptions& options, const TablePlan& plan, const Say& say) {
  const std::string& dir = options.out;
  const size_t total = plan.runs.size();
  struct Job {
    size_t run;
    std::string best, hash;
  };
  std::vector<Job> jobs;
  std::vector<EvalRecord> evals(total);
  for (size_t i = 0; i < total; ++i) {
    const std::string best = RunFolder(join(join(dir, "runs"), plan.runs[i].name)).best_file();
    const std::string hash = content_hash(read_file(best));
    evals[i] = read_eval(eval_file(dir, plan.runs[i]), hash, plan.eval_density, plan.runs[i].settings.sim.steps);
    if (!evals[i].valid) jobs.push_back({i, best, hash});
  }
  std::mutex mutex;
  parallel_for(jobs.size(), options.threads, [&](size_t k) {
    const Job& job = jobs[k];
    const PlannedRun& run = plan.runs[job.run];
    EvalOptions eo;
    eo.bundle = plan.bundle;
    eo.genome = job.best;
    eo.density = plan.eval_density;
    eo.config = RunFolder(join(join(dir, "runs"), run.name)).config_file();
    const EvalReport rep = evaluate_genome(eo);
    Json e = Json::object();
    e["format"] = kEvalFormat;
    e["best_hash"] = job.hash;
    e["density"] = rep.density;
    e["steps"] = rep.steps;
    e["fitness"] = rep.fitness;
    e["distance"] = std::isfinite(rep.distance) ? Json(rep.distance) : Json(nullptr);
    e["status"] = rep.status;
    if (!rep.reason.empty()) e["reason"] = rep.reason;
    e["seconds"] = rep.seconds;
    write_file_atomic(eval_file(dir, run), json::dump(e));
    std::lock_guard<std::mutex> lock(mutex);
    evals[job.run] = {true, rep.fitness, rep.status == "diverged"};
    say("eval " + std::to_string(job.run + 1) + "/" + std::to_string(total) + " " + run.configuration + " s" +
        std::to_string(run.seed) + ": best on " + rep.density + ": fitness " + fmt("%.4g", rep.fitness) + ", " +
        rep.status + ", " + fmt("%.1f s", rep.seconds));
  });
  return evals;
}

// Each run as its folder tells it (read_run: log.csv, events.jsonl), with its re-evaluation.
void read_back(const TablePlan& plan, const std::string& dir, const std::vector<EvalRecord>& evals,
               std::vector<TableRunResult>& runs) {
  for (size_t i = 0; i < runs.size(); ++i) {
    TableRunResult& r = runs[i];
    const std::string run_dir = join(join(dir, "runs"), r.name);
    const RunFolder folder(run_dir);
    const RunData data = folder.data();
    if (data.log.empty()) throw Error(folder.log_file(), 0, "has no generations, expected a finished run");
    r.generations = static_cast<long>(data.log.size());
    r.end_mesh = data.log.back().density;
    r.mesh_switches = static_cast<int>(data.mesh_switches.size());
    for (const SwitchEvent& s : data.mesh_switches) r.transfer_ratios.push_back(s.transfer_ratio);
    r.hours = data.log.back().wall_seconds / 3600.0;
    for (const LogRow& row : data.log) {
      r.simulations += static_cast<double>(row.evaluations);
      const auto c = plan.cost.find(row.density);
      r.compute += static_cast<double>(row.evaluations) * (c == plan.cost.end() ? kNaN : c->second);
    }
    // A switch generation's log row counts all its simulations on the new mesh; those on the old
    // one (the event's simulations_from; all of them counted new when the event lacks it) cost less.
    for (const SwitchEvent& s : data.mesh_switches)
      if (s.simulations_from > 0 && plan.cost.count(s.from) && plan.cost.count(s.to))
        r.compute -= static_cast<double>(s.simulations_from) * (plan.cost.at(s.to) - plan.cost.at(s.from));
    r.final_fitness = best_fitness(folder.best_file());
    r.eval_fitness = evals[i].fitness;
    r.eval_diverged = evals[i].diverged;
  }
}

}  // namespace

std::string format_run_list(const TablePlan& plan) {
  std::string out;
  for (size_t i = 0; i < plan.runs.size(); ++i)
    out += std::to_string(i + 1) + "\t" + plan.runs[i].name + "\t" + plan.runs[i].configuration + "\t" +
           std::to_string(plan.runs[i].seed) + "\n";
  return out;
}

TableResult run_table(const TableOptions& options) {
  if (mpi_launch_size() > 1)
    throw Error("experiment: not supported under mpirun (it runs many runs one after another); run it without "
                "mpirun, with --threads");
  if (options.out.empty()) throw Error("-o: expected a table folder");
  TableResult result;
  result.plan = plan_table(options);
  const Say say = [&](const std::string& line) {
    if (options.progress) options.progress(line);
  };
  open_table_folder(options.out, format_table_plan(result.plan), options.spec);
  // stop_after: nothing is summarised until every run is finished
  const bool all_finished = run_every_run(options, result.plan, result.runs, say, result.stopped_by);
  // --run: one run of a job array; the step after the array, without --run, writes the table.
  if (!all_finished || options.only_run) return result;
  read_back(result.plan, options.out, reevaluate_bests(options, result.plan, say), result.runs);
  result.rows = summarise(result.plan, result.runs);
  write_outputs(options.out, result);
  result.complete = true;
  return result;
}

}  // namespace softgait::evolve
