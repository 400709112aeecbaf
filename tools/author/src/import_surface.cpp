// From assimp's triangles to a surface CGAL may mesh: every coordinate checked, vertices welded,
// and the checks every model (and every density's boundary) passes: elements, topology, volume.
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>
#include <tuple>
#include <vector>

#include "import_parts.h"
#include "softgait/error.h"

namespace softgait::author {
namespace import_detail {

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

}  // namespace import_detail

using namespace import_detail;

void check_surface(const SurfaceMesh& surface, const std::string& name, const ImportLimits& limits,
                   bool self_intersection) {
  check_elements(surface, name, limits);
  check_topology(surface, name);
  check_volume(surface, name, signed_volume(surface), self_intersection);
}

}  // namespace softgait::author
