#pragma once
/// A run folder (docs/evolution.md, Run folders): RunFolder names its files, and the readers here
/// read them; the run (run.h) writes them through it. Plots, reports, replays and experiment
/// tables read a run through it.
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "softgait/evolve/coevolution.h"
#include "softgait/evolve/experiment.h"

namespace softgait::evolve {

/// The events.jsonl line (one compact JSON object) of `event` in `generation`: {"generation",
/// "event": "phase" | "mesh" | "diverged" | "retried", then the event's fields} (docs/evolution.md).
std::string format_event(long long generation, const GenerationEvent& event);

/// One row of a run's log.csv (one generation).
struct LogRow {
  long generation = 0;
  std::string phase, density;  ///< empty when the log has no such column
  double best = 0, mean = 0;   ///< fitness; NaN where it was kDivergedFitness-like (<= -1e8)
  long evaluations = 0;        ///< cumulative; 0 when the log has no such column
  double wall_seconds = -1;    ///< elapsed since the run started; -1 when the log has no such column
};

/// A switch of mesh density or of co-evolution phase, from events.jsonl (or, failing that, from
/// where log.csv's density/phase column changes).
struct SwitchEvent {
  long generation = 0;  ///< first generation of the new mesh or phase
  std::string from, to;  ///< density or phase names (from may be empty)
  /// Mesh switches: best fitness on the new mesh / best on the old one (the event's own value when it
  /// records one, else first best after / last best before from log.csv); NaN when unknown.
  double transfer_ratio = 0;
  double best_before = 0, best_after = 0;  ///< the fitnesses the ratio is made of; NaN when unknown
  double rank_correlation = 0;  ///< the event's Spearman rank correlation old vs new mesh; NaN when absent
  /// Mesh switches: how many of the switch generation's simulations ran on the old mesh (the event's
  /// simulations_from); -1 when unknown.
  long simulations_from = -1;
  bool from_log = false;  ///< derived from log.csv rather than read from events.jsonl
};

/// One line of events.jsonl.
struct RunEvent {
  long line = 0;         ///< 1-based line in events.jsonl
  long generation = -1;  ///< -1 when the event names none
  std::string type;      ///< its "type" or "event" field, "" when absent
  std::string json;      ///< the line as written
};

/// What a run folder holds, read tolerantly (extra columns and unknown events are ignored).
struct RunData {
  std::string dir;
  std::string name;  ///< the folder's last path component
  std::vector<LogRow> log;
  std::vector<RunEvent> events;       ///< empty when there is no events.jsonl
  std::vector<SwitchEvent> mesh_switches, phase_switches;
};

/// Parse log.csv (a header line naming at least generation, best and mean; columns found by name,
/// case and spaces ignored). Throws Error `log.csv:LINE: ...` on a malformed line; a last line cut
/// short by a running writer (no newline) is skipped.
std::vector<LogRow> read_run_log(const std::string& path);
/// Parse events.jsonl, one JSON object per line; throws Error `events.jsonl:LINE: ...` for a line
/// that is not one (except a cut-short last line).
std::vector<RunEvent> read_run_events(const std::string& path);
/// The lines of a file a running writer may be appending to (log.csv, events.jsonl): every line that
/// ends with a newline, without it (and without a CR before it); a cut-short last line is left out.
std::vector<std::string> complete_lines(const std::string& text);
/// Read `dir`/log.csv (required) and `dir`/events.jsonl (optional) and find the switches.
/// Throws Error naming the missing folder or file.
RunData read_run(const std::string& dir);

/// A run folder's config.json: the resolved experiment and the fields a run adds to it.
struct RunConfig {
  ExperimentSettings settings;
  /// Where the run's bundle is now: the recorded absolute path when it holds a bundle, else the
  /// recorded path relative to the run folder when that does (run and bundle moved together), else
  /// the recorded absolute path.
  std::string bundle;
  std::string recorded_bundle;  ///< the absolute path config.json records
  std::string bundle_hash, version;
  std::string commit;  ///< the commit that made the run (softgait/version.h); empty before it was recorded
};
/// Read a run's config.json; errors name the file and key.
RunConfig read_run_config(const std::string& path);
/// The "bundle_relative" config.json records: the path from the run folder `run_dir` to the bundle.
std::string bundle_relative_to(const std::string& run_dir, const std::string& bundle_dir);

/// The density and settings a genome file brings: a genome a run wrote (RUN/best.json) names its
/// density, and its folder's config.json holds the settings it was evaluated under.
struct GenomeContext {
  std::string density;  ///< the genome's "density", else empty
  std::string config;   ///< the run's config.json beside the genome, else empty
  std::optional<double> fitness;  ///< the genome's recorded "fitness", when it has one
};
/// Throws Error naming the genome file when it is not JSON.
GenomeContext genome_context(const std::string& genome_file);

/// The files of the run folder `dir`, the one place they are named.
class RunFolder {
 public:
  explicit RunFolder(std::string dir) : m_dir(std::move(dir)) {}
  const std::string& dir() const { return m_dir; }
  std::string config_file() const { return file("config.json"); }  ///< the experiment and what made the run
  std::string log_file() const { return file("log.csv"); }        ///< a row a generation
  std::string events_file() const { return file("events.jsonl"); }  ///< an event a line (format_event)
  std::string best_file() const { return file("best.json"); }     ///< the best genome so far
  std::string individuals_file() const { return file("individuals.csv"); }  ///< a row a member evaluated
  std::string genomes_file() const { return file("genomes.jsonl"); }  ///< each genome of individuals.csv once
  std::string replay_dir() const { return file("replay"); }       ///< where `replay` renders by default
  /// The newest checkpoint (format and writer: the run layer's checkpoint.h).
  std::string checkpoint_file() const { return file("checkpoint.json"); }
  /// The checkpoint checkpoint_file() replaced, resumed from when the newest is missing or damaged.
  std::string previous_checkpoint_file() const { return file("checkpoint.prev.json"); }
  /// config.json (read_run_config).
  RunConfig config() const { return read_run_config(config_file()); }
  /// log.csv and events.jsonl (read_run).
  RunData data() const { return read_run(m_dir); }

 private:
  std::string file(const char* name) const { return m_dir.empty() || m_dir.back() == '/' ? m_dir + name : m_dir + "/" + name; }
  std::string m_dir;
};

}  // namespace softgait::evolve
