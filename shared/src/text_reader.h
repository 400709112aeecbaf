#pragma once
// Line-by-line reading of the bundle's text formats with file:line errors (internal).
#include <charconv>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "softgait/error.h"

namespace softgait::detail {

class TextReader {
 public:
  TextReader(const std::string& text, std::string file) : m_text(text), m_file(std::move(file)) {
    if (text.find('\0') != std::string::npos)
      fail_at(0, "contains NUL bytes: not a text file (UTF-16 or binary?), expected ASCII text");
  }

  /// Next line that is neither blank nor a `#` comment, split into tokens; false at end of file.
  bool next(std::vector<std::string_view>& tokens) {
    while (m_pos < m_text.size()) {
      size_t end = m_text.find('\n', m_pos);
      if (end == std::string::npos) end = m_text.size();
      std::string_view line(m_text.data() + m_pos, end - m_pos);
      m_pos = end + 1;
      ++m_line;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      tokens.clear();
      size_t i = 0;
      while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        if (i >= line.size()) break;
        size_t j = i;
        while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
        tokens.push_back(line.substr(i, j - i));
        i = j;
      }
      if (tokens.empty() || tokens[0].front() == '#') continue;
      return true;
    }
    return false;
  }

  /// Like next(), but end of file is an error naming what was expected.
  void expect_line(std::vector<std::string_view>& tokens, const std::string& what) {
    if (!next(tokens)) fail_at(m_line, "unexpected end of file, expected " + what);
  }

  long line() const { return m_line; }
  const std::string& file() const { return m_file; }
  size_t size() const { return m_text.size(); }

  [[noreturn]] void fail(const std::string& message) const { fail_at(m_line, message); }
  [[noreturn]] void fail_at(long line, const std::string& message) const { throw Error(m_file, line, message); }

  long long to_int(std::string_view token, const std::string& what) const {
    long long value = 0;
    auto [p, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || p != token.data() + token.size())
      fail(what + ": '" + std::string(token) + "' is not an integer");
    return value;
  }

  double to_double(std::string_view token, const std::string& what) const {
    double value = 0;
    auto [p, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || p != token.data() + token.size())
      fail(what + ": '" + std::string(token) + "' is not a number");
    if (!std::isfinite(value)) fail(what + ": '" + std::string(token) + "' is not finite");
    return value;
  }

  void expect_count(const std::vector<std::string_view>& tokens, size_t n, const std::string& what) const {
    if (tokens.size() != n)
      fail("expected " + what + " (" + std::to_string(n) + " fields), found " + std::to_string(tokens.size()) +
           " fields");
  }

 private:
  const std::string& m_text;
  std::string m_file;
  size_t m_pos = 0;
  long m_line = 0;
};

}  // namespace softgait::detail
