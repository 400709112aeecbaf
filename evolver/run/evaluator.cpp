#include "softgait/evolve/evaluator.h"

#include <atomic>
#include <string>

#include "evaluator_mpi.h"
#include "softgait/error.h"
#include "softgait/parallel.h"

namespace softgait::evolve {

namespace {
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "request_stop must be async-signal-safe");
}  // namespace

void request_stop(int signal) noexcept { g_stop_signal.store(signal, std::memory_order_relaxed); }
int stop_requested() noexcept { return g_stop_signal.load(std::memory_order_relaxed); }
void clear_stop() noexcept { g_stop_signal.store(0, std::memory_order_relaxed); }

ThreadEvaluator::ThreadEvaluator(int threads) : m_threads(threads > 0 ? threads : usable_cpus()) {}

std::vector<Evaluation> ThreadEvaluator::evaluate(const Problem& problem, const std::string& density,
                                                  const std::vector<Candidate>& batch) {
  std::vector<Evaluation> out(batch.size());
  parallel_for(batch.size(), m_threads, [&](size_t i) {
    if (!stop_requested()) out[i] = problem.evaluate(density, batch[i]);
  });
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
