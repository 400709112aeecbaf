// Parallel-evaluation benchmark (docs/performance.md, "Parallel evaluation"), on a bundle such as
// the shipped quadruped's:
//   overhead   one genome through Problem + SerialEvaluator against simulate() called bare on the
//              same model and steps (interleaved, median of --repeat);
//   scaling    one generation (--population random genomes on --density) on 1 thread, on 2 threads,
//              and on 2 processes (fork) that share a counter in shared memory (the same dynamic
//              hand-out as the threads, but two heaps and no shared cache lines: the difference to
//              the threads is in-process contention, the difference to 2x is the machine); with the
//              ideal speed-up of that batch (the serial per-genome times list-scheduled on 2 workers)
//              and, under mpirun, the MPI back end's N-1 workers against 1 thread in the same run;
//              each parallel run's speed-up is against the mean of the 1-thread runs just before
//              and after it (the host's speed drifts), the summary the median over --repeat;
//   densities  ms per evaluation of each density and the exponent of time against vertex count.
// Usage: softgait_bench_eval BUNDLE [--steps 2000] [--density low] [--population 40] [--repeat 3]
//        [--modes overhead,scaling,densities] [--densities low,medlow,med]
//        mpirun -np 3 softgait_bench_eval BUNDLE --modes scaling
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/genome.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// CPU seconds of this process (all threads) and of its waited-for children.
double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  rusage kids{};
  getrusage(RUSAGE_CHILDREN, &kids);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec) + double(kids.ru_utime.tv_sec + kids.ru_stime.tv_sec) +
         1e-6 * double(kids.ru_utime.tv_usec + kids.ru_stime.tv_usec);
}

// CPU seconds of the calling thread: single-threaded timings that the machine's load does not stretch.
double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

// Random gaits; random properties too (`random_properties`), else the default material, which does
// not diverge: a diverged run stops early and would time less than a whole evaluation.
std::vector<Candidate> random_batch(size_t muscles, int n, std::uint64_t seed, bool random_properties = true) {
  std::vector<Candidate> batch;
  for (int i = 0; i < n; ++i) {
    Rng rng(seed, 0, static_cast<std::uint64_t>(i), RngPurpose::EvalCommand);
    Candidate c;
    c.gait = random_gait(rng, muscles);
    if (random_properties) c.properties = random_material(rng);
    batch.push_back(c);
  }
  return batch;
}

double timed(Evaluator& e, const Problem& p, const std::string& density, const std::vector<Candidate>& batch,
             std::vector<Evaluation>* out = nullptr, double* cpu = nullptr) {
  const double t0 = now_s(), c0 = cpu_s();
  std::vector<Evaluation> r = e.evaluate(p, density, batch);
  const double t = now_s() - t0;
  if (cpu) *cpu = cpu_s() - c0;
  if (out) *out = std::move(r);
  return t;
}

// Two forked processes pulling indices from a counter in shared memory; wall seconds.
double two_processes(const Problem& p, const std::string& density, const std::vector<Candidate>& batch, double* cpu) {
  void* mem = ::mmap(nullptr, sizeof(std::atomic<size_t>), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  auto* next = new (mem) std::atomic<size_t>(0);
  const double t0 = now_s(), c0 = cpu_s();
  pid_t kids[2];
  for (pid_t& k : kids) {
    k = ::fork();
    if (k == 0) {
      for (size_t i; (i = next->fetch_add(1)) < batch.size();) p.evaluate(density, batch[i]);
      ::_exit(0);
    }
  }
  for (pid_t k : kids) ::waitpid(k, nullptr, 0);
  const double t = now_s() - t0;
  *cpu = cpu_s() - c0;
  ::munmap(mem, sizeof(std::atomic<size_t>));
  return t;
}

// Makespan of handing `costs` out in order to `workers` workers, each taking the next when free.
double list_schedule(const std::vector<double>& costs, int workers) {
  std::vector<double> free_at(static_cast<size_t>(workers), 0.0);
  for (double c : costs) *std::min_element(free_at.begin(), free_at.end()) += c;
  return *std::max_element(free_at.begin(), free_at.end());
}

struct Args {
  std::string bundle, density = "low";
  long steps = 2000;
  int population = 40, repeat = 3;
  std::vector<std::string> modes{"overhead", "scaling", "densities"}, densities{"low", "medlow", "med"};
};

// The command line (see the usage line in main).
Args parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(k + ": expected a value");
      return argv[++i];
    };
    if (k == "--steps") a.steps = std::stol(value());
    else if (k == "--density") a.density = value();
    else if (k == "--population") a.population = std::stoi(value());
    else if (k == "--repeat") a.repeat = std::stoi(value());
    else if (k == "--modes") a.modes = split(value());
    else if (k == "--densities") a.densities = split(value());
    else if (!k.empty() && k[0] != '-' && a.bundle.empty()) a.bundle = k;
    else throw Error(k + ": unknown argument");
  }
  return a;
}

// A bare simulate() against the same simulation through Problem and SerialEvaluator.
void bench_overhead(const Problem& problem, const Args& a, const SimSettings& sim, size_t muscles) {
  const std::vector<Candidate> genomes = random_batch(muscles, 3, 7, false);
  const SoftBodyModel& model = problem.model(a.density);
  SerialEvaluator serial;
  std::vector<double> bare, through;
  int stopped = 0;  // genomes whose simulation stopped early (collapsed or diverged)
  for (int r = 0; r < a.repeat; ++r) {
    for (const Candidate& c : genomes) {
      double t0 = thread_cpu_s();
      const SimResult s = simulate(model, c.properties, c.gait, sim);
      bare.push_back(thread_cpu_s() - t0);
      if (r == 0 && s.status != SimStatus::Ok) ++stopped;
      std::vector<Evaluation> e;
      t0 = thread_cpu_s();
      e = serial.evaluate(problem, a.density, {c});
      through.push_back(thread_cpu_s() - t0);
      // The same simulation both ways: fitness, divergence and retried steps agree.
      if (e[0].fitness != s.fitness || e[0].diverged != (s.status != SimStatus::Ok) ||
          e[0].discarded_steps != s.discarded_steps)
        throw Error("overhead: the evaluator's result differs from simulate()'s");
    }
  }
  // Per genome: the ratio of the medians over the repeats, then the mean ratio.
  double ratio = 0;
  for (size_t g = 0; g < genomes.size(); ++g) {
    std::vector<double> b, t;
    for (int r = 0; r < a.repeat; ++r) {
      b.push_back(bare[r * genomes.size() + g]);
      t.push_back(through[r * genomes.size() + g]);
    }
    ratio += median(t) / median(b) / static_cast<double>(genomes.size());
  }
  std::printf("overhead %s: simulate() %.1f ms, Problem+SerialEvaluator %.1f ms (CPU, medians), ratio %.4f"
              " (%d of %zu genomes stopped early; both ways gave the same result)\n",
              a.density.c_str(), 1e3 * median(bare), 1e3 * median(through), ratio, stopped, genomes.size());
}

// One generation on 1 thread, 2 threads and 2 processes (or the MPI workers), bracketed.
void bench_scaling(const Problem& problem, const Args& a, Evaluator* mpi, size_t muscles) {
  const std::vector<Candidate> batch = random_batch(muscles, a.population, 11);
  SerialEvaluator one;
  ThreadEvaluator two(2);
  // The serial per-genome times give the ideal 2-worker speed-up of this very batch.
  std::vector<double> costs;
  int diverged = 0;
  for (const Candidate& c : batch) {
    const double t0 = now_s();
    diverged += problem.evaluate(a.density, c).diverged ? 1 : 0;
    costs.push_back(now_s() - t0);
  }
  double sum = 0;
  for (double c : costs) sum += c;

  std::printf("scaling %s, generation of %d (%d diverge): genome cost %.0f..%.0f ms, ideal 2-worker speed-up %.3f\n",
              a.density.c_str(), a.population, diverged, 1e3 * *std::min_element(costs.begin(), costs.end()),
              1e3 * *std::max_element(costs.begin(), costs.end()), sum / list_schedule(costs, 2));
  // The host's speed drifts over minutes, so every parallel run is bracketed by 1-thread runs
  // (1 thread, 2 threads, 1 thread, MPI or 2 processes, 1 thread, 2 threads, ...) and its
  // speed-up taken against the mean of the two 1-thread runs on either side of it.
  std::vector<double> t1, t2, p2, tm, c1, c2, cp, s2, s3;
  double c = 0;
  std::vector<Evaluation> r1, r2, rm;
  auto single = [&] {
    t1.push_back(timed(one, problem, a.density, batch, &r1, &c));
    c1.push_back(c);
  };
  single();
  for (int r = 0; r < a.repeat; ++r) {
    t2.push_back(timed(two, problem, a.density, batch, &r2, &c));
    c2.push_back(c);
    single();
    if (!mpi) {  // no fork() inside an MPI process
      p2.push_back(two_processes(problem, a.density, batch, &c));
      cp.push_back(c);
    }
    if (mpi) tm.push_back(timed(*mpi, problem, a.density, batch, &rm));
    single();
    const double before2 = t1[t1.size() - 3], around = t1[t1.size() - 2], after3 = t1.back();
    s2.push_back(0.5 * (before2 + around) / t2.back());
    s3.push_back(0.5 * (around + after3) / (mpi ? tm.back() : p2.back()));
    for (size_t i = 0; i < batch.size(); ++i) {
      if (r2[i].fitness != r1[i].fitness || (mpi && rm[i].fitness != r1[i].fitness))
        throw Error("scaling: a back end changed a fitness");
    }
    // CPU seconds next to wall seconds: more CPU for the same batch is contention inside the
    // machine (memory, caches, locks); equal CPU but less than 2x is cores we did not get.
    std::printf("  repeat %d: 1 thread %.2f / %.2f / %.2f s (cpu %.2f), 2 threads %.2f s (cpu %.2f, %.3fx)", r,
                before2, around, after3, c1.back(), t2.back(), c2.back(), s2.back());
    if (!mpi) std::printf(", 2 processes %.2f s (cpu %.2f, %.3fx)", p2.back(), cp.back(), s3.back());
    if (mpi) std::printf(", MPI %d workers %.2f s (%.3fx)", mpi->workers(), tm.back(), s3.back());
    std::printf("  [load %s]\n", load_average().c_str());
  }
  std::printf("scaling medians of the bracketed speed-ups: 1 thread %.2f s, 2 threads %.3fx (cpu x%.3f)", median(t1),
              median(s2), median(c2) / median(c1));
  if (!mpi) std::printf(", 2 processes %.3fx (cpu x%.3f)", median(s3), median(cp) / median(c1));
  if (mpi) std::printf(", MPI %d workers %.3fx", mpi->workers(), median(s3));
  std::printf("\n");
}

// CPU per evaluation on each density, and the exponent of its growth with the vertex count.
void bench_densities(const Problem& problem, const Args& a, size_t muscles) {
  const std::vector<Candidate> genomes = random_batch(muscles, 3, 5, false);
  std::vector<double> lx, ly;
  for (const std::string& d : a.densities) {
    std::vector<double> t;
    for (int r = 0; r < a.repeat; ++r)
      for (const Candidate& c : genomes) {
        const double t0 = thread_cpu_s();
        const Evaluation e = problem.evaluate(d, c);
        t.push_back(thread_cpu_s() - t0);
        if (e.diverged) std::printf("  (density %s: a default-material genome diverged: %s)\n", d.c_str(), e.reason.c_str());
        if (e.substeps > problem.sim().substeps)
          std::printf("  (density %s: a default-material genome ran at %d substeps, after %ld steps of blown-up attempts)\n",
                      d.c_str(), e.substeps, e.discarded_steps);
      }
    const int v = problem.model(d).vertex_count();
    std::printf("density %-8s %6d vertices %7d tets: %9.1f ms CPU per evaluation (median of %zu), %.3f ms per step\n",
                d.c_str(), v, problem.model(d).tet_count(), 1e3 * median(t), t.size(), 1e3 * median(t) / double(a.steps));
    lx.push_back(std::log(double(v)));
    ly.push_back(std::log(median(t)));
  }
  if (lx.size() >= 2) {
    double mx = 0, my = 0;
    for (size_t i = 0; i < lx.size(); ++i) mx += lx[i] / double(lx.size()), my += ly[i] / double(ly.size());
    double sxy = 0, sxx = 0;
    for (size_t i = 0; i < lx.size(); ++i) sxy += (lx[i] - mx) * (ly[i] - my), sxx += (lx[i] - mx) * (lx[i] - mx);
    std::printf("time ~ vertices^%.2f (least squares over %zu densities)\n", sxy / sxx, lx.size());
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // line by line, also into a file
  // Under mpirun, ranks 1..N-1 only evaluate what rank 0's MPI evaluator hands out.
  if (is_mpi_worker()) return serve_mpi_worker() ? 0 : 1;
  try {
    std::unique_ptr<Evaluator> mpi;
    const Args a = parse_args(argc, argv);
    if (a.bundle.empty()) throw Error("usage: softgait_bench_eval BUNDLE [--steps N] [--modes overhead,scaling,densities]");
    auto has = [&](const char* m) { return std::find(a.modes.begin(), a.modes.end(), m) != a.modes.end(); };
    if (mpi_launch_size() > 1) mpi = make_evaluator(0);
    const Bundle bundle = read_bundle(a.bundle);
    SimSettings sim;
    sim.steps = a.steps;
    std::vector<std::string> all = a.densities;
    if (std::find(all.begin(), all.end(), a.density) == all.end()) all.push_back(a.density);
    const Problem problem(bundle, all, sim);
    if (mpi) mpi->connect({a.bundle, all, sim});
    const size_t muscles = problem.muscle_names(a.density).size();
    std::printf("bundle %s, %ld steps, load average %s\n", a.bundle.c_str(), a.steps, load_average().c_str());

    if (has("overhead")) bench_overhead(problem, a, sim, muscles);
    if (has("scaling")) bench_scaling(problem, a, mpi.get(), muscles);
    if (has("densities")) bench_densities(problem, a, muscles);
    std::printf("load average at the end %s\n", load_average().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "softgait_bench_eval: %s\n", e.what());
    return 1;
  }
  return 0;
}
