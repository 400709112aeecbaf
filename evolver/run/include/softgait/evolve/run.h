#pragma once
/// A run folder (docs/evolution.md): start a run, continue an interrupted one from its checkpoint,
/// and evaluate one genome (the `eval` command). Everything the CLI does, so its main stays thin.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "softgait/evolve/coevolution.h"
#include "softgait/evolve/experiment.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/run_folder.h"

namespace softgait::evolve {

/// What the progress callback is told after every generation.
struct Progress {
  GenerationRecord record;
  long long generations = 0;     ///< generation budget
  double hours = 0;              ///< wall-time budget (0: none)
  double evaluations_per_second = 0;  ///< of this generation
  double seconds_left = 0;       ///< estimate from the mean generation time and the budgets
};
using ProgressCallback = std::function<void(const Progress&)>;
/// The progress line: `gen 11 (12/60 done)  phase gait  density low  best 1.63  mean 0.82  3.1
/// eval/s  0h21m10s left`, the generation numbered from 0 as in log.csv; `(12 done)` under a
/// wall-time budget.
std::string format_progress(const Progress& p);
/// Receives one-line warnings (e.g. resume fell back to checkpoint.prev.json); the CLI prints them.
using WarningCallback = std::function<void(const std::string&)>;

/// `softgait-evolve run`.
struct RunOptions {
  std::string bundle;  ///< bundle folder
  std::string config;  ///< experiment JSON (empty: the in-code defaults)
  std::string out;     ///< run folder to create (must not exist or be empty)
  Overrides overrides;  ///< --seed, --generations, --hours, --steps
  int threads = 0;               ///< 0: one per usable CPU
  long long stop_after = -1;     ///< stop this process after this many generations (tests)
  ProgressCallback progress;
};

/// The experiment the options describe: the config (or defaults) with the flags applied.
ExperimentSettings resolve_settings(const RunOptions& options);

/// What a run (or its part in this process) did.
struct RunSummary {
  long long generations_run = 0;  ///< in this process
  long long next_generation = 0;
  bool finished = false;           ///< the budget is spent
  BestGenome best;
  /// The signal of the stop request (request_stop, evaluator.h) the run stopped for, 0 when none. A
  /// stopped run's folder is that of its last finished generation (next_generation): resume continues it.
  int stopped_by = 0;
};

/// Create the run folder and evolve until the budget is spent (or stop_after generations).
RunSummary start_run(const RunOptions& options);
/// What `resume` may change in a run: where its bundle is now, and its budget. Each change is written
/// to config.json and recorded in events.jsonl as a "resume" event.
struct ResumeChanges {
  /// The run's bundle in a new place (it must hash as the one the run was made with); empty: the
  /// path config.json records.
  std::string bundle;
  std::optional<long long> generations;  ///< a new generation budget, above the generations done
  std::optional<double> hours;           ///< a new wall-time budget (0: none)
};

/// Continue `run_dir` from its checkpoint: checkpoint.prev.json (and a `warn`ing) if the newest is
/// missing or damaged, generation 0 if neither exists; Error naming both files if neither is
/// readable. log.csv and events.jsonl are cut back to the checkpoint's generation first.
RunSummary resume_run(const std::string& run_dir, int threads = 0, const ProgressCallback& progress = {},
                      long long stop_after = -1, const WarningCallback& warn = {}, const ResumeChanges& changes = {});

/// Settings from an experiment JSON or from a run's config.json.
ExperimentSettings read_settings_file(const std::string& path);
/// The settings of `path` (empty: the defaults) with `steps` applied (apply_overrides): what
/// `eval`, `transfer` and `replay` simulate with; `source` names `steps` in its error.
ExperimentSettings settings_with_steps(const std::string& path, std::optional<long long> steps,
                                       const std::string& source = "the command line");

/// `softgait-evolve eval`.
struct EvalOptions {
  std::string bundle;
  std::string genome;   ///< genome file (empty: a random genome from `seed`)
  std::uint64_t seed = 1;
  /// Empty: the genome file's density (a run's best.json names it), else the bundle's first.
  std::string density;
  /// Experiment JSON or a run's config.json whose simulation settings to use (empty: the config.json
  /// of the run folder holding the genome file, else the defaults).
  std::string config;
  std::optional<long long> steps;  ///< overrides the config's (apply_overrides)
  bool muscles = true;  ///< false: muscle strength 0 (the body only settles)
};

struct EvalReport {
  Genome genome;
  std::string density;
  long steps = 0;
  double fitness = 0, distance = 0;
  std::string status;  ///< "ok" or "diverged"
  std::string reason;  ///< why it diverged
  double seconds = 0;  ///< wall time of the simulation
  int substeps = 0;    ///< substeps of the run reported (more than configured after a retry)
  bool retried = false;
  long discarded_steps = 0;  ///< steps of the attempts that blew up before the retry
  std::string density_from, config_from;  ///< where the density and the settings came from, in words
  std::optional<double> recorded_fitness;  ///< the genome file's recorded fitness, when it has one
};

EvalReport evaluate_genome(const EvalOptions& options);
/// One human-readable line, or a JSON object when `json`.
std::string format_eval_report(const EvalReport& report, bool json);

}  // namespace softgait::evolve
