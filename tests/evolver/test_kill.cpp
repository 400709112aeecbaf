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
  EXPECT_EQ(log_without_time(t / "whole"), log_without_time(run));
  EXPECT_EQ(read_file(t / "whole/events.jsonl"), read_file(run + "/events.jsonl"));
  EXPECT_EQ(read_file(t / "whole/best.json"), read_file(run + "/best.json"));
  // No temporary file of a killed process is left in the finished run folder.
  for (const auto& e : fs::directory_iterator(run)) {
    const std::string f = e.path().filename().string();
    EXPECT_TRUE(f.find(".tmp-") == std::string::npos && f.find(".new") == std::string::npos) << "left behind: " << f;
  }
}
