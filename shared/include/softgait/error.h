#pragma once
/// The one error type softgait's libraries throw at their boundaries. Library code never prints or
/// exits; a command line catches Error, prints what() on one line and returns non-zero.
#include <stdexcept>
#include <string>

namespace softgait {

/// A failure with a one-line message of the form `file:line: what is wrong, what was expected`
/// (the location part is omitted when there is no file).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  /// An error at `file` (and `line`, when > 0).
  Error(const std::string& file, long line, const std::string& message)
      : std::runtime_error(format(file, line, message)), m_file(file), m_line(line) {}
  const std::string& file() const { return m_file; }
  long line() const { return m_line; }

 private:
  static std::string format(const std::string& file, long line, const std::string& message) {
    std::string out = file;
    if (line > 0) out += ":" + std::to_string(line);
    return out.empty() ? message : out + ": " + message;
  }
  std::string m_file;
  long m_line = 0;
};

}  // namespace softgait
