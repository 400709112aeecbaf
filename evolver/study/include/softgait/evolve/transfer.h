#pragma once
/// The transfer measurement (`softgait-evolve transfer`, docs/evolution.md): a set of genomes
/// evaluated on several mesh densities and ranked against a reference density, beside the same
/// genomes on the reference with the start shifted by a nudge (how much of the difference between
/// densities is the chaos of one simulation). Evaluations run on the thread evaluator; results
/// never depend on the number of threads.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softgait/evolve/problem.h"

namespace softgait::evolve {

/// `softgait-evolve transfer`.
struct TransferOptions {
  std::string bundle;                  ///< bundle folder
  std::vector<std::uint64_t> seeds;    ///< random genomes, each drawn as `eval --seed N` draws it
  std::vector<std::string> genomes;    ///< genome files (e.g. RUN/best.json), after the seeds
  std::vector<std::string> densities;  ///< densities to measure (empty: every density of the bundle)
  std::string reference;               ///< the density compared against (empty: the last of `densities`)
  /// Experiment JSON or a run's config.json whose simulation settings to use (empty: defaults).
  std::string config;
  std::optional<long long> steps;  ///< overrides the config's (apply_overrides)
  /// m, shift of the start along x for the chaos runs (SimSettings::start_offset). 0: the repeat
  /// is unshifted and must reproduce the reference exactly.
  double nudge = 1e-6;
  int threads = 0;            ///< evaluation threads (0: one per usable CPU)
  /// Per-evaluation CSV to write (empty: none). With it, the evaluations done so far are kept in
  /// `out`.checkpoint (after every batch of one genome per thread; removed once `out` is written),
  /// and a transfer started again with the same arguments continues from it.
  std::string out;
  std::function<void(const std::string&)> progress;  ///< one line per density evaluated
};

/// Why a run diverged: the body giving way (the centre of mass sank, slower than
/// DivergenceLimits::max_fall_g) or a numerical blow-up that retries with more substeps did not cure.
enum class DivergedKind { Collapse, Numerical };
/// The kind of a SimResult::diverged_reason (read from its text; simulate.cpp words it).
DivergedKind diverged_kind(const std::string& reason);

/// One simulation of the measurement.
struct TransferEvaluation {
  std::string genome;   ///< "seed:N" or the genome file's path
  std::string density;
  bool nudged = false;  ///< a chaos run: the reference density, start shifted by the nudge
  Evaluation result;
  long steps_done = 0;     ///< steps of the run that counts (all of them when ok)
  double sim_seconds = 0;  ///< simulated time of those steps, s (steps_done x dt)
};

/// One density (or the chaos runs) against the reference runs, over the same genomes.
struct TransferRow {
  std::string density;
  int vertices = 0;
  bool chaos = false;  ///< the reference again with the start nudged
  long genomes = 0;
  /// Spearman rank correlation with the reference over all genomes, a diverged run ranked below
  /// every finished one (ties among diverged runs take their average rank); 0 when either side is
  /// constant (e.g. every run diverged) or there are fewer than 2 genomes.
  double spearman = 0;
  /// Density row: median of distance / reference distance; chaos row: median of |nudged distance -
  /// reference distance| / reference distance. Over the genomes that ended ok on both sides with
  /// a reference distance > 0 (`compared` of them); NaN when there are none.
  double median = 0;
  long compared = 0;
  long diverged = 0;   ///< runs of this row that diverged: collapsed + numerical
  long collapsed = 0;
  long numerical = 0;
  double cpu_seconds = 0;  ///< process CPU time per evaluation of this row, s (all threads)
};

/// Spearman, median, compared and the divergence counts of `runs` against `reference` (the same
/// genomes in the same order; Error otherwise); `chaos` selects the chaos row's median.
TransferRow compare_to_reference(const std::vector<Evaluation>& runs, const std::vector<Evaluation>& reference,
                                 bool chaos);

struct TransferReport {
  std::string bundle, reference;
  long steps = 0;
  double nudge = 0;                       ///< m
  std::vector<std::string> genomes;       ///< #G labels, in evaluation order
  std::vector<TransferRow> rows;          ///< one per density, in the order measured
  TransferRow chaos;                      ///< the reference, nudged
  /// #D x #G density runs (density-major, genome order), then the #G chaos runs.
  std::vector<TransferEvaluation> evaluations;
  double wall_seconds = 0;
};

/// Parse a seed list: comma-separated seeds and inclusive ranges ("1-24", "1,3,7-9"), kept in the
/// order given, or "none" (no random genomes). Throws Error for anything else, a reversed range,
/// a repeated seed or more than 100000 seeds.
std::vector<std::uint64_t> parse_seed_list(const std::string& text);

/// Evaluate every genome on every density and the chaos runs; writes options.out if set.
TransferReport run_transfer(const TransferOptions& options);
/// The per-evaluation CSV (header genome,density,nudge,distance,status,reason,substeps,
/// discarded_steps,steps_done,sim_seconds): no timings, so it is the same on any thread count.
std::string format_transfer_csv(const TransferReport& report);
/// A markdown table (one row per density, then the chaos row), or a JSON object when `json`.
std::string format_transfer_report(const TransferReport& report, bool json);

}  // namespace softgait::evolve
