#pragma once
/// The one error type softgait's libraries throw at their boundaries. Library code never prints or
/// exits; a command line catches Error, prints what() on one line and returns non-zero.
#include <stdexcept>
#include <string>

namespace softgait {

/// A failure with a one-line message of the form `file:line: what is wrong, what was expected`
/// (the location part is omitted when there is no file). Control characters (a CR or NUL quoted
/// from a broken file) are shown as `\xNN`, so the message stays one printable line.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(one_line(message)) {}
  /// An error at `file` (and `line`, when > 0).
  Error(const std::string& file, long line, const std::string& message)
      : std::runtime_error(one_line(format(file, line, message))), m_file(file), m_line(line) {}
  const std::string& file() const { return m_file; }
  long line() const { return m_line; }

 private:
  static std::string one_line(const std::string& s) {
    static const char kHex[] = "0123456789abcdef";
    std::string out;
    out.reserve(s.size());
    for (const char c : s) {
      const auto u = static_cast<unsigned char>(c);
      if (u >= 0x20 && u != 0x7f) {
        out += c;
      } else {
        out += "\\x";
        out += kHex[u >> 4];
        out += kHex[u & 15];
      }
    }
    return out;
  }
  static std::string format(const std::string& file, long line, const std::string& message) {
    std::string out = file;
    if (line > 0) out += ":" + std::to_string(line);
    return out.empty() ? message : out + ": " + message;
  }
  std::string m_file;
  long m_line = 0;
};

}  // namespace softgait
