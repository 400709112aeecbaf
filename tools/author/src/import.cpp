// Model import through assimp, and the surface checks every model passes before it may reach CGAL.
#include "softgait/author/import.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <csignal>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "softgait/error.h"
#include "softgait/file_io.h"

namespace softgait::author {
namespace {

// An assimp file system that opens nothing: with ReadFileFromMemory only the bytes we read
// ourselves are parsed, never a side file (.mtl, external buffers) named inside the model.
class NoFileSystem : public Assimp::IOSystem {
 public:
  bool Exists(const char*) const override { return false; }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char*, const char*) override { return nullptr; }
  void Close(Assimp::IOStream* stream) override { delete stream; }
};

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string extension_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return lower(path.substr(dot + 1));
}

std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string count_str(long long n) { return std::to_string(n); }

std::string fmt_seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", s);
  return buf;
}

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

// ---- Scene to one welded surface. ----

using Matrix = std::array<std::array<double, 4>, 4>;

Matrix to_matrix(const aiMatrix4x4& m) {
  return {{{m.a1, m.a2, m.a3, m.a4}, {m.b1, m.b2, m.b3, m.b4}, {m.c1, m.c2, m.c3, m.c4}, {m.d1, m.d2, m.d3, m.d4}}};
}

Matrix multiply(const Matrix& a, const Matrix& b) {
  Matrix r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) r[i][j] += a[i][k] * b[k][j];
  return r;
}

double det3(const Matrix& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

// All meshes of the scene in world coordinates (node transforms applied), unwelded.
SurfaceMesh gather(const aiScene& scene, const std::string& name, const ImportLimits& limits) {
  SurfaceMesh out;
  long long points = 0, lines = 0, polygons = 0;
  std::vector<std::pair<const aiNode*, Matrix>> stack;
  if (scene.mRootNode) stack.push_back({scene.mRootNode, to_matrix(scene.mRootNode->mTransformation)});
  long long nodes = 0;
  while (!stack.empty()) {
    const auto [node, transform] = stack.back();
    stack.pop_back();
    if (++nodes > 1'000'000) throw Error(name, 0, "more than a million scene nodes (expected a simple model)");
    const bool mirrored = det3(transform) < 0;
    for (unsigned k = 0; k < node->mNumMeshes; ++k) {
      if (node->mMeshes[k] >= scene.mNumMeshes)
        throw Error(name, 0, "scene node refers to mesh " + count_str(node->mMeshes[k]) + " of " +
                                 count_str(scene.mNumMeshes) + " (expected a valid scene)");
      const aiMesh& mesh = *scene.mMeshes[node->mMeshes[k]];
      if (static_cast<long long>(out.vertices.size()) + mesh.mNumVertices > limits.max_vertices)
        throw Error(name, 0, "more than " + count_str(limits.max_vertices) + " vertices (the import limit)");
      if (static_cast<long long>(out.faces.size()) + mesh.mNumFaces > limits.max_faces)
        throw Error(name, 0, "more than " + count_str(limits.max_faces) + " faces (the import limit)");
      if (mesh.mNumVertices > 0 && !mesh.mVertices)
        throw Error(name, 0, "mesh without vertex positions (expected a triangle surface)");
      const int base = static_cast<int>(out.vertices.size());
      for (unsigned i = 0; i < mesh.mNumVertices; ++i) {
        const aiVector3D& v = mesh.mVertices[i];
        const double p[4] = {v.x, v.y, v.z, 1.0};
        Vec3 q;
        for (int r = 0; r < 3; ++r) q[r] = transform[r][0] * p[0] + transform[r][1] * p[1] + transform[r][2] * p[2] + transform[r][3];
        out.vertices.push_back(q);
      }
      for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
        const aiFace& face = mesh.mFaces[f];
        if (face.mNumIndices == 1) { ++points; continue; }
        if (face.mNumIndices == 2) { ++lines; continue; }
        if (face.mNumIndices != 3) { ++polygons; continue; }
        std::array<int, 3> t{};
        for (int c = 0; c < 3; ++c) {
          if (face.mIndices[c] >= mesh.mNumVertices)
            throw Error(name, 0, "face " + count_str(f) + " has vertex index " + count_str(face.mIndices[c]) +
                                     " out of range (expected below " + count_str(mesh.mNumVertices) + ")");
          t[c] = base + static_cast<int>(face.mIndices[c]);
        }
        if (mirrored) std::swap(t[1], t[2]);
        out.faces.push_back(t);
      }
    }
    for (unsigned c = node->mNumChildren; c-- > 0;)
      stack.push_back({node->mChildren[c], multiply(transform, to_matrix(node->mChildren[c]->mTransformation))});
  }
  if (points + lines + polygons > 0)
    throw Error(name, 0, "contains " + count_str(points) + " points, " + count_str(lines) + " lines and " +
                             count_str(polygons) + " untriangulated polygons (expected triangle faces only)");
  return out;
}

void check_coordinates(const SurfaceMesh& mesh, const std::string& name, const ImportLimits& limits) {
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3 p = mesh.vertices[i];
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(p[c]) || std::abs(p[c]) >= limits.max_abs_coordinate) {
        std::ostringstream s;
        s << "vertex " << i << " has coordinate " << p[c] << " (expected finite coordinates below "
          << limits.max_abs_coordinate << " in magnitude)";
        throw Error(name, 0, s.str());
      }
  }
}

// Merge vertices at exactly equal positions and drop unused ones; vertices are numbered in order
// of first use by the faces, so the result depends only on the file.
SurfaceMesh weld(const SurfaceMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  const auto& v = mesh.vertices;
  auto less = [&](int a, int b) {
    return std::tie(v[a].x, v[a].y, v[a].z, a) < std::tie(v[b].x, v[b].y, v[b].z, b);
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int> representative(n);
  for (std::size_t i = 0; i < n; ++i)
    representative[order[i]] = (i > 0 && v[order[i]] == v[order[i - 1]]) ? representative[order[i - 1]] : order[i];
  SurfaceMesh out;
  std::vector<int> index(n, -1);
  out.faces.reserve(mesh.faces.size());
  for (const auto& f : mesh.faces) {
    std::array<int, 3> t{};
    for (int c = 0; c < 3; ++c) {
      const int r = representative[f[c]];
      if (index[r] < 0) {
        index[r] = static_cast<int>(out.vertices.size());
        out.vertices.push_back(v[r]);
      }
      t[c] = index[r];
    }
    out.faces.push_back(t);
  }
  return out;
}

// ---- Surface checks. ----

void check_elements(const SurfaceMesh& mesh, const std::string& name, const ImportLimits& limits) {
  if (mesh.faces.empty()) throw Error(name, 0, "contains no triangles (expected a closed triangle surface)");
  const auto nv = static_cast<long long>(mesh.vertices.size());
  if (nv > limits.max_vertices || static_cast<long long>(mesh.faces.size()) > limits.max_faces)
    throw Error(name, 0, count_str(nv) + " vertices and " + count_str(static_cast<long long>(mesh.faces.size())) +
                             " faces (expected at most " + count_str(limits.max_vertices) + " and " +
                             count_str(limits.max_faces) + ")");
  check_coordinates(mesh, name, limits);
  std::vector<char> used(mesh.vertices.size(), 0);
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto& t = mesh.faces[f];
    for (int i : t) {
      if (i < 0 || i >= nv)
        throw Error(name, 0, "face " + count_str(static_cast<long long>(f)) + " has vertex index " + count_str(i) +
                                 " out of range (expected 0 to " + count_str(nv - 1) + ")");
      used[i] = 1;
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2])
      throw Error(name, 0, "face " + count_str(static_cast<long long>(f)) + " repeats a vertex (expected three distinct vertices)");
    const Vec3 a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    const double longest = std::max({norm(b - a), norm(c - b), norm(a - c)});
    if (norm(cross(b - a, c - a)) <= 1e-12 * longest * longest)
      throw Error(name, 0, "face " + count_str(static_cast<long long>(f)) + " has zero area (expected non-degenerate triangles)");
  }
  for (std::size_t i = 0; i < used.size(); ++i)
    if (!used[i]) throw Error(name, 0, "vertex " + count_str(static_cast<long long>(i)) + " is used by no face (expected every vertex on the surface)");
}

std::string edge_str(int a, int b) { return "(" + std::to_string(a) + ", " + std::to_string(b) + ")"; }

// Closed, edge-manifold, consistently oriented, vertex-manifold, connected.
void check_topology(const SurfaceMesh& mesh, const std::string& name) {
  struct HalfEdge {
    int lo, hi, face;
    bool forward;  // a < b in the face's direction
  };
  std::vector<HalfEdge> edges;
  edges.reserve(3 * mesh.faces.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f)
    for (int i = 0; i < 3; ++i) {
      const int a = mesh.faces[f][i], b = mesh.faces[f][(i + 1) % 3];
      edges.push_back({std::min(a, b), std::max(a, b), static_cast<int>(f), a < b});
    }
  std::sort(edges.begin(), edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return std::tie(x.lo, x.hi, x.face) < std::tie(y.lo, y.hi, y.face);
  });
  long long boundary = 0, crowded = 0, flipped = 0;
  std::string first_boundary, first_crowded, first_flipped;
  // Union-find over faces for connectivity.
  std::vector<int> parent(mesh.faces.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
    const auto k = j - i;
    const std::string e = edge_str(edges[i].lo, edges[i].hi);
    if (k == 1) {
      if (boundary++ == 0) first_boundary = e;
    } else if (k > 2) {
      if (crowded++ == 0) first_crowded = e + " is shared by " + std::to_string(k) + " faces";
    } else {
      if (edges[i].forward == edges[i + 1].forward && flipped++ == 0)
        first_flipped = "faces " + std::to_string(edges[i].face) + " and " + std::to_string(edges[i + 1].face) +
                        " traverse edge " + e + " in the same direction";
      parent[find(edges[i].face)] = find(edges[i + 1].face);
    }
    i = j;
  }
  if (boundary > 0)
    throw Error(name, 0, "surface is not closed: " + count_str(boundary) + " boundary edge(s), e.g. " + first_boundary +
                             " (expected a closed surface bounding a volume)");
  if (crowded > 0)
    throw Error(name, 0, "surface is not manifold: " + count_str(crowded) + " edge(s) in more than two faces, e.g. edge " +
                             first_crowded + " (expected each edge in exactly two faces)");
  if (flipped > 0)
    throw Error(name, 0, "surface is not consistently oriented: " + first_flipped +
                             " (expected every face counter-clockwise seen from outside)");
  // Vertex manifold: around each vertex the faces' opposite edges must form a single cycle.
  const std::size_t nv = mesh.vertices.size();
  std::vector<int> start(nv + 1, 0);
  for (const auto& t : mesh.faces)
    for (int v : t) ++start[v + 1];
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::pair<int, int>> link(start[nv]);
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (const auto& t : mesh.faces)
    for (int i = 0; i < 3; ++i) link[fill[t[i]]++] = {t[(i + 1) % 3], t[(i + 2) % 3]};
  for (std::size_t v = 0; v < nv; ++v) {
    const auto b = link.begin() + start[v], e = link.begin() + start[v + 1];
    std::sort(b, e);
    int cycles = 0;
    std::vector<char> seen(static_cast<std::size_t>(e - b), 0);
    for (auto it = b; it != e; ++it) {
      if (seen[it - b]) continue;
      ++cycles;
      for (auto cur = it; !seen[cur - b];) {
        seen[cur - b] = 1;
        const int next = cur->second;
        cur = std::lower_bound(b, e, std::make_pair(next, -1));
        if (cur == e || cur->first != next) break;  // cannot happen on a closed, oriented surface
      }
    }
    if (cycles != 1)
      throw Error(name, 0, "surface is not manifold at vertex " + count_str(static_cast<long long>(v)) + ": its faces form " +
                               std::to_string(cycles) + " separate fans (expected one)");
  }
  long long parts = 0;
  for (std::size_t f = 0; f < parent.size(); ++f)
    if (find(static_cast<int>(f)) == static_cast<int>(f)) ++parts;
  if (parts != 1)
    throw Error(name, 0, "surface has " + count_str(parts) + " separate parts (expected one connected closed surface)");
}

double signed_volume(const SurfaceMesh& mesh) {
  // Relative to the bounding-box centre, so large offsets do not cost precision.
  const Vec3 o = bounding_box(mesh.vertices).centre();
  double v6 = 0;
  for (const auto& t : mesh.faces)
    v6 += dot(mesh.vertices[t[0]] - o, cross(mesh.vertices[t[1]] - o, mesh.vertices[t[2]] - o));
  return v6 / 6;
}

void check_volume(const SurfaceMesh& mesh, const std::string& name, double volume, bool self_intersection) {
  const double d = bounding_box(mesh.vertices).diagonal();
  if (volume < 0)
    throw Error(name, 0, "surface is oriented inward: enclosed volume " + std::to_string(volume) +
                             " (expected counter-clockwise faces seen from outside)");
  if (!(volume > 1e-9 * d * d * d))
    throw Error(name, 0, "surface encloses no volume (expected a closed surface bounding a volume)");
  if (self_intersection && surface_self_intersects(mesh))
    throw Error(name, 0, "surface intersects itself (expected a surface without self-intersections)");
}

}  // namespace

void check_surface(const SurfaceMesh& surface, const std::string& name, const ImportLimits& limits,
                   bool self_intersection) {
  check_elements(surface, name, limits);
  check_topology(surface, name);
  check_volume(surface, name, signed_volume(surface), self_intersection);
}

// assimp's readers, run in this process: the whole scene gathered into one unwelded surface.
SurfaceMesh read_with_assimp(const std::string& bytes, const std::string& ext, const std::string& path,
                             const ImportLimits& limits) {
  Assimp::Importer importer;
  importer.SetIOHandler(new NoFileSystem);  // the importer owns it
  importer.SetPropertyBool(AI_CONFIG_IMPORT_NO_SKELETON_MESHES, true);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_ValidateDataStructure;
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFileFromMemory(bytes.data(), bytes.size(), flags, ext.c_str());
  } catch (const std::exception& e) {
    throw Error(path, 0, std::string("cannot be read: ") + one_line(e.what()) + " (expected a valid ." + ext + " file)");
  }
  if (!scene)
    throw Error(path, 0, "cannot be read as ." + ext + ": " + one_line(importer.GetErrorString()) +
                             " (expected a valid ." + ext + " file)");
  if (scene->mNumMeshes == 0 || !scene->mRootNode)
    throw Error(path, 0, "contains no meshes (expected a closed triangle surface)");

  SurfaceMesh raw = gather(*scene, path, limits);
  importer.FreeScene();
  return raw;
}

// ---- assimp in a child process. ----
// The guards above refuse what fuzzing found, but assimp 5.2.5 has more ways to crash than a
// guard can know (segfaults in the OBJ reader, an ai_assert abort in its triangulation on a
// malformed PLY face list, found by fuzz_import): the reader runs in a forked child, which sends
// the surface (or its one-line error) back through a pipe. A child that dies, or does not
// finish within limits.max_import_seconds, is an error naming the file, not a crash or a hang.

void put_bytes(std::string& out, const void* data, std::size_t n) { out.append(static_cast<const char*>(data), n); }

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

// Message: 'M', vertex count, face count (uint64), then the doubles and ints; or 'E' and the text.
std::string encode(const SurfaceMesh& m) {
  std::string out = "M";
  const std::uint64_t nv = m.vertices.size(), nf = m.faces.size();
  put_bytes(out, &nv, sizeof nv);
  put_bytes(out, &nf, sizeof nf);
  for (const Vec3& v : m.vertices) {
    const double xyz[3] = {v.x, v.y, v.z};
    put_bytes(out, xyz, sizeof xyz);
  }
  for (const auto& f : m.faces) put_bytes(out, f.data(), 3 * sizeof(int));
  return out;
}

bool decode(const std::string& in, SurfaceMesh& m) {
  std::uint64_t nv = 0, nf = 0;
  if (in.size() < 17) return false;
  std::memcpy(&nv, in.data() + 1, 8);
  std::memcpy(&nf, in.data() + 9, 8);
  if (nv > (in.size() - 17) / 24 || nf > (in.size() - 17) / 12 || in.size() != 17 + 24 * nv + 12 * nf) return false;
  const char* p = in.data() + 17;
  m.vertices.resize(nv);
  for (Vec3& v : m.vertices) {
    double xyz[3];
    std::memcpy(xyz, p, sizeof xyz);
    p += sizeof xyz;
    v = Vec3{xyz[0], xyz[1], xyz[2]};
  }
  m.faces.resize(nf);
  for (auto& f : m.faces) {
    std::memcpy(f.data(), p, 3 * sizeof(int));
    p += 3 * sizeof(int);
  }
  return true;
}

SurfaceMesh read_isolated(const std::string& bytes, const std::string& ext, const std::string& path,
                          const ImportLimits& limits) {
  const std::string expected = " (expected a valid ." + ext + " file)";
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw Error(path, 0, std::string("cannot start the model reader: ") + std::strerror(errno));
  // The child's stderr (assimp prints its assertion failures there) goes to a memory file, so
  // the user sees one line, which quotes the first line of it when the child died.
  const int err_fd = ::memfd_create("softgait-assimp-stderr", MFD_CLOEXEC);
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    if (err_fd >= 0) ::close(err_fd);
    throw Error(path, 0, std::string("cannot start the model reader: ") + std::strerror(err));
  }
  if (pid == 0) {  // child: read, send, and leave without running the parent's exit handlers
    ::close(fds[0]);
    if (err_fd >= 0) ::dup2(err_fd, STDERR_FILENO);
    std::string message;
    try {
      message = encode(read_with_assimp(bytes, ext, path, limits));
    } catch (const std::exception& e) {
      message = std::string("E") + e.what();
    } catch (...) {
      message = "E" + path + ": cannot be read: unknown exception from assimp" + expected;
    }
    ::_exit(write_all(fds[1], message) ? 0 : 1);
  }
  ::close(fds[1]);
  std::string reply;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(limits.max_import_seconds);
  char buffer[1 << 16];
  for (;;) {
    const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{fds[0], POLLIN, 0};
    const int ready = ::poll(&pfd, 1, static_cast<int>(std::min(left * 1000.0 + 1, 60000.0)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) continue;
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // end of the reply (or a read error: the status below says which)
    reply.append(buffer, static_cast<std::size_t>(n));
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
    throw Error(path, 0, "assimp did not finish reading it within " + fmt_seconds(limits.max_import_seconds) +
                             " s (expected a model it reads in time)");
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = sigabbrev_np(sig);
    throw Error(path, 0, std::string("assimp crashed reading it (signal ") + (name ? "SIG" + std::string(name) : std::to_string(sig)) +
                             (said.empty() ? "" : ": " + said) + ")" + expected);
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || reply.empty())
    throw Error(path, 0, "the model reader ended without a result (exit status " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             (said.empty() ? "" : ": " + said) + ")" + expected);
  if (reply[0] == 'E') throw Error(reply.substr(1));
  SurfaceMesh raw;
  if (reply[0] != 'M' || !decode(reply, raw)) throw Error(path, 0, "the model reader sent a malformed result" + expected);
  return raw;
}

SurfaceMesh import_model(const std::string& path, const ImportLimits& limits) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw Error(path, 0, "is a directory (expected a model file such as .obj, .off, .stl or .ply)");
  const std::string ext = extension_of(path);
  if (ext.empty())
    throw Error(path, 0, "has no file extension (expected .obj, .off, .stl, .ply or another format assimp reads)");
  Assimp::Importer importer;
  if (!importer.IsExtensionSupported("." + ext))
    throw Error(path, 0, "unsupported file type '" + ext + "' (expected a format assimp reads, e.g. .obj, .off, .stl, .ply)");
  const std::string bytes = read_file(path, limits.max_file_bytes);
  if (bytes.empty()) throw Error(path, 0, "file is empty (expected a 3D model such as .obj, .off, .stl or .ply)");
  if (ext == "off" || looks_like_off(bytes)) guard_off(bytes, path, limits);
  if (ext == "ply" || bytes.compare(0, 3, "ply") == 0) guard_ply(bytes, path, limits);
  if (ext == "stl") guard_stl(bytes, path, limits);
  if (ext == "obj") guard_obj(bytes, path, limits);

  SurfaceMesh raw = read_isolated(bytes, ext, path, limits);
  if (raw.faces.empty()) throw Error(path, 0, "contains no triangles (expected a closed triangle surface)");
  check_coordinates(raw, path, limits);  // before welding: NaN has no order
  SurfaceMesh mesh = weld(raw);
  check_elements(mesh, path, limits);
  check_topology(mesh, path);
  double volume = signed_volume(mesh);
  if (volume < 0) {  // consistently inward (e.g. a clockwise exporter): flip every face
    for (auto& t : mesh.faces) std::swap(t[1], t[2]);
    volume = -volume;
  }
  check_volume(mesh, path, volume, true);
  return mesh;
}

}  // namespace softgait::author
