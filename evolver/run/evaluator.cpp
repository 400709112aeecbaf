#include "softgait/evolve/evaluator.h"

#include <string>

#include "evaluator_mpi.h"
#include "softgait/error.h"
#include "softgait/parallel.h"

namespace softgait::evolve {

ThreadEvaluator::ThreadEvaluator(int threads) : m_threads(threads > 0 ? threads : usable_cpus()) {}

std::vector<Evaluation> ThreadEvaluator::evaluate(const Problem& problem, const std::string& density,
                                                  const std::vector<Candidate>& batch) {
  std::vector<Evaluation> out(batch.size());
  parallel_for(batch.size(), m_threads, [&](size_t i) { out[i] = problem.evaluate(density, batch[i]); });
  return out;
}

std::unique_ptr<Evaluator> make_evaluator(int threads) {
  if (mpi_launch_size() > 1) {
    if (detail::mpi_launch_rank() > 0)
      throw Error("MPI rank " + std::to_string(detail::mpi_launch_rank()) +
                  " is a worker: it serves rank 0 (serve_mpi_worker) and has no evaluator of its own");
    return detail::make_mpi_evaluator();
  }
  if (threads == 1) return std::make_unique<SerialEvaluator>();
  return std::make_unique<ThreadEvaluator>(threads);
}

}  // namespace softgait::evolve
