// The MPI back end (evolver/run/evaluator_mpi.cpp) through real `mpirun -np 3` launches of
// softgait-evolve: the same seed gives the same log.csv, best.json and events.jsonl serially, on 2
// threads and on 2 MPI workers; runs resume across back ends (threads -> MPI, and a run whose
// worker rank was SIGKILLed under mpirun -> threads); errors under MPI are one line and every rank
// exits (no hang).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "softgait/bundle.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/voxel_robot.h"
#include "run_test_util.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;
namespace fs = std::filesystem;

namespace {

// Two phases and a mesh switch, so that every kind of batch (both populations, the re-evaluation
// at the switch) crosses the back end. One substep with the stiffest, least damped starting
// material blows up, so that retries at more substeps (events.jsonl) cross it too.
const char* kConfig = R"({
  "mode": "coevolution", "population": 6, "generations": 6, "generations_per_phase": 2,
  "cull_fraction": 0.5, "steps": 20, "substeps": 1, "max_substeps": 8,
  "initial_properties": {"shear_modulus": 30000, "poisson_ratio": 0.45, "damping": 0.005, "friction": 0.8},
  "schedule": [ {"density": "low", "start_generation": 0}, {"density": "medlow", "start_generation": 5} ]
})";

// mpirun as root needs these; -q keeps mpirun's own banners out of the output.
void allow_root() {
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
}
std::string mpirun(int ranks) {
  allow_root();
  return std::string(SOFTGAIT_MPIEXEC) + " -q --oversubscribe -np " + std::to_string(ranks) + " " + SOFTGAIT_EVOLVE_EXE;
}

// Run a command (under `timeout`, so a hang fails the test instead of stalling it); exit status
// and combined output.
std::pair<int, std::string> shell(const std::string& command) {
  FILE* p = ::popen(("timeout 120 " + command + " 2>&1").c_str(), "r");
  std::string out;
  char buf[512];
  while (size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

long log_rows(const std::string& run) {
  std::error_code ec;
  if (!fs::exists(run + "/log.csv", ec)) return 0;
  const std::string log = read_file(run + "/log.csv");
  return std::count(log.begin(), log.end(), '\n') - 1;
}

// The pid of the child of `parent` whose environment says OMPI_COMM_WORLD_RANK=`rank`.
pid_t rank_pid(pid_t parent, int rank) {
  const std::string want = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(entry.path() / "stat");
    std::string s((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    const size_t close = s.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(s.substr(close + 2));
    char state = 0;
    pid_t ppid = 0;
    rest >> state >> ppid;
    if (ppid != parent) continue;
    std::ifstream env(entry.path() / "environ");
    std::string var;
    while (std::getline(env, var, '\0'))
      if (var == want) return static_cast<pid_t>(std::stol(name));
  }
  return -1;
}

}  // namespace

TEST(Mpi, SerialThreadsAndMpiRanksGiveTheSameRun) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kConfig);
  start_run(options(bundle, config, t / "serial", 1));
  start_run(options(bundle, config, t / "threads", 2));
  const auto [code, out] = shell(mpirun(3) + " run " + bundle + " --config " + config + " -o " + (t / "mpi"));
  ASSERT_EQ(code, 0) << out;
  for (const std::string run : {"threads", "mpi"}) {
    EXPECT_EQ(log_without_time(t / "serial"), log_without_time(t / run)) << run;
    EXPECT_EQ(text(t / "serial/best.json"), text(t / run + "/best.json")) << run;
    EXPECT_EQ(text(t / "serial/events.jsonl"), text(t / run + "/events.jsonl")) << run;
  }
  EXPECT_NE(text(t / "serial/events.jsonl").find(R"("event":"retried")"), std::string::npos);
  // Rank 0 alone reports: the progress lines and one summary line.
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 7) << out;
}

TEST(Mpi, RunsResumeAcrossBackEnds) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t), config = write_config(t, kConfig);
  start_run(options(bundle, config, t / "whole", 1));
  // Started on threads, continued on 2 MPI workers.
  RunOptions part = options(bundle, config, t / "part", 2);
  part.stop_after = 2;
  EXPECT_EQ(start_run(part).next_generation, 2);
  const auto [code, out] = shell(mpirun(3) + " resume " + (t / "part"));
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(log_without_time(t / "whole"), log_without_time(t / "part"));
  EXPECT_EQ(text(t / "whole/best.json"), text(t / "part/best.json"));
  EXPECT_EQ(text(t / "whole/events.jsonl"), text(t / "part/events.jsonl"));
}

TEST(Mpi, RunWhoseWorkerRankDiesResumesOnThreads) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const std::string config = write_config(t, R"({
    "population": 6, "generations": 8, "generations_per_phase": 2, "steps": 150,
    "schedule": [ {"density": "low", "start_generation": 0} ] })");
  const std::string run = t / "killed";
  allow_root();
  const std::string err = t / "stderr.txt";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::freopen(err.c_str(), "w", stderr);
    ::execl(SOFTGAIT_MPIEXEC, SOFTGAIT_MPIEXEC, "-q", "--oversubscribe", "-np", "3", SOFTGAIT_EVOLVE_EXE, "run",
            bundle.c_str(), "--config", config.c_str(), "-o", run.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Once two generations are logged, SIGKILL worker rank 2; mpirun then stops the job.
  for (int i = 0; i < 60000 && log_rows(run) < 2; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const pid_t worker = rank_pid(pid, 2);
  ASSERT_GT(worker, 0);
  ::kill(worker, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << "mpirun finished normally: the kill came too late";
  const json::Json cp = json::read(run + "/checkpoint.json");
  EXPECT_LT(cp["generation"].get<long long>(), 8);
  EXPECT_GE(cp["generation"].get<long long>(), 1);
  // Rank 0 said why in one line (it may also have been stopped before printing anything else).
  const std::string said = text(err);
  EXPECT_NE(said.find("softgait-evolve: " + run + ": stopped by SIGTERM"), std::string::npos) << said;
  // Continue on threads; the result is the uninterrupted serial run.
  resume_run(run, 2);
  start_run(options(bundle, config, t / "whole", 1));
  EXPECT_EQ(log_without_time(t / "whole"), log_without_time(run));
  EXPECT_EQ(text(t / "whole/best.json"), text(run + "/best.json"));
}

TEST(Mpi, ErrorsAreOneLineAndEveryRankExits) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const std::string bad = write_config(t, R"({"populaton": 40})", "bad.json");
  // A bad config: rank 0 reports and exits non-zero; the workers are released (and exit 0, so that
  // mpirun does not stop rank 0 before it has printed).
  auto [code, out] = shell(mpirun(3) + " run " + bundle + " --config " + bad + " -o " + (t / "x"));
  EXPECT_NE(code, 0);
  EXPECT_EQ(out, "softgait-evolve: " + bad + ": populaton: unknown key\n");
  EXPECT_FALSE(fs::exists(t / "x"));
  // A missing bundle.
  std::tie(code, out) = shell(mpirun(3) + " run " + (t / "missing.bundle") + " -o " + (t / "y"));
  EXPECT_NE(code, 0);
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_NE(out.find("missing.bundle"), std::string::npos) << out;
  // A command-line error, parsed alike by every rank.
  std::tie(code, out) = shell(mpirun(3) + " run " + bundle + " --bogus");
  EXPECT_NE(code, 0);
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  // Resume of a folder that is not a run.
  std::tie(code, out) = shell(mpirun(3) + " resume " + (t / "nothing"));
  EXPECT_NE(code, 0);
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
}

// The launch is read from what each launcher sets: Open MPI's mpirun, PMI (MPICH, Intel MPI, srun
// --mpi=pmi2) and PMIx under srun (srun --mpi=pmix); srun without an MPI plugin is refused, since
// each task would run the whole job alone; a batch script's own SLURM_NTASKS is no launch.
TEST(Mpi, LaunchersAreRecognisedFromTheirEnvironment) {
  const std::vector<const char*> vars = {"OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK", "PMI_SIZE", "PMI_RANK",
                                         "PMIX_RANK", "SLURM_STEP_NUM_TASKS", "SLURM_PROCID", "SLURM_NTASKS"};
  std::vector<std::pair<std::string, std::string>> saved;
  for (const char* v : vars)
    if (const char* value = std::getenv(v)) saved.emplace_back(v, value);
  struct Case {
    std::vector<std::pair<const char*, const char*>> env;
    int size;
    bool worker;
    std::string error;
  };
  const std::vector<Case> cases = {
      {{}, 1, false, ""},
      {{{"OMPI_COMM_WORLD_SIZE", "3"}, {"OMPI_COMM_WORLD_RANK", "2"}, {"PMIX_RANK", "2"}}, 3, true, ""},
      {{{"PMI_SIZE", "4"}, {"PMI_RANK", "0"}}, 4, false, ""},
      {{{"PMIX_RANK", "1"}, {"SLURM_STEP_NUM_TASKS", "5"}, {"SLURM_PROCID", "1"}}, 5, true, ""},
      {{{"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "0"}}, 1, false, ""},  // sbatch --ntasks 8, no srun
      {{{"SLURM_STEP_NUM_TASKS", "1"}, {"SLURM_PROCID", "0"}}, 1, false, ""},
      {{{"SLURM_STEP_NUM_TASKS", "4"}, {"SLURM_PROCID", "2"}}, 1, false, "srun started 4 tasks without an MPI plugin"},
      {{{"PMIX_RANK", "0"}}, 1, false, "PMIX_RANK is set but no launcher says how many ranks there are"},
  };
  for (size_t k = 0; k < cases.size(); ++k) {
    for (const char* v : vars) ::unsetenv(v);
    for (const auto& [name, value] : cases[k].env) ::setenv(name, value, 1);
    EXPECT_EQ(mpi_launch_size(), cases[k].size) << "case " << k;
    EXPECT_EQ(is_mpi_worker(), cases[k].worker) << "case " << k;
    const std::string e = mpi_launch_error();
    if (cases[k].error.empty())
      EXPECT_EQ(e, "") << "case " << k;
    else
      EXPECT_EQ(e.rfind(cases[k].error, 0), 0u) << "case " << k << ": " << e;
  }
  for (const char* v : vars) ::unsetenv(v);
  for (const auto& [name, value] : saved) ::setenv(name.c_str(), value.c_str(), 1);
}
