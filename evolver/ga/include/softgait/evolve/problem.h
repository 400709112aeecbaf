#pragma once
/// The Problem (a genome on a mesh density -> fitness) and the Evaluator interface that runs one
/// generation's batch of it; SerialEvaluator here, the thread and MPI back ends in the run layer
/// (softgait/evolve/evaluator.h). Results never depend on the back end or on the number of
/// workers: simulate() is deterministic and an evaluator only places each result at its
/// candidate's index.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/soft_body_model.h"

namespace softgait::evolve {

/// One genome to evaluate: a gait for the density's muscles and the properties.
struct Candidate {
  Gait gait;
  Material properties;
};

/// The random first-generation genome `softgait-evolve eval --seed seed` draws for `muscles`
/// muscles (and `transfer --seeds` measures): the same seed gives the same genome everywhere.
Candidate eval_seed_candidate(std::uint64_t seed, std::size_t muscles);

/// Throws Error when `bundle`'s muscles are calibrated for another elasticity than `sim`'s.
void check_calibration(const Bundle& bundle, const SimSettings& sim);
/// The compiled model of `bundle`'s density `density` (Error naming it when it is missing or invalid).
std::shared_ptr<const SoftBodyModel> compile_density(const Bundle& bundle, const std::string& density);

/// What the evolution keeps of one simulation.
struct Evaluation {
  double fitness = 0;   ///< distance in m, or kDivergedFitness
  double distance = 0;  ///< m
  bool diverged = false;
  std::string reason;   ///< why it diverged (empty when ok)
  int substeps = 0;     ///< substeps the simulation ran at (more than configured after a retry)
  long discarded_steps = 0;  ///< steps of the attempts that blew up before the retry that counts
  double seconds = 0;   ///< wall time of the simulation (0 for one read back from a checkpoint's cache)
};

/// The compiled mesh densities of one experiment and the simulation settings. Immutable once
/// built; shared read-only by every evaluation.
class Problem {
 public:
  /// Compile the named densities of `bundle` (each name must exist in it).
  Problem(const Bundle& bundle, const std::vector<std::string>& densities, const SimSettings& sim);
  /// A single named density from a mesh and muscles (tests, voxel robots).
  Problem(const std::string& density, const TetMesh& mesh, const std::vector<Muscle>& muscles,
          const SimSettings& sim);

  bool has(const std::string& density) const { return m_models.count(density) > 0; }
  /// The model of `density`; throws Error naming the available ones.
  const SoftBodyModel& model(const std::string& density) const;
  /// #M muscle names of `density`, in gait order.
  std::vector<std::string> muscle_names(const std::string& density) const;
  const SimSettings& sim() const { return m_sim; }
  /// Simulate one candidate on `density` (thread-safe).
  Evaluation evaluate(const std::string& density, const Candidate& candidate) const;

 private:
  std::map<std::string, std::shared_ptr<const SoftBodyModel>> m_models;
  SimSettings m_sim;
};

/// How to build a Problem in another process: bundle folder, densities, simulation settings.
struct ProblemSource {
  std::string bundle;                   ///< bundle folder (the same path on every rank)
  std::vector<std::string> densities;   ///< densities to compile
  SimSettings sim;
};

/// Runs a batch of candidates of one generation; result i belongs to candidate i.
class Evaluator {
 public:
  virtual ~Evaluator() = default;
  /// Process back ends build their workers' Problem from `source` (throws Error naming the rank
  /// that failed); in-process evaluators need nothing. Called once, before the first evaluate().
  virtual void connect(const ProblemSource& /*source*/) {}
  virtual std::vector<Evaluation> evaluate(const Problem& problem, const std::string& density,
                                           const std::vector<Candidate>& batch) = 0;
  /// Number of evaluations it runs at once.
  virtual int workers() const = 0;
};

/// One candidate after another on the calling thread.
class SerialEvaluator : public Evaluator {
 public:
  std::vector<Evaluation> evaluate(const Problem& problem, const std::string& density,
                                   const std::vector<Candidate>& batch) override;
  int workers() const override { return 1; }
};

}  // namespace softgait::evolve
