// SIGKILL a real softgait-evolve run at 10 seeded-random moments (during evaluation, while the
// checkpoint is being written, right after it landed, while the logs are written), resume it each
// time, and require: after every kill a checkpoint is readable and resume works, and the finished
// run's log.csv (wall time aside), events.jsonl and best.json equal an uninterrupted run's.
#include "checkpoint.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <random>

#include "run_test_util.h"
#include "softgait/error.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

const char* kConfig = R"({
  "mode": "coevolution", "population": 4, "generations": 20, "generations_per_phase": 3,
  "cull_fraction": 0.5, "steps": 20,
  "schedule": [ {"density": "low", "start_generation": 0} ] })";

bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

long long mtime_ns(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return -1;
  return static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
}

bool alive(pid_t pid, int* status) { return ::waitpid(pid, status, WNOHANG) == 0; }

// Spin (no sleep: the moments to hit are a few ms long) until `ready` or the child exits or 60 s
// pass; false unless `ready`.
bool spin_until(pid_t pid, int* status, const std::function<bool()>& ready) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  for (long i = 0;; ++i) {
    if (ready()) return true;
    if (i % 256 == 0 && (!alive(pid, status) || std::chrono::steady_clock::now() > end)) return false;
  }
}

enum class Moment { Evaluation, CheckpointWrite, AfterCheckpoint, LogWrite };
const char* name(Moment m) {
  switch (m) {
    case Moment::Evaluation: return "during evaluation (random delay)";
    case Moment::CheckpointWrite: return "while checkpoint.json.new is written";
    case Moment::AfterCheckpoint: return "right after checkpoint.json changed";
    default: return "while log.csv is written";
  }
}

}  // namespace

TEST(Kill, TenRandomSigkillsAndResumesGiveTheUninterruptedRun) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t / "voxel.bundle");
  const std::string config = write_text(t / "exp.json", kConfig);
  const std::string hash = bundle_hash(read_bundle(bundle).manifest);
  const RunSummary whole = start_run(options(bundle, config, t / "whole"));
  ASSERT_TRUE(whole.finished);
  const double generation_ms =
      1000.0 * load_checkpoint(t / "whole", hash).state.elapsed_seconds / static_cast<double>(whole.next_generation);

  const std::string run = t / "killed";
  std::mt19937_64 rng(8);  // issue #8
  const std::vector<Moment> moments = {Moment::Evaluation,      Moment::CheckpointWrite, Moment::AfterCheckpoint,
                                       Moment::LogWrite,        Moment::Evaluation,      Moment::CheckpointWrite,
                                       Moment::AfterCheckpoint, Moment::Evaluation,      Moment::CheckpointWrite,
                                       Moment::Evaluation};
  int mid_checkpoint = 0, fell_back = 0, restarted = 0, hit = 0;
  std::string history;
  for (size_t k = 0; k < moments.size(); ++k) {
    const std::string err = t / ("child" + std::to_string(k) + ".err");
    // One evaluation thread leaves the other core to the spinning parent.
    const pid_t pid = k == 0 ? spawn({"run", bundle, "--config", config, "-o", run, "--threads", "1"}, err)
                             : spawn({"resume", run, "--threads", "1"}, err);
    ASSERT_GT(pid, 0);
    int status = 0;
    bool ready = true;
    // The first kill waits for config.json: before it exists there is no run folder to resume.
    if (k == 0) ready = spin_until(pid, &status, [&] { return exists(run + "/config.json"); });
    const std::string tmp_suffix = ".tmp-" + std::to_string(pid);
    const long long cp_time = mtime_ns(run + "/checkpoint.json");
    switch (moments[k]) {
      case Moment::Evaluation: {
        const auto delay = std::chrono::microseconds(static_cast<long long>(
            std::uniform_real_distribution<double>(0.0, 1.5 * generation_ms)(rng) * 1000.0));
        std::this_thread::sleep_for(delay);
        ready = ready && alive(pid, &status);
        break;
      }
      case Moment::CheckpointWrite:
        ready = ready && spin_until(pid, &status, [&] {
                  return exists(run + "/checkpoint.json.new" + tmp_suffix) || exists(run + "/checkpoint.json.new");
                });
        break;
      case Moment::AfterCheckpoint:
        ready = ready && spin_until(pid, &status, [&] { return mtime_ns(run + "/checkpoint.json") != cp_time; });
        break;
      case Moment::LogWrite:
        ready = ready && spin_until(pid, &status, [&] { return exists(run + "/log.csv" + tmp_suffix); });
        break;
    }
    if (ready) {
      // A few µs more at random, to land at different points of the write and rename sequence.
      const auto until =
          std::chrono::steady_clock::now() + std::chrono::microseconds(std::uniform_int_distribution<int>(0, 200)(rng));
      while (std::chrono::steady_clock::now() < until) {
      }
    }
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    // A moment that never came because the run reached its end first is a miss, not a fault (the
    // checkpoint's short write can fall between two of the parent's time slices when both share a
    // core); the run is then finished, and no kill is left to make.
    if (!ready && WIFEXITED(status) && WEXITSTATUS(status) == 0) {
      history += "kill " + std::to_string(k) + " " + name(moments[k]) + ": missed, the run finished first\n";
      break;
    }
    ASSERT_TRUE(WIFSIGNALED(status)) << "kill " << k << " (" << name(moments[k]) << "): the child exited with "
                                     << WEXITSTATUS(status) << " before it was killed: " << read_file(err);
    hit += ready;
    const bool mid = exists(run + "/checkpoint.json.new" + tmp_suffix) || exists(run + "/checkpoint.json.new");
    mid_checkpoint += mid;
    // At least one checkpoint is readable after every kill (resume never fails).
    LoadedCheckpoint loaded;
    ASSERT_NO_THROW(loaded = load_checkpoint(run, hash)) << "after kill " << k << " (" << name(moments[k]) << ")";
    // A kill never damages checkpoint.json (it is replaced by rename only), so resume never needs
    // checkpoint.prev.json; before the first checkpoint it restarts generation 0.
    fell_back += loaded.found && !loaded.warning.empty();
    restarted += !loaded.found;
    history += "kill " + std::to_string(k) + " " + name(moments[k]) + (mid ? ", mid-checkpoint" : "") +
               ": resumes from generation " + std::to_string(loaded.found ? loaded.state.generation : 0) +
               (loaded.warning.empty() ? "" : " (" + loaded.warning + ")") + "\n";
  }
  std::printf("%s%d of 10 kills at the intended moment, %d mid-checkpoint, %d before the first checkpoint\n",
              history.c_str(), hit, mid_checkpoint, restarted);
  EXPECT_GE(hit, 8) << history;  // the moments were reached, not skipped by an exiting child
  EXPECT_EQ(fell_back, 0) << history;
  const auto [code, out] = run_cli({"resume", run, "--threads", "2"});
  ASSERT_EQ(code, 0) << out;
  expect_same_run(t / "whole", run);
  // No temporary file of a killed process is left in the finished run folder.
  for (const auto& e : fs::directory_iterator(run)) {
    const std::string f = e.path().filename().string();
    EXPECT_TRUE(f.find(".tmp-") == std::string::npos && f.find(".new") == std::string::npos) << "left behind: " << f;
  }
}

namespace {

long log_rows(const std::string& run) {
  if (!exists(run + "/log.csv")) return 0;
  const std::string csv = read_file(run + "/log.csv");
  return std::max(0L, static_cast<long>(std::count(csv.begin(), csv.end(), '\n')) - 1);
}

}  // namespace

// SIGTERM (a scheduler's end of job) and SIGINT (Ctrl-C) stop a run at an evaluation boundary: one
// line says how to resume, the exit status is 128 + the signal, log.csv ends at the checkpoint's
// generation; a second signal stops at once. Resumed, the run is the uninterrupted one.
TEST(Kill, SigtermAndSigintStopAtAnEvaluationBoundaryAndTheRunResumes) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t / "voxel.bundle");
  const std::string config = write_text(t / "exp.json", R"({
  "mode": "coevolution", "population": 4, "generations": 10, "generations_per_phase": 3,
  "cull_fraction": 0.5, "steps": 400, "schedule": [ {"density": "low", "start_generation": 0} ] })");
  const std::string hash = bundle_hash(read_bundle(bundle).manifest);
  ASSERT_TRUE(start_run(options(bundle, config, t / "whole")).finished);
  const std::string run = t / "stopped";
  struct Stop {
    std::vector<int> signals;
    const char* expected;
  };
  // A second signal stops at once, in the middle of an evaluation of about a second (20000 steps).
  {
    const std::string slow = write_text(t / "slow.json", R"({"population": 4, "generations": 2, "steps": 20000,
      "schedule": [ {"density": "low", "start_generation": 0} ] })");
    const std::string err = t / "twice.err";
    const pid_t pid = spawn({"run", bundle, "--config", slow, "-o", t / "twice", "--threads", "1"}, err);
    int status = 0;
    ASSERT_TRUE(spin_until(pid, &status, [&] { return exists(t / "twice/log.csv"); })) << read_file(err);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    ::kill(pid, SIGINT);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // two pending signals would be one
    ::kill(pid, SIGINT);
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 128 + SIGINT);
    EXPECT_NE(read_file(err).find("stopped at once by a second signal; its last checkpoint is intact: continue with "
                                  "`softgait-evolve resume " + t / "twice" + "`"),
              std::string::npos)
        << read_file(err);
  }
  const std::vector<Stop> stops = {{{SIGTERM}, "stopped by SIGTERM after generation "},
                                   {{SIGINT}, "stopped by SIGINT after generation "}};
  for (size_t k = 0; k < stops.size(); ++k) {
    const std::string err = t / ("child" + std::to_string(k) + ".err");
    const long rows = log_rows(run);
    const pid_t pid = k == 0 ? spawn({"run", bundle, "--config", config, "-o", run, "--threads", "2"}, err)
                             : spawn({"resume", run, "--threads", "1"}, err);
    ASSERT_GT(pid, 0);
    int status = 0;
    ASSERT_TRUE(spin_until(pid, &status, [&] { return log_rows(run) > rows; })) << read_file(err);
    for (int s : stops[k].signals) ::kill(pid, s);
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << "stop " << k << ": killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 128 + stops[k].signals.front()) << read_file(err);
    const std::string said = read_file(err);
    EXPECT_NE(said.find(stops[k].expected), std::string::npos) << said;
    EXPECT_NE(said.find("continue with `softgait-evolve resume " + run + "`"), std::string::npos) << said;
    const LoadedCheckpoint loaded = load_checkpoint(run, hash);
    ASSERT_TRUE(loaded.found && loaded.warning.empty()) << loaded.warning;
    EXPECT_EQ(log_rows(run), loaded.state.generation);  // stopped at a boundary: logs end at the checkpoint
    EXPECT_NE(said.find("after generation " + std::to_string(loaded.state.generation - 1) + " "), std::string::npos)
        << said;
  }
  const auto [code, out] = run_cli({"resume", run, "--threads", "2"});
  ASSERT_EQ(code, 0) << out;
  expect_same_run(t / "whole", run);
}
