#pragma once
/// The Problem (a genome on a mesh density -> fitness) and the Evaluators that run one generation's
/// batch of it: serial, on a thread pool, or on MPI ranks (every rank builds the same Problem from
/// a ProblemSource; only candidates and evaluations travel). Results never depend on the back end
/// or on the number of workers: simulate() is deterministic and the evaluator only places each
/// result at its candidate's index.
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

/// What the evolution keeps of one simulation.
struct Evaluation {
  double fitness = 0;   ///< distance in m, or kDivergedFitness
  double distance = 0;  ///< m
  bool diverged = false;
  std::string reason;   ///< why it diverged (empty when ok)
  int substeps = 0;     ///< substeps the simulation ran at (more than configured after a retry)
  long discarded_steps = 0;  ///< steps of the attempts that blew up before the retry that counts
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

/// `threads` worker threads (0: all hardware threads) pulling candidates from a shared counter.
class ThreadEvaluator : public Evaluator {
 public:
  explicit ThreadEvaluator(int threads = 0);
  std::vector<Evaluation> evaluate(const Problem& problem, const std::string& density,
                                   const std::vector<Candidate>& batch) override;
  int workers() const override { return m_threads; }

 private:
  int m_threads;
};

/// The evaluator of this process: on rank 0 of an MPI launch (mpirun -np N, N > 1) one that hands
/// candidates to ranks 1..N-1 (`threads` is ignored); else a SerialEvaluator for 1 thread and a
/// ThreadEvaluator otherwise (0: all cores). Throws Error on an MPI worker rank. Under MPI, create
/// it before anything that can fail: its destructor releases the workers (MPI is set up once per
/// process, so make one such evaluator per process).
std::unique_ptr<Evaluator> make_evaluator(int threads);

/// Ranks of the MPI launch this process belongs to (mpirun -np N), from the launcher's
/// environment (OMPI_COMM_WORLD_SIZE, PMI_SIZE); 1 without mpirun.
int mpi_launch_size();
/// True on ranks 1..N-1 of an MPI launch with N > 1 (read from the launcher's environment, so it
/// is safe to ask before anything else and without mpirun).
bool is_mpi_worker();
/// On an MPI worker rank: build the Problem rank 0 sends, evaluate the candidates it hands out
/// until it ends the run. Returns true when rank 0 ended the run, normally or not (rank 0 reports a
/// failure and its exit status is the job's), false when this rank lost rank 0 (MPI failed).
/// Never throws, never prints.
bool serve_mpi_worker();

}  // namespace softgait::evolve
