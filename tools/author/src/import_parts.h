#pragma once
// The model import's parts (import.cpp: assimp in a child process; import_guards.cpp: the format
// guards run before assimp; import_surface.cpp: welding and the surface checks). Internal to
// softgait::author.
#include <cctype>
#include <cstdio>
#include <string>
#include <vector>

#include "softgait/author/import.h"

namespace softgait::author::import_detail {

inline std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

inline std::string extension_of(const std::string& path) {
  const auto slash = path.find_last_of('/');
  const auto dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  return lower(path.substr(dot + 1));
}

inline std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

inline std::string count_str(long long n) { return std::to_string(n); }

/// "2.5%" for 0.025 (three significant digits), as the import's and repair's messages give fractions.
inline std::string fmt_percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g%%", 100 * fraction);
  return buf;
}

inline std::string fmt_seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", s);
  return buf;
}

// ---- import_guards.cpp: header counts checked against the file before assimp allocates, and a
// strict .obj grammar on which assimp's reading and ours agree. Each throws Error naming the file
// and line.
void guard_off(const std::string& text, const std::string& name, const ImportLimits& limits);
void guard_ply(const std::string& text, const std::string& name, const ImportLimits& limits);
void guard_stl(const std::string& bytes, const std::string& name, const ImportLimits& limits);
void guard_obj(const std::string& text, const std::string& name, const ImportLimits& limits);
/// True when the text starts like an OFF file (OFF, COFF, NOFF, ...), whatever its extension.
bool looks_like_off(const std::string& text);
/// An ASCII OFF text without its comments (# to the end of the line) and blank lines, which the
/// format allows anywhere but assimp 5.2.5 reads as vertex and face lines (a face dropped, the
/// vertices shifted); `original_line` gets each kept line's number in `text`.
std::string off_without_comments(const std::string& text, std::vector<long>* original_line);
/// guard_off of such a text, its errors naming the line in the file.
void guard_off_lines(const std::string& text, const std::string& name, const ImportLimits& limits,
                     const std::vector<long>& original_line);

// ---- import_surface.cpp: from assimp's triangles to the surface CGAL may mesh.
/// Every coordinate finite and below limits.max_abs_coordinate (before welding: NaN has no order).
void check_coordinates(const SurfaceMesh& mesh, const std::string& name, const ImportLimits& limits);
/// Vertices at exactly equal positions merged, unused ones dropped, numbered by first use.
SurfaceMesh weld(const SurfaceMesh& mesh);
/// The signed volume the faces enclose (positive when they face outward).
double signed_volume(const SurfaceMesh& mesh);
/// Counts within the limits, indices in range, no degenerate or repeated faces.
void check_elements(const SurfaceMesh& mesh, const std::string& name, const ImportLimits& limits);
/// Closed, manifold, consistently oriented, one piece.
void check_topology(const SurfaceMesh& mesh, const std::string& name);
/// Outward, enclosing a volume, and (when asked) not intersecting itself.
void check_volume(const SurfaceMesh& mesh, const std::string& name, double volume, bool self_intersection);

}  // namespace softgait::author::import_detail
