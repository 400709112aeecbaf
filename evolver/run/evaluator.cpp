#include "softgait/evolve/evaluator.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <string>
#include <thread>

#include "evaluator_mpi.h"
#include "softgait/error.h"

namespace softgait::evolve {

ThreadEvaluator::ThreadEvaluator(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::thread::hardware_concurrency());
  m_threads = threads < 1 ? 1 : threads;
}

std::vector<Evaluation> ThreadEvaluator::evaluate(const Problem& problem, const std::string& density,
                                                  const std::vector<Candidate>& batch) {
  std::vector<Evaluation> out(batch.size());
  std::atomic<size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < batch.size();) {
      try {
        out[i] = problem.evaluate(density, batch[i]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = batch.size();
      }
    }
  };
  const size_t n = std::min(static_cast<size_t>(m_threads), batch.size());
  std::vector<std::thread> pool;
  for (size_t t = 1; t < n; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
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
