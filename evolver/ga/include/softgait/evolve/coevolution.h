#pragma once
/// The co-evolution schedule (algorithm): gait and properties populations evolved in alternating
/// phases, each handing its best to the other as the fixed partner; the joint, gait-only and
/// properties-only baselines; and the mesh-density schedule with its transfer measurements.
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "softgait/evolve/ga.h"

namespace softgait::evolve {

enum class Mode { Coevolution, Joint, GaitOnly, PropertiesOnly };
enum class Phase { Gait, Properties, Joint };
std::string to_string(Mode mode);
std::string to_string(Phase phase);

/// One density of the mesh schedule and when it starts (a generation, or an elapsed hour when
/// start_hour >= 0; the first entry starts at generation 0).
struct ScheduleEntry {
  std::string density;
  long long start_generation = 0;
  double start_hour = -1;
};

struct EvolutionSettings {
  Mode mode = Mode::Coevolution;
  std::uint64_t seed = 1;
  GaSettings ga;
  long long generations = 100;  ///< generation budget
  double hours = 0;             ///< wall-time budget in hours (0: none)
  int generations_per_phase = 10;
  Phase first_phase = Phase::Gait;  ///< Gait or Properties (co-evolution only)
  Material initial_properties;      ///< the "best guess" partner of the first gait phase
  std::vector<ScheduleEntry> schedule{{"low", 0, -1}};
};

/// The best genome of the current mesh so far.
struct BestGenome {
  bool valid = false;
  Gait gait;
  Material properties;
  double fitness = 0;
  std::string density;
  long long generation = 0;
};

/// Everything a run needs to continue: a checkpoint holds exactly this.
struct EvolutionState {
  long long generation = 0;  ///< the next generation to run
  std::string density;       ///< mesh of the last generation run (empty before the first)
  Population gaits, properties, joint;
  Candidate partner;  ///< best gait and best properties handed between phases
  BestGenome best;
  FitnessCache cache;
  double elapsed_seconds = 0;  ///< wall time of the generations run so far
  long long simulations = 0;   ///< total simulations run
};

/// The co-evolution handed over from one population to the other (Mode::Coevolution).
struct PhaseSwitchEvent {
  Phase from = Phase::Gait, to = Phase::Gait;
  std::optional<double> best_so_far;  ///< none before any valid best
};
/// The schedule moved to another mesh: the active population evaluated on both.
struct MeshSwitchEvent {
  std::string from, to;
  GeneSet population = GeneSet::Gait;
  double best_before = 0, best_after = 0;
  double transfer_ratio = 0;    ///< best_after / best_before; NaN where undefined (best_before <= 0)
  double rank_correlation = 0;  ///< Spearman of the population's fitness on the two meshes (NaN if undefined)
  long long simulations_from = 0;  ///< of the generation's simulations, those on `from`
};
/// Simulations of the generation that diverged, by individual id.
struct DivergedEvent {
  GeneSet population = GeneSet::Gait;
  int population_diverged = 0;  ///< members with a diverged fitness, cached ones included
  std::vector<long long> ids;
  std::vector<std::string> reasons;
};
/// Simulations that blew up numerically at the configured substeps and were run again with more.
struct RetriedEvent {
  GeneSet population = GeneSet::Gait;
  std::vector<long long> ids;
  std::vector<std::string> densities;
  std::vector<int> substeps;               ///< what each ran at in the end
  std::vector<long long> discarded_steps;  ///< steps of its attempts that blew up
};
/// One line of a run's events.jsonl (format_event in softgait/evolve/run_folder.h writes it).
using GenerationEvent = std::variant<PhaseSwitchEvent, MeshSwitchEvent, DivergedEvent, RetriedEvent>;

/// One member of a generation's active population evaluated on one mesh (a row of individuals.csv).
struct IndividualRecord {
  long long id = 0;
  long long parent_a = -1, parent_b = -1;  ///< -1: drawn at random
  std::string density;
  bool simulated = false;  ///< simulated in this generation; else its fitness is the cached one's
  Evaluation evaluation;   ///< that simulation (substeps, discarded_steps and seconds 0 when cached)
  Candidate genome;        ///< what was evaluated: its own genes and the partner's for the rest
};

/// What one generation did (a log.csv row and its events.jsonl lines).
struct GenerationRecord {
  long long generation = 0;
  Phase phase = Phase::Gait;
  std::string density;
  double best = 0, mean = 0;  ///< mean over members that did not diverge
  int diverged = 0;           ///< members with kDivergedFitness
  long evaluations = 0;       ///< simulations run (cache misses), mesh switch included
  std::vector<GenerationEvent> events;  ///< in the order they happened
  /// The active population after evaluation, best first; at a mesh switch preceded by its
  /// evaluation on the old mesh (in member order).
  std::vector<IndividualRecord> individuals;
};

/// Phase of generation g under these settings (alternating phases in co-evolution).
Phase phase_of(const EvolutionSettings& settings, long long generation);

/// Density the schedule gives generation g after `elapsed_hours`.
std::string density_of(const EvolutionSettings& settings, long long generation, double elapsed_hours);

/// The simulations Evolution::step runs in generation g of a generation-scheduled run, as
/// (density, count) pairs: the whole population at generation 0; at a phase switch the whole newly
/// active population but the one member already paired with the partner (its fitness is cached);
/// otherwise only the children of the last breeding; and at a mesh switch, on top, the population
/// on the new mesh, whole. The real count can only be lower, when a child repeats a cached genome
/// or a phase's best did not change since it was last active.
std::vector<std::pair<std::string, long long>> planned_simulations(const EvolutionSettings& settings,
                                                                   long long generation);

/// The algorithm: steps an EvolutionState one generation at a time.
class Evolution {
 public:
  /// Checks the settings against the problem (every scheduled density compiled, same muscles).
  Evolution(EvolutionSettings settings, const Problem& problem, Evaluator& evaluator);
  /// Generation 0's state: random gaits, best-guess + random properties, as the mode needs.
  EvolutionState initial_state() const;
  /// Phase of generation g.
  Phase phase_of(long long generation) const;
  /// Density the schedule gives generation g after `elapsed_hours`.
  std::string density_of(long long generation, double elapsed_hours) const;
  /// True when the generation or time budget is spent.
  bool done(const EvolutionState& state) const;
  /// Run generation state.generation and advance the state (the caller adds its wall time to
  /// state.elapsed_seconds).
  GenerationRecord step(EvolutionState& state) const;
  const EvolutionSettings& settings() const { return m_settings; }

 private:
  Population& active(EvolutionState& state, Phase phase) const;
  EvolutionSettings m_settings;
  const Problem& m_problem;
  Evaluator& m_evaluator;
  std::vector<std::string> m_muscles;
};

}  // namespace softgait::evolve
