#pragma once
// Helpers for the run-folder tests that drive a real softgait-evolve process (test_run, test_mpi,
// test_checkpoint, test_kill): a temporary folder, the voxel quadruped bundle, and spawning the CLI.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.h"
#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/voxel_robot.h"

namespace softgait::evolve::test {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("softgait-evo-test-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

// A bundle of the voxel quadruped: "low" (56 vertices) and "medlow" (261 vertices).
inline std::string write_voxel_bundle(const std::string& dir) {
  Manifest m;
  m.model_name = "voxel.obj";
  m.source_hash = content_hash("voxel quadruped");
  m.symmetry = {{0, 0, 1}, 0};
  std::vector<Density> densities;
  for (auto [name, div] : {std::pair{"low", 1}, std::pair{"medlow", 2}}) {
    VoxelRobot r = voxel_quadruped(div);
    Density d;
    d.name = name;
    d.tet = r.mesh;
    d.surface = boundary_surface(r.mesh);
    d.muscles = r.muscles;
    densities.push_back(d);
  }
  write_bundle(dir, m, densities);
  return dir;
}

inline std::string write_text(const std::string& path, const std::string& body) {
  std::ofstream(path) << body;
  return path;
}

// The voxel bundle as `t`/voxel.bundle; a config file `t`/name; a file's text.
inline std::string write_voxel_bundle(const TempDir& t) { return write_voxel_bundle(t / "voxel.bundle"); }
inline std::string write_config(const TempDir& t, const std::string& body, const std::string& name = "exp.json") {
  return write_text(t / name, body);
}
inline std::string text(const std::string& path) { return read_file(path); }

// log.csv without the wall-time column (the last one).
inline std::string log_without_time(const std::string& run) {
  std::istringstream in(read_file(run + "/log.csv"));
  std::string line, out;
  while (std::getline(in, line)) out += line.substr(0, line.rfind(',')) + "\n";
  return out;
}

inline RunOptions options(const std::string& bundle, const std::string& config, const std::string& out,
                          int threads = 1) {
  RunOptions o;
  o.bundle = bundle;
  o.config = config;
  o.out = out;
  o.threads = threads;
  return o;
}

// Start softgait-evolve with `args`, its stderr to `err_file` (or /dev/null); `before_exec` runs in
// the child (limits, signal dispositions).
inline pid_t spawn(const std::vector<std::string>& args, const std::string& err_file = "/dev/null",
                   const std::function<void()>& before_exec = {}) {
  std::vector<std::string> all{SOFTGAIT_EVOLVE_EXE};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 2);
      ::dup2(fd, 1);
    }
    if (before_exec) before_exec();
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Run softgait-evolve to the end; returns {exit code (see wait_for), its stdout and stderr}. The
// output goes through a pipe, so a file size limit set by `before_exec` does not cut it.
inline std::pair<int, std::string> run_cli(const std::vector<std::string>& args,
                                           const std::function<void()>& before_exec = {},
                                           std::chrono::milliseconds timeout = std::chrono::seconds(300)) {
  int fds[2];
  if (::pipe(fds) != 0) return {-2, "pipe failed"};
  const int write_end = fds[1];
  const pid_t pid = spawn(args, "/dev/null", [&] {
    ::dup2(write_end, 1);
    ::dup2(write_end, 2);
    ::close(fds[0]);
    if (before_exec) before_exec();
  });
  ::close(fds[1]);
  ::fcntl(fds[0], F_SETFL, O_NONBLOCK);
  std::string out;
  char buf[4096];
  const auto end = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  bool exited = false;
  for (;;) {
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n > 0) {
      out.append(buf, static_cast<size_t>(n));
      continue;
    }
    if (n == 0) break;  // every writer closed
    if (!exited && ::waitpid(pid, &status, WNOHANG) == pid) exited = true;
    if (std::chrono::steady_clock::now() > end) {
      ::kill(pid, SIGKILL);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::close(fds[0]);
  if (!exited) {
    const bool timed_out = std::chrono::steady_clock::now() > end;
    ::waitpid(pid, &status, 0);
    if (timed_out) return {-1, out};
  }
  if (WIFEXITED(status)) return {WEXITSTATUS(status), out};
  return {128 + WTERMSIG(status), out};
}

// The message of the softgait::Error that `f` throws ("" when it throws none).

// A small co-evolution run on the voxel bundle: two phases and a mesh switch in 6 generations.
inline const char* kSmallRunConfig = R"({
  "mode": "coevolution", "population": 4, "generations": 6, "generations_per_phase": 2,
  "cull_fraction": 0.5, "steps": 20,
  "schedule": [ {"density": "low", "start_generation": 0}, {"density": "medlow", "start_generation": 5} ]
})";

// individuals.csv without its wall-time column (seconds, the second to last).
inline std::string individuals_without_time(const std::string& run) {
  std::istringstream in(read_file(run + "/individuals.csv"));
  std::string line, out;
  while (std::getline(in, line)) {
    const size_t last = line.rfind(','), before = line.rfind(',', last - 1);
    out += line.substr(0, before) + line.substr(last) + "\n";
  }
  return out;
}

// The run folder `run` holds the run `whole` does: log.csv (wall times aside), events.jsonl,
// best.json, individuals.csv (simulation times aside) and genomes.jsonl.
inline void expect_same_run(const std::string& whole, const std::string& run) {
  EXPECT_EQ(log_without_time(whole), log_without_time(run));
  EXPECT_EQ(read_file(whole + "/events.jsonl"), read_file(run + "/events.jsonl"));
  EXPECT_EQ(read_file(whole + "/best.json"), read_file(run + "/best.json"));
  EXPECT_EQ(individuals_without_time(whole), individuals_without_time(run));
  EXPECT_EQ(read_file(whole + "/genomes.jsonl"), read_file(run + "/genomes.jsonl"));
}

inline long count_lines(const std::string& s) { return static_cast<long>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace softgait::evolve::test
