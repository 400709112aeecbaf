#pragma once
/// The one thread pool of softgait: tasks numbered 0..count-1 on a few threads, each thread taking
/// the next number from a shared counter, so the lower numbers start first. Results depend on the
/// numbers, never on the threads, when every task writes only its own slot.
#include <cstddef>
#include <functional>
#include <string>

namespace softgait {

/// CPUs this process may run on: its affinity mask (taskset, a batch scheduler's cgroup pinning),
/// at least 1; not the machine's core count.
int usable_cpus();

/// The most threads a user may ask for: far above the CPUs of any machine softgait runs on, so a
/// larger count is a typo.
inline constexpr int kMaxThreads = 4096;

/// Empty when `requested` is a thread count a user may ask for: 0 (one per usable CPU) or 1 to
/// kMaxThreads; else what is wrong, "expected 0 (one per usable CPU) or a count in [1, 4096], found
/// -2", for the caller to prefix with the setting's name (the CLI's --threads, Python's threads=).
std::string thread_request_error(long long requested);

/// Threads to run `tasks` tasks on for a request of `requested` (0: usable_cpus()): at most one
/// per task, at least 1.
int thread_count(int requested, std::size_t tasks);

/// Run task(0) .. task(count - 1) on thread_count(threads, count) threads, the calling one among
/// them. When a task throws, no further task starts, and the exception of the lowest-numbered task
/// that threw is rethrown once every thread has stopped. A thread that cannot be started leaves its
/// share to the others.
void parallel_for(std::size_t count, int threads, const std::function<void(std::size_t)>& task);

}  // namespace softgait
