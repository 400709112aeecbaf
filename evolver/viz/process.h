#pragma once
// Running helper programs (ffmpeg, ffprobe, gnuplot) without a shell, and scratch folders.
// Internal to evolver/viz.
#include <string>
#include <vector>

namespace softgait::evolve::detail {

/// Absolute path of `name` found on PATH (or `name` itself when it contains a '/' and is
/// executable); empty when there is none.
std::string find_program(const std::string& name);

/// Exit state and captured output of a finished child process.
struct ProcessResult {
  int exit_code = -1;   ///< exit status, or -1 when killed by a signal
  int signal = 0;       ///< the signal that killed it, 0 when it exited
  std::string out, err; ///< captured stdout and stderr (each capped at 1 MiB)
  bool ok() const { return exit_code == 0; }
};

/// Run argv (argv[0] looked up on PATH) with posix_spawn: no shell, stdin from /dev/null, stdout and
/// stderr captured. Throws Error when the program is not found or cannot be started.
ProcessResult run_process(const std::vector<std::string>& argv);

/// Last non-empty line of a program's stderr (for one-line error messages), at most 300 characters.
std::string last_line(const std::string& text);

/// A fresh private folder under $TMPDIR (or /tmp), removed with its contents on destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix);
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return m_path; }

 private:
  std::string m_path;
};

/// Create `dir` and its parents if missing; throws Error naming it on failure.
void make_dirs(const std::string& dir);

}  // namespace softgait::evolve::detail
