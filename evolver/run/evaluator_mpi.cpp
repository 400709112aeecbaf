// The MPI back end: rank 0 runs the evolution and hands candidates to ranks 1..N-1 one at a time
// (a worker's result is its request for the next one), so slow and fast densities balance by
// themselves. Each worker reads the bundle once and builds the same Problem from the ProblemSource
// rank 0 sends; after that only candidates (index, density, gait, properties) and evaluations
// (index, fitness, distance, diverged, reason) travel, as raw bytes: doubles stay bit-exact.
// The only file that calls MPI.
#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>

#include "evaluator_mpi.h"
#include "softgait/error.h"

namespace softgait::evolve {

namespace {

// Rank 0 -> worker: kSetup (ProblemSource), kWork (a candidate), kStop (1 byte: 0 ok, 1 failed).
// Worker -> rank 0: kReady (setup done), kResult (an evaluation), kFailed (an error message).
enum Tag : int { kSetup = 1, kReady, kWork, kResult, kFailed, kStop };

// Workers are started from the same executable (mpirun), so a trivially copyable struct travels
// as its bytes, whatever fields the simulation adds later.
static_assert(std::is_trivially_copyable_v<SimSettings>, "SimSettings must stay plain data to travel as bytes");
static_assert(std::is_trivially_copyable_v<MuscleWave> && std::is_trivially_copyable_v<Material>,
              "genes must stay plain data to travel as bytes");

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    m_bytes.insert(m_bytes.end(), p, p + sizeof v);
  }
  void put_string(const std::string& s) {
    put(static_cast<std::uint64_t>(s.size()));
    m_bytes.insert(m_bytes.end(), s.begin(), s.end());
  }
  const std::vector<char>& bytes() const { return m_bytes; }

 private:
  std::vector<char> m_bytes;
};

class Reader {
 public:
  explicit Reader(const std::vector<char>& bytes) : m_bytes(bytes) {}
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, m_bytes.data() + m_at, sizeof v);
    m_at += sizeof v;
    return v;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s(m_bytes.data() + m_at, n);
    m_at += n;
    return s;
  }

 private:
  void need(size_t n) const {
    if (m_bytes.size() - m_at < n) throw Error("MPI: truncated message");
  }
  const std::vector<char>& m_bytes;
  size_t m_at = 0;
};

std::vector<char> encode(const ProblemSource& s) {
  Writer w;
  w.put_string(s.bundle);
  w.put(static_cast<std::uint64_t>(s.densities.size()));
  for (const std::string& d : s.densities) w.put_string(d);
  w.put(s.sim);
  return w.bytes();
}
ProblemSource decode_source(const std::vector<char>& bytes) {
  Reader r(bytes);
  ProblemSource s;
  s.bundle = r.get_string();
  const auto n = r.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) s.densities.push_back(r.get_string());
  s.sim = r.get<SimSettings>();
  return s;
}

std::vector<char> encode(std::uint64_t index, const std::string& density, const Candidate& c) {
  Writer w;
  w.put(index);
  w.put_string(density);
  w.put(static_cast<std::uint64_t>(c.gait.size()));
  for (const MuscleWave& m : c.gait) w.put(m);
  w.put(c.properties);
  return w.bytes();
}
Candidate decode_candidate(const std::vector<char>& bytes, std::uint64_t* index, std::string* density) {
  Reader r(bytes);
  *index = r.get<std::uint64_t>();
  *density = r.get_string();
  Candidate c;
  c.gait.resize(r.get<std::uint64_t>());
  for (MuscleWave& m : c.gait) m = r.get<MuscleWave>();
  c.properties = r.get<Material>();
  return c;
}

std::vector<char> encode(std::uint64_t index, const Evaluation& e) {
  Writer w;
  w.put(index);
  w.put(e.fitness);
  w.put(e.distance);
  w.put(static_cast<std::uint8_t>(e.diverged));
  w.put_string(e.reason);
  w.put(static_cast<std::int64_t>(e.substeps));
  w.put(static_cast<std::int64_t>(e.discarded_steps));
  w.put(e.seconds);
  return w.bytes();
}
Evaluation decode_evaluation(const std::vector<char>& bytes, std::uint64_t* index) {
  Reader r(bytes);
  *index = r.get<std::uint64_t>();
  Evaluation e;
  e.fitness = r.get<double>();
  e.distance = r.get<double>();
  e.diverged = r.get<std::uint8_t>() != 0;
  e.reason = r.get_string();
  e.substeps = static_cast<int>(r.get<std::int64_t>());
  e.discarded_steps = static_cast<long>(r.get<std::int64_t>());
  e.seconds = r.get<double>();
  return e;
}

std::vector<char> text_bytes(const std::string& s) { return {s.begin(), s.end()}; }

void send(int rank, Tag tag, const std::vector<char>& bytes) {
  MPI_Send(bytes.data(), static_cast<int>(bytes.size()), MPI_BYTE, rank, tag, MPI_COMM_WORLD);
}

// The longest sleep between two polls, in microseconds. Rank 0 waits all the time, so a longer
// pause costs less of its core, but a result waits up to that long for rank 0, and so does a
// worker for its next candidate: 1 ms keeps short evaluations (about 0.1 s) scaling near the
// batch's limit at about 1.5% of a core (docs/performance.md, Parallel evaluation).
constexpr useconds_t kMaxPollPause = 1000;

// Wait for the next message from `source` (or MPI_ANY_SOURCE) and receive it. Polls with a short
// sleep instead of MPI_Recv: OpenMPI's blocking receive spins a core, which on a small machine
// would take a core from the workers (rank 0 waits all the time, a worker between candidates).
std::vector<char> receive(int source, MPI_Status* status) {
  int flag = 0;
  for (useconds_t pause = 20;; pause = std::min<useconds_t>(pause * 2, kMaxPollPause)) {
    MPI_Iprobe(source, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, status);
    if (flag) break;
    ::usleep(pause);
  }
  int count = 0;
  MPI_Get_count(status, MPI_BYTE, &count);
  std::vector<char> bytes(static_cast<size_t>(count));
  MPI_Recv(bytes.data(), count, MPI_BYTE, status->MPI_SOURCE, status->MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return bytes;
}

// MPI may be initialised and finalised once per process: one evaluator or one worker session.
bool g_mpi_used = false;

int init_mpi() {
  if (g_mpi_used) throw Error("MPI: one MPI session per process (MPI cannot be initialised twice)");
  g_mpi_used = true;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  int size = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  return size;
}

long env_long(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtol(v, nullptr, 10) : -1;
}

// Rank 0 of an MPI launch: hands out candidates, one in flight per worker.
class MpiEvaluator : public Evaluator {
 public:
  MpiEvaluator() : m_uncaught(std::uncaught_exceptions()) {
    m_size = init_mpi();
    m_busy.assign(static_cast<size_t>(m_size), false);
  }

  // Release the workers: collect what they still compute, then tell them how the run ended (failed
  // when we are unwinding an exception), so every rank leaves MPI_Finalize and nobody hangs.
  ~MpiEvaluator() override {
    const bool failed = std::uncaught_exceptions() > m_uncaught || m_failed;
    for (int w = 1; w < m_size; ++w) {
      if (!m_busy[static_cast<size_t>(w)]) continue;
      MPI_Status status;
      receive(w, &status);
    }
    const std::vector<char> stop{static_cast<char>(failed ? 1 : 0)};
    for (int w = 1; w < m_size; ++w) send(w, kStop, stop);
    MPI_Finalize();
  }

  void connect(const ProblemSource& source) override {
    const std::vector<char> bytes = encode(source);
    for (int w = 1; w < m_size; ++w) {
      send(w, kSetup, bytes);
      m_busy[static_cast<size_t>(w)] = true;
    }
    std::string error;
    int error_rank = m_size;
    for (int n = 1; n < m_size; ++n) {
      MPI_Status status;
      const std::vector<char> reply = receive(MPI_ANY_SOURCE, &status);
      m_busy[static_cast<size_t>(status.MPI_SOURCE)] = false;
      if (status.MPI_TAG == kFailed && status.MPI_SOURCE < error_rank) {
        error_rank = status.MPI_SOURCE;
        error.assign(reply.begin(), reply.end());
      }
    }
    if (error_rank < m_size) fail(error_rank, error);
    m_connected = true;
  }

  std::vector<Evaluation> evaluate(const Problem& problem, const std::string& density,
                                   const std::vector<Candidate>& batch) override {
    if (!m_connected) throw Error("MPI evaluator: connect() was not called");
    problem.model(density);  // an unknown density fails here, like the other back ends, not on a worker
    std::vector<Evaluation> out(batch.size());
    size_t next = 0, done = 0;
    auto hand_out = [&](int worker) {
      send(worker, kWork, encode(next, density, batch[next]));
      m_busy[static_cast<size_t>(worker)] = true;
      ++next;
    };
    for (int w = 1; w < m_size && next < batch.size(); ++w) hand_out(w);
    while (done < batch.size()) {
      MPI_Status status;
      const std::vector<char> reply = receive(MPI_ANY_SOURCE, &status);
      m_busy[static_cast<size_t>(status.MPI_SOURCE)] = false;
      if (status.MPI_TAG != kResult) fail(status.MPI_SOURCE, std::string(reply.begin(), reply.end()));
      std::uint64_t index = 0;
      Evaluation e = decode_evaluation(reply, &index);
      if (index >= batch.size()) fail(status.MPI_SOURCE, "result for candidate " + std::to_string(index) + " of " +
                                                             std::to_string(batch.size()));
      out[index] = std::move(e);
      ++done;
      if (next < batch.size()) hand_out(status.MPI_SOURCE);
    }
    return out;
  }

  int workers() const override { return m_size - 1; }

 private:
  [[noreturn]] void fail(int rank, const std::string& what) {
    m_failed = true;
    throw Error("MPI rank " + std::to_string(rank) + ": " + what);
  }

  int m_size = 1;
  int m_uncaught = 0;
  bool m_connected = false;
  bool m_failed = false;
  std::vector<bool> m_busy;  // per rank: a reply is still due
};

}  // namespace

namespace {

// The launch as the launcher's environment describes it: {size, rank}, size 1 when there is none.
// A launcher that starts several processes without telling them how to form one MPI world (srun
// without an MPI plugin) is {-N, rank}.
std::pair<long, long> launch_from_environment() {
  if (env_long("OMPI_COMM_WORLD_SIZE") > 0) return {env_long("OMPI_COMM_WORLD_SIZE"), env_long("OMPI_COMM_WORLD_RANK")};
  if (env_long("PMI_SIZE") > 0) return {env_long("PMI_SIZE"), env_long("PMI_RANK")};  // MPICH, Intel MPI, srun --mpi=pmi2
  const long step_tasks = env_long("SLURM_STEP_NUM_TASKS");  // set by srun for the tasks of a step only
  if (env_long("PMIX_RANK") >= 0) return {step_tasks > 0 ? step_tasks : 0, env_long("PMIX_RANK")};  // srun --mpi=pmix
  if (step_tasks > 1) return {-step_tasks, env_long("SLURM_PROCID")};
  return {1, 0};
}

}  // namespace

int mpi_launch_size() {
  const long size = launch_from_environment().first;
  return size > 1 ? static_cast<int>(size) : 1;
}

std::string mpi_launch_error() {
  const long size = launch_from_environment().first;
  if (size == 0)
    return "PMIX_RANK is set but no launcher says how many ranks there are (expected OMPI_COMM_WORLD_SIZE from "
           "mpirun or SLURM_STEP_NUM_TASKS from srun)";
  if (size < 0)
    return "srun started " + std::to_string(-size) + " tasks without an MPI plugin, so each would run alone: use "
           "`srun --mpi=pmix` (or pmi2), or mpirun, or one task with --threads";
  return "";
}

namespace detail {

int mpi_launch_rank() {
  if (mpi_launch_size() <= 1) return 0;
  const long rank = launch_from_environment().second;
  return rank > 0 ? static_cast<int>(rank) : 0;
}

std::unique_ptr<Evaluator> make_mpi_evaluator() { return std::make_unique<MpiEvaluator>(); }

}  // namespace detail

bool is_mpi_worker() { return detail::mpi_launch_rank() > 0; }

bool serve_mpi_worker() {
  try {
    init_mpi();
  } catch (...) {
    return false;
  }
  std::optional<Problem> problem;
  bool ok = true;
  for (;;) {
    MPI_Status status;
    std::vector<char> message;
    try {
      message = receive(0, &status);
    } catch (...) {
      ok = false;
      break;
    }
    if (status.MPI_TAG == kStop) {
      // A coordinated stop, of a finished or of a failed run: rank 0 reports a failure and carries
      // the job's exit status. A worker exiting non-zero here would make mpirun kill rank 0 before
      // it has printed its error.
      ok = true;
      break;
    }
    // Any failure here is reported to rank 0, which ends the run and sends kStop.
    try {
      if (status.MPI_TAG == kSetup) {
        const ProblemSource source = decode_source(message);
        problem.emplace(read_bundle(source.bundle), source.densities, source.sim);
        send(0, kReady, {});
      } else if (status.MPI_TAG == kWork) {
        if (!problem) throw Error("candidate before the problem");
        std::uint64_t index = 0;
        std::string density;
        const Candidate c = decode_candidate(message, &index, &density);
        send(0, kResult, encode(index, problem->evaluate(density, c)));
      } else {
        throw Error("unexpected message tag " + std::to_string(status.MPI_TAG));
      }
    } catch (const std::exception& e) {
      ok = false;
      send(0, kFailed, text_bytes(e.what()));
    } catch (...) {
      ok = false;
      send(0, kFailed, text_bytes("unknown error"));
    }
  }
  MPI_Finalize();
  return ok;
}

}  // namespace softgait::evolve
