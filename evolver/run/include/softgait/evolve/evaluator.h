#pragma once
/// The parallel back ends of the Evaluator interface (softgait/evolve/problem.h): a thread pool,
/// and MPI ranks (every rank builds the same Problem from a ProblemSource; only candidates and
/// evaluations travel).
#include <memory>

#include "softgait/evolve/problem.h"

namespace softgait::evolve {

/// `threads` worker threads (0: one per usable CPU) pulling candidates from a shared counter
/// (softgait/parallel.h).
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
/// ThreadEvaluator otherwise (0: one per usable CPU). Throws Error on an MPI worker rank. Under MPI, create
/// it before anything that can fail: its destructor releases the workers (MPI is set up once per
/// process, so make one such evaluator per process).
std::unique_ptr<Evaluator> make_evaluator(int threads);

/// Ask for a stop from outside, e.g. from a signal handler (async-signal-safe: it only stores
/// `signal`, which must not be 0). A ThreadEvaluator skips the candidates it has not begun, and a run
/// (run.h) returns at that evaluation boundary, its folder as the last finished generation left it.
void request_stop(int signal) noexcept;
/// The signal of the pending stop request; 0 when there is none.
int stop_requested() noexcept;
/// Forget the stop request (a run does once it has stopped for it).
void clear_stop() noexcept;

/// Ranks of the MPI launch this process belongs to, from the launcher's environment: Open MPI's
/// mpirun (OMPI_COMM_WORLD_SIZE), MPICH, Intel MPI and `srun --mpi=pmi2` (PMI_SIZE), `srun
/// --mpi=pmix` (PMIX_RANK with srun's SLURM_STEP_NUM_TASKS); 1 without a launcher.
int mpi_launch_size();
/// Why this process cannot take part in its launch, "" when it can: srun started several tasks
/// without an MPI plugin (each would run the whole job alone), or a PMIx launch names no size.
std::string mpi_launch_error();
/// True on ranks 1..N-1 of an MPI launch with N > 1 (read from the launcher's environment, so it
/// is safe to ask before anything else and without mpirun).
bool is_mpi_worker();
/// On an MPI worker rank: build the Problem rank 0 sends, evaluate the candidates it hands out
/// until it ends the run. Returns true when rank 0 ended the run, normally or not (rank 0 reports a
/// failure and its exit status is the job's), false when this rank lost rank 0 (MPI failed).
/// Never throws, never prints.
bool serve_mpi_worker();

}  // namespace softgait::evolve
