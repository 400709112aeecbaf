#pragma once
/// An experiment table (docs/evolution.md, "Experiment tables"; the thesis's Table 1): runs of
/// several mesh schedules ("configurations") × seeds under one compute budget, resumable, and
/// summarised per configuration (mean and standard deviation over seeds) as CSV, Markdown and one
/// overlaid fitness plot.
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "softgait/evolve/experiment.h"

namespace softgait::evolve {

/// `softgait-evolve experiment`.
struct TableOptions {
  std::string spec;    ///< TABLE.json (`softgait-table`, version 1)
  std::string out;     ///< table folder: new, empty, or made by an earlier call with the same plan
  std::string bundle;  ///< overrides the spec's "bundle" (empty: the spec's)
  std::optional<long long> steps;  ///< overrides the base experiment's steps (quick checks; apply_overrides)
  int threads = 0;            ///< evaluation threads of each run and of the re-evaluations (0: one per usable CPU)
  long long stop_after = -1;  ///< stop each run after this many generations in this call (tests)
  /// Run only the plan's run number `only_run` (1-based, as format_run_list numbers them) and
  /// write no table: one task of a job array; a call without it, once all are done, writes it.
  std::optional<long long> only_run;
  std::function<void(const std::string&)> progress;  ///< one line per run, generation and re-evaluation
};

/// One run of the table: a configuration and a seed, with its resolved experiment.
struct PlannedRun {
  std::string configuration;   ///< its name
  std::uint64_t seed = 0;
  std::string name;            ///< `<slug of the name>-s<seed>`: runs/NAME, experiments/NAME.json
  ExperimentSettings settings; ///< base + seed + budget + schedule (+ --steps)
  double planned_compute = 0;  ///< the simulations the run will make (planned_simulations) x mesh cost
};

/// The spec resolved against the bundle; DIR/table.json records it, and a re-run must match it.
struct TablePlan {
  std::string spec;  ///< the spec file (informational)
  std::string title, bundle, bundle_hash;
  std::string budget;        ///< the spec's budget object as JSON text
  std::map<std::string, double> cost;  ///< relative cost of one evaluation per density used
  std::string eval_density;  ///< where every run's final best is re-evaluated
  std::vector<std::string> configurations;  ///< names, in spec order
  std::vector<std::string> schedules;       ///< per configuration, e.g. "low → medlow (g20)"
  std::vector<PlannedRun> runs;             ///< configuration-major, seeds in spec order
};

/// Parse and resolve the spec (errors name the file and element) and check it against the bundle.
TablePlan plan_table(const TableOptions& options);
/// The plan as JSON (DIR/table.json, `--print-plan`).
std::string format_table_plan(const TablePlan& plan);

/// Mean and sample standard deviation over seeds (std NaN for fewer than 2 values, mean NaN for 0).
struct Stat {
  double mean = 0, std = 0;
  int n = 0;
};

/// One run as the table reads it from its folder.
struct TableRunResult {
  std::string configuration, name;
  std::uint64_t seed = 0;
  std::string status;        ///< "started", "resumed" or "skipped" (finished before this call)
  bool finished = false;
  long generations = 0;      ///< rows of log.csv
  std::string end_mesh;      ///< density of the last generation
  int mesh_switches = 0;
  double final_fitness = 0;  ///< best.json's fitness, on end_mesh
  double eval_fitness = 0;   ///< best.json re-evaluated on the plan's eval_density
  bool eval_diverged = false;
  double hours = 0;          ///< wall time of the run (log.csv's last wall_seconds)
  double simulations = 0;    ///< simulations run (sum of log.csv's evaluations)
  double compute = 0;        ///< simulations x mesh cost (a switch generation counted at the new mesh)
  std::vector<double> transfer_ratios;  ///< per mesh switch (NaN where undefined)
};

/// One row of the table: a configuration over its seeds.
struct TableRow {
  std::string configuration, schedule, end_mesh;
  int seeds = 0, eval_diverged = 0;  ///< eval_diverged runs are left out of eval_fitness
  Stat generations, mesh_switches, final_fitness, eval_fitness, transfer_ratio, hours, simulations, compute;
};

struct TableResult {
  bool complete = false;  ///< every run finished and the outputs were written
  int stopped_by = 0;     ///< the signal of the stop request (request_stop) a run stopped for, 0 when none
  TablePlan plan;
  std::vector<TableRunResult> runs;
  std::vector<TableRow> rows;
};

/// Run (or continue) every run of the table in `options.out`, re-evaluate each final best on the
/// eval density and write table.csv, table.md, runs.csv and fitness.png. Runs already finished are
/// skipped, unfinished ones continue with resume_run. Throws Error for a bad spec, a folder that is
/// not empty and not this table's, or a failed run; outputs are written only when all runs finished.
TableResult run_table(const TableOptions& options);
/// One line per run of the plan: `NUMBER<TAB>NAME<TAB>CONFIGURATION<TAB>SEED`, numbered from 1.
std::string format_run_list(const TablePlan& plan);

}  // namespace softgait::evolve
