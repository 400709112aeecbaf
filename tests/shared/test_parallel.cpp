// The one thread pool (softgait/parallel.h): every task once, the lowest-numbered failure whatever
// the threads, and CPUs counted from the affinity mask.
#include <gtest/gtest.h>
#include <sched.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include "softgait/parallel.h"

using namespace softgait;

TEST(Parallel, EveryTaskRunsOnceOnAnyNumberOfThreads) {
  for (int threads : {0, 1, 2, 7, 100}) {
    std::vector<int> runs(37, 0);
    parallel_for(runs.size(), threads, [&](size_t i) { ++runs[i]; });
    EXPECT_EQ(runs, std::vector<int>(37, 1)) << threads << " threads";
  }
  parallel_for(0, 4, [](size_t) { FAIL() << "no task expected"; });
}

TEST(Parallel, TheLowestNumberedFailureIsRethrownWhateverTheThreads) {
  for (int threads : {1, 2, 4}) {
    std::atomic<int> started{0};
    try {
      parallel_for(50, threads, [&](size_t i) {
        ++started;
        if (i == 3 || i == 5) throw std::runtime_error("task " + std::to_string(i));
      });
      ADD_FAILURE() << "expected an exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "task 3") << threads << " threads";
    }
    EXPECT_LT(started.load(), 50) << "tasks after a failure do not start (" << threads << " threads)";
  }
}

TEST(Parallel, CpusAreCountedFromTheAffinityMask) {
  cpu_set_t all;
  ASSERT_EQ(sched_getaffinity(0, sizeof all, &all), 0);
  EXPECT_EQ(usable_cpus(), CPU_COUNT(&all));
  int first = 0;
  while (!CPU_ISSET(first, &all)) ++first;
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(first, &one);
  ASSERT_EQ(sched_setaffinity(0, sizeof one, &one), 0);
  const int pinned = usable_cpus(), threads = thread_count(0, 10);
  ASSERT_EQ(sched_setaffinity(0, sizeof all, &all), 0);
  EXPECT_EQ(pinned, 1);
  EXPECT_EQ(threads, 1);
}

TEST(Parallel, ThreadCountIsTheRequestCappedByTheTasks) {
  EXPECT_EQ(thread_count(5, 2), 2);
  EXPECT_EQ(thread_count(3, 100), 3);
  EXPECT_EQ(thread_count(4, 0), 1);
  EXPECT_EQ(thread_count(0, 1000), usable_cpus());
}
