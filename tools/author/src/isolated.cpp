// A child process for work that third-party code may crash or hang on (isolated.h).
#include "isolated.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "import_parts.h"
#include "softgait/error.h"

namespace softgait::author::isolated {
namespace {

using import_detail::fmt_seconds;
using import_detail::one_line;

bool write_all(int fd, const std::string& data) {
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// A private working directory under the system's temporary one, removed with this object.
struct ScratchDir {
  std::string path;
  ScratchDir() {
    std::error_code ec;
    std::string pattern = (std::filesystem::temp_directory_path(ec) / "softgait-XXXXXX").string();
    if (ec) pattern = "/tmp/softgait-XXXXXX";
    if (::mkdtemp(pattern.data())) path = pattern;
  }
  ~ScratchDir() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);
  }
};

}  // namespace

std::string run(const Task& task, const std::function<std::string()>& work) {
  const auto error = [&](const std::string& what) { return Error(task.name, 0, what + task.expected); };
  const std::string start_failure = "cannot start " + task.who + " " + task.doing + ": ";
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw error(start_failure + std::strerror(errno));
  // The child's stderr (assimp prints its assertion failures there, CGAL its warnings) goes to a
  // memory file, so the user sees one line, which quotes the first line of it when the child died.
  const int err_fd = ::memfd_create("softgait-child-stderr", MFD_CLOEXEC);
  const ScratchDir scratch;
  std::vector<char> buffer(1 << 16);  // the parent's, allocated before the child exists
  std::fflush(nullptr);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    if (err_fd >= 0) ::close(err_fd);
    throw error(start_failure + std::strerror(err));
  }
  if (pid == 0) {  // child: work, send, and leave without running the parent's exit handlers
    // Nothing may unwind out of here into the parent's code (not even bad_alloc from a message).
    try {
      ::close(fds[0]);
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // a parent killed outright takes its child with it
      if (::getppid() != parent) ::_exit(2);
      if (err_fd >= 0) ::dup2(err_fd, STDERR_FILENO);
      if (!scratch.path.empty() && ::chdir(scratch.path.c_str()) != 0) ::_exit(2);
      std::string message;
      try {
        message = work();
        message.insert(message.begin(), 'R');
      } catch (const Error& e) {
        message = std::string("E") + e.what();
      } catch (const std::exception& e) {
        message = "E" + std::string(error(task.who + " failed " + task.doing + ": " + one_line(e.what())).what());
      } catch (...) {
        message = "E" + std::string(error(task.who + " failed " + task.doing + " (an unknown exception)").what());
      }
      ::_exit(write_all(fds[1], message) ? 0 : 1);
    } catch (...) {
      ::_exit(3);
    }
  }
  ::close(fds[1]);
  std::string reply;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(task.seconds);
  for (;;) {
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{fds[0], POLLIN, 0};
    const int ready = ::poll(&pfd, 1, static_cast<int>(std::min(left * 1000.0 + 1, 60000.0)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) break;  // the status below says what became of the child
    if (ready == 0) continue;
    const ssize_t n = ::read(fds[0], buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // end of the reply (or a read error: the status below says which)
    reply.append(buffer.data(), static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::string said;  // the first line the child wrote to stderr
  if (err_fd >= 0) {
    char text[512];
    const ssize_t n = ::pread(err_fd, text, sizeof text, 0);
    if (n > 0) said.assign(text, static_cast<std::size_t>(n));
    ::close(err_fd);
    said = one_line(said.substr(0, said.find('\n')));
    if (said.size() > 200) said = said.substr(0, 200) + "...";
  }
  if (timed_out)
    throw error(task.who + " did not finish " + task.doing + " within " + fmt_seconds(task.seconds) + " s");
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* abbrev = sigabbrev_np(sig);
    throw error(task.who + " crashed " + task.doing + " (signal " +
                (abbrev ? "SIG" + std::string(abbrev) : std::to_string(sig)) + (said.empty() ? "" : ": " + said) + ")");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || reply.empty())
    throw error(task.who + " ended without a result " + task.doing + " (exit status " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + (said.empty() ? "" : ": " + said) + ")");
  if (reply[0] == 'E') throw Error(reply.substr(1));
  if (reply[0] != 'R') throw error(task.who + " sent a malformed result " + task.doing);
  return reply.substr(1);
}

}  // namespace softgait::author::isolated
