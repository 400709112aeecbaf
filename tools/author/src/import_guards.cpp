// The format guards: what a model file's header claims is checked against the file before assimp
// allocates for it, and .obj files are held to a grammar on which assimp's reading and ours agree.
#include <cstdint>
#include <algorithm>
#include <cstring>
#include <sstream>
#include <string>
#include <string_view>

#include "import_parts.h"
#include "softgait/error.h"

namespace softgait::author::import_detail {

namespace {

// ---- Header guards: counts in headers are checked against the file before assimp allocates. ----

// A cursor over text that tracks line numbers, with OFF's '#' comments.
struct Cursor {
  const std::string& text;
  std::size_t pos = 0;
  long line = 1;

  bool at_end() const { return pos >= text.size(); }
  void skip_space_and_comments() {
    while (pos < text.size()) {
      const char c = text[pos];
      if (c == '\n') {
        ++line;
        ++pos;
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos;
      } else if (c == '#') {
        while (pos < text.size() && text[pos] != '\n') ++pos;
      } else {
        break;
      }
    }
  }
  std::string token() {
    skip_space_and_comments();
    const std::size_t start = pos;
    while (pos < text.size() && !std::isspace(static_cast<unsigned char>(text[pos])) && text[pos] != '#') ++pos;
    return text.substr(start, pos - start);
  }
};

// Parse a decimal count that fits assimp's unsigned int; -1 if `s` is not one.
long long parse_count(const std::string& s) {
  if (s.empty() || s.size() > 10) return -1;
  long long v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return -1;
    v = v * 10 + (c - '0');
  }
  return v > 0xFFFFFFFFLL ? -1 : v;
}

// assimp 5.2.5's OFF reader allocates the counts of the header before reading a line, wraps
// counts silently, drops faces with more than 9 corners and clamps out-of-range indices: check
// the whole file with the same line structure first.

}  // namespace

void guard_off(const std::string& text, const std::string& name, const ImportLimits& limits) {
  Cursor cur{text};
  cur.skip_space_and_comments();
  const long header_line = cur.line;
  std::string keyword = cur.token();
  bool has_dimension = false;
  std::string first_count;
  {
    std::size_t k = 0;
    if (keyword.compare(0, 2, "ST") == 0) k += 2;
    if (k < keyword.size() && keyword[k] == 'C') ++k;
    if (k < keyword.size() && keyword[k] == 'N') ++k;
    if (k < keyword.size() && keyword[k] == '4') ++k;
    if (k < keyword.size() && keyword[k] == 'n') {
      has_dimension = true;
      ++k;
    }
    if (keyword.compare(k, std::string::npos, "OFF") != 0) {
      if (parse_count(keyword) < 0)
        throw Error(name, header_line, "OFF header '" + keyword.substr(0, 40) + "' (expected OFF and three counts)");
      first_count = keyword;  // the keyword is optional in OFF
      has_dimension = false;
    }
  }
  long long d = 3;  // coordinates per vertex
  if (has_dimension) {
    const std::string dim = cur.token();
    d = parse_count(dim);
    if (d < 1 || d > 3)
      throw Error(name, cur.line, "OFF dimension '" + dim.substr(0, 40) + "' (expected 1 to 3)");
  }
  long long counts[3];
  const char* what[3] = {"vertex", "face", "edge"};
  long count_line = header_line;
  for (int i = 0; i < 3; ++i) {
    const std::string t = (i == 0 && !first_count.empty()) ? first_count : cur.token();
    if (i == 0) count_line = cur.line;
    counts[i] = parse_count(t);
    if (counts[i] < 0)
      throw Error(name, cur.line, std::string("OFF ") + what[i] + " count '" + t.substr(0, 40) +
                                      "' (expected a non-negative integer below 2^32)");
  }
  const long long nv = counts[0], nf = counts[1];
  if (nv == 0 || nf == 0)
    throw Error(name, count_line, "OFF header announces " + count_str(nv) + " vertices and " + count_str(nf) +
                                       " faces (expected a closed surface)");
  if (nv > limits.max_vertices || nf > limits.max_faces)
    throw Error(name, count_line, "OFF header announces " + count_str(nv) + " vertices and " + count_str(nf) +
                                       " faces (expected at most " + count_str(limits.max_vertices) + " and " +
                                       count_str(limits.max_faces) + ")");
  // assimp reads one vertex or face per line from here on.
  cur.skip_space_and_comments();
  std::vector<std::pair<std::size_t, std::size_t>> lines;  // [begin, end) of each remaining line
  for (std::size_t p = cur.pos; p < text.size();) {
    std::size_t e = text.find('\n', p);
    if (e == std::string::npos) e = text.size();
    lines.push_back({p, e});
    p = e + 1;
  }
  if (static_cast<long long>(lines.size()) < nv + nf)
    throw Error(name, count_line, "OFF header announces " + count_str(nv) + " vertices and " + count_str(nf) +
                                       " faces but only " + count_str(static_cast<long long>(lines.size())) +
                                       " lines follow (expected one line per vertex and per face)");
  // assimp skips a vertex line that does not start with a number (nan, inf, a word) and shifts
  // every later vertex: check that each starts with finite coordinates.
  for (long long v = 0; v < nv; ++v) {
    const auto [b, e] = lines[static_cast<std::size_t>(v)];
    const long line = cur.line + static_cast<long>(v);
    std::istringstream in(text.substr(b, e - b));
    for (long long c = 0; c < d; ++c) {
      std::string t;
      in >> t;
      char* end = nullptr;
      const double x = t.empty() ? 0.0 : std::strtod(t.c_str(), &end);
      if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(x))
        throw Error(name, line, "vertex " + count_str(v) + " coordinate '" + t.substr(0, 40) +
                                    "' (expected " + count_str(d) + " finite numbers)");
    }
  }
  for (long long f = 0; f < nf; ++f) {
    const auto [b, e] = lines[static_cast<std::size_t>(nv + f)];
    const long line = cur.line + static_cast<long>(nv + f);
    std::istringstream in(text.substr(b, e - b));
    std::string t;
    in >> t;
    const long long k = parse_count(t);
    if (k < 3 || k > 9)
      throw Error(name, line, "face with '" + t.substr(0, 40) + "' corners (expected 3 to 9)");
    for (long long m = 0; m < k; ++m) {
      in >> t;
      const long long index = parse_count(t);
      if (index < 0 || index >= nv)
        throw Error(name, line, "vertex index '" + t.substr(0, 40) + "' out of range (expected 0 to " +
                                    count_str(nv - 1) + ")");
    }
  }
}

// PLY: element counts against caps and against what the body can hold.
void guard_ply(const std::string& text, const std::string& name, const ImportLimits& limits) {
  std::size_t pos = 0;
  long line = 0;
  bool ascii = false;
  long long total = 0;
  while (true) {
    if (pos >= text.size() || pos > (1u << 20))
      throw Error(name, line, "PLY header has no end_header (expected a PLY header)");
    std::size_t e = text.find('\n', pos);
    if (e == std::string::npos) e = text.size();
    ++line;
    std::istringstream in(text.substr(pos, e - pos));
    pos = e + 1;
    std::string word;
    in >> word;
    if (word == "end_header") break;
    if (word == "format") {
      std::string kind;
      in >> kind;
      ascii = kind == "ascii";
    } else if (word == "element") {
      std::string element, count;
      in >> element >> count;
      const long long n = parse_count(count);
      const long long cap = element == "vertex" ? limits.max_vertices
                            : element == "face" ? limits.max_faces
                                                : std::max(limits.max_vertices, limits.max_faces);
      if (n < 0 || n > cap)
        throw Error(name, line, "PLY element " + element.substr(0, 40) + " count '" + count.substr(0, 40) +
                                    "' (expected at most " + count_str(cap) + ")");
      total += n;
    }
  }
  const std::size_t body = pos < text.size() ? text.size() - pos : 0;
  const long long room = ascii ? static_cast<long long>(std::count(text.begin() + static_cast<long>(std::min(pos, text.size())), text.end(), '\n')) + 1
                               : static_cast<long long>(body);
  if (total > room)
    throw Error(name, line, "PLY header announces " + count_str(total) + " elements but the body holds at most " +
                                count_str(room) + (ascii ? " lines" : " bytes") + " (expected a complete file)");
}

// Binary STL: the triangle count against the file size.
void guard_stl(const std::string& bytes, const std::string& name, const ImportLimits& limits) {
  auto byte = [&](std::size_t i) { return static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[i])); };
  const long long size = static_cast<long long>(bytes.size());
  const long long n = size >= 84 ? (byte(80) | byte(81) << 8 | byte(82) << 16 | byte(83) << 24) : -1;
  std::size_t start = 0;
  while (start < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[start]))) ++start;
  if (bytes.compare(start, 5, "solid") == 0 && size != 84 + 50 * n) return;  // ASCII STL
  if (size < 84) throw Error(name, 0, "binary STL of " + count_str(size) + " bytes (expected at least 84)");
  if (n > limits.max_faces || 84 + 50 * n > size)
    throw Error(name, 0, "binary STL header announces " + count_str(n) + " triangles but the file holds " +
                             count_str((size - 84) / 50) + " (expected a count the file holds, at most " +
                             count_str(limits.max_faces) + ")");
}

// OBJ: assimp 5.2.5's OBJ reader indexes its vertex, texture and normal arrays with the file's
// face indices unchecked, and it reads lines its own way: it dispatches on a line's first
// character ("fx 1 2 3" is a face, " v 1 2 3" is skipped), ends lines at NUL and form feed as well
// as CR and LF, drops a vertex line that does not hold 3, 4 or 6 numbers, and reads numbers by
// their prefix. Two fuzzed files crashed it (a face index past the vertices; a vertex line with a
// word in it, so its count fell behind ours). So the file must follow a strict grammar on which
// both readings agree before assimp sees it: printable lines (tab, and CR before LF, allowed), a
// known keyword at the very start of each line, vertex data that is all finite numbers, and face,
// line and point elements whose every index names an element defined so far.
void guard_obj(const std::string& text, const std::string& name, const ImportLimits& limits) {
  long long counts[3] = {0, 0, 0};  // v, vt, vn lines so far
  long long elements = 0;
  long line = 0;
  std::size_t pos = 0;
  auto fail = [&](const std::string& what) { throw Error(name, line, what); };
  while (pos < text.size()) {
    const std::size_t newline = std::min(text.find('\n', pos), text.size());
    ++line;
    std::string content = text.substr(pos, newline - pos);
    pos = newline + 1;
    if (!content.empty() && content.back() == '\r') content.pop_back();
    for (char ch : content) {
      const unsigned char c = static_cast<unsigned char>(ch);
      if ((c < 0x20 && c != '\t') || c == 0x7f) {
        char hex[8];
        std::snprintf(hex, sizeof hex, "\\x%02x", c);
        fail(std::string("control character ") + hex + " (expected printable text, lines ended by LF or CR LF)");
      }
    }
    std::istringstream in(content);
    std::string key;
    if (!(in >> key) || key[0] == '#') continue;  // blank or (indented) comment line
    if (content[0] == ' ' || content[0] == '\t')
      fail("'" + one_line(key.substr(0, 20)) + "' does not start the line (expected the keyword in the first column)");
    if (content.find_last_not_of(" \t") != std::string::npos && content[content.find_last_not_of(" \t")] == '\\')
      fail("ends in a line continuation '\\' (expected each element on one line)");
    const int kind = key == "v" ? 0 : key == "vt" ? 1 : key == "vn" ? 2 : -1;
    if (kind >= 0 || key == "vp") {
      std::vector<std::string> numbers;
      for (std::string t; in >> t;) {
        if (t[0] == '#') break;
        char* end = nullptr;
        const double v = std::strtod(t.c_str(), &end);
        if (end != t.c_str() + t.size() || !std::isfinite(v))
          fail("'" + key + "' coordinate '" + one_line(t.substr(0, 40)) + "' (expected finite numbers)");
        numbers.push_back(t);
      }
      const std::size_t n = numbers.size();
      const bool ok = kind == 0 ? (n == 3 || n == 4 || n == 6) : kind == 1 ? (n >= 1 && n <= 3) : kind == 2 ? n == 3 : n >= 1;
      if (!ok)
        fail("'" + key + "' has " + count_str(static_cast<long long>(n)) + " numbers (expected " +
             (kind == 0 ? "3, 4 or 6" : kind == 1 ? "1 to 3" : kind == 2 ? "3" : "at least 1") + ")");
      if (kind >= 0 && ++counts[kind] > limits.max_vertices)
        fail("more than " + count_str(limits.max_vertices) + " '" + key + "' lines (the import's limit)");
      continue;
    }
    if (key == "f" || key == "l" || key == "p") {
      if (++elements > limits.max_faces) fail("more than " + count_str(limits.max_faces) + " elements (the import's limit)");
      const char* const array_name[3] = {"vertex", "texture coordinate", "normal"};
      const char* const plural[3] = {"vertices", "texture coordinates", "normals"};
      std::size_t corners = 0;
      for (std::string corner; in >> corner;) {
        if (corner[0] == '#') break;
        ++corners;
        // v, v/vt, v//vn or v/vt/vn (points and lines take no normals, which assimp ignores anyway).
        std::size_t start = 0;
        for (int field = 0; field < 3; ++field) {
          const std::size_t slash = std::min(corner.find('/', start), corner.size());
          const std::string part = corner.substr(start, slash - start);
          if (!(part.empty() && field > 0)) {
            const bool negative = !part.empty() && part[0] == '-';
            const long long index = parse_count(negative ? part.substr(1) : part);
            const long long have = counts[field];
            if (index <= 0 || index > have)
              fail("'" + key + "' element '" + one_line(corner.substr(0, 40)) + "' names " + array_name[field] + " '" +
                   one_line(part.substr(0, 20)) + "' (expected 1.." + count_str(have) + " or -1..-" + count_str(have) +
                   ", the " + plural[field] + " defined so far)");
          }
          if (slash == corner.size()) break;
          if (field == 2) fail("'" + key + "' element '" + one_line(corner.substr(0, 40)) + "' has more than three '/' fields");
          start = slash + 1;
        }
      }
      const std::size_t need = key == "f" ? 3 : key == "l" ? 2 : 1;
      if (corners < need)
        fail("'" + key + "' has " + count_str(static_cast<long long>(corners)) + " corners (expected at least " +
             count_str(static_cast<long long>(need)) + ")");
      continue;
    }
    if (key == "o" || key == "g" || key == "s" || key == "usemtl" || key == "mtllib") continue;
    fail("unknown element '" + one_line(key.substr(0, 20)) +
         "' (expected v, vt, vn, vp, f, l, p, o, g, s, usemtl, mtllib or a # comment)");
  }
}

bool looks_like_off(const std::string& text) {
  Cursor cur{text};
  const std::string t = cur.token();
  return t.size() >= 3 && t.size() <= 8 && t.compare(t.size() - 3, 3, "OFF") == 0;
}

std::string off_without_comments(const std::string& text, std::vector<long>* original_line) {
  std::string out;
  out.reserve(text.size());
  original_line->clear();
  long line = 0;
  for (std::size_t p = 0; p < text.size();) {
    std::size_t e = text.find('\n', p);
    if (e == std::string::npos) e = text.size();
    ++line;
    std::string_view content(text.data() + p, e - p);
    content = content.substr(0, content.find('#'));
    if (content.find_first_not_of(" \t\r\f\v") != std::string_view::npos) {
      out.append(content);
      out += '\n';
      original_line->push_back(line);
    }
    p = e + 1;
  }
  return out;
}

void guard_off_lines(const std::string& text, const std::string& name, const ImportLimits& limits,
                     const std::vector<long>& original_line) {
  try {
    guard_off(text, name, limits);
  } catch (const Error& e) {
    const long at = e.line();
    if (at <= 0 || at > static_cast<long>(original_line.size())) throw;
    const std::string prefix = name + ":" + std::to_string(at) + ": ", what = e.what();
    throw Error(name, original_line[static_cast<std::size_t>(at - 1)],
                what.compare(0, prefix.size(), prefix) == 0 ? what.substr(prefix.size()) : what);
  }
}

}  // namespace softgait::author::import_detail
