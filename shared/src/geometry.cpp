#include "softgait/geometry.h"

#include <algorithm>
#include <map>
#include <set>

namespace softgait {

Box3 bounding_box(const std::vector<Vec3>& points) {
  Box3 box;
  if (points.empty()) return box;
  box.lo = box.hi = points.front();
  for (const Vec3& p : points) {
    for (int i = 0; i < 3; ++i) {
      box.lo[i] = std::min(box.lo[i], p[i]);
      box.hi[i] = std::max(box.hi[i], p[i]);
    }
  }
  return box;
}

double volume(const TetMesh& mesh) {
  double sum6 = 0;
  for (const auto& t : mesh.tets)
    sum6 += tet_volume6(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], mesh.vertices[t[3]]);
  return sum6 / 6.0;
}

double volume(const SurfaceMesh& mesh) {
  double sum6 = 0;
  for (const auto& f : mesh.faces)
    sum6 += dot(mesh.vertices[f[0]], cross(mesh.vertices[f[1]], mesh.vertices[f[2]]));
  return sum6 / 6.0;
}

namespace {
// The four faces of a positively oriented tet (a,b,c,d), each counter-clockwise seen from outside.
constexpr int kTetFaces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
}  // namespace

SurfaceMesh boundary_surface(const TetMesh& mesh, std::vector<int>* surface_to_tet) {
  // Key each face by its sorted vertices; a face used once is boundary. std::map keeps the order
  // deterministic (by sorted vertex triple).
  std::map<std::array<int, 3>, std::pair<int, std::array<int, 3>>> faces;
  for (const auto& t : mesh.tets) {
    for (const auto& f : kTetFaces) {
      std::array<int, 3> oriented{t[f[0]], t[f[1]], t[f[2]]};
      std::array<int, 3> key = oriented;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = faces.try_emplace(key, 0, oriented);
      ++it->second.first;
    }
  }
  SurfaceMesh out;
  std::vector<int> remap(mesh.vertices.size(), -1);
  std::vector<int> used;
  for (const auto& [key, entry] : faces) {
    if (entry.first != 1) continue;
    for (int v : key)
      if (remap[v] < 0) { remap[v] = 0; used.push_back(v); }
  }
  std::sort(used.begin(), used.end());
  for (size_t i = 0; i < used.size(); ++i) remap[used[i]] = static_cast<int>(i);
  out.vertices.reserve(used.size());
  for (int v : used) out.vertices.push_back(mesh.vertices[v]);
  for (const auto& [key, entry] : faces) {
    if (entry.first != 1) continue;
    const auto& o = entry.second;
    out.faces.push_back({remap[o[0]], remap[o[1]], remap[o[2]]});
  }
  if (surface_to_tet) *surface_to_tet = used;
  return out;
}

std::vector<int> boundary_vertices(const TetMesh& mesh) {
  std::vector<int> used;
  boundary_surface(mesh, &used);
  return used;
}

double min_dihedral_angle_deg(const TetMesh& mesh) {
  constexpr double kPi = 3.14159265358979323846;
  double best = 180.0;
  static constexpr int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2},
                                       {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  for (const auto& t : mesh.tets) {
    for (const auto& e : kEdges) {
      // Dihedral angle at edge (p, q) between faces (p, q, r) and (p, q, s).
      Vec3 p = mesh.vertices[t[e[0]]], q = mesh.vertices[t[e[1]]];
      Vec3 r = mesh.vertices[t[e[2]]], s = mesh.vertices[t[e[3]]];
      Vec3 axis = q - p;
      double len2 = dot(axis, axis);
      if (len2 <= 0) return 0.0;
      Vec3 u = (r - p) - axis * (dot(r - p, axis) / len2);
      Vec3 w = (s - p) - axis * (dot(s - p, axis) / len2);
      double nu = norm(u), nw = norm(w);
      if (nu <= 0 || nw <= 0) return 0.0;
      double c = std::clamp(dot(u, w) / (nu * nw), -1.0, 1.0);
      best = std::min(best, std::acos(c) * 180.0 / kPi);
    }
  }
  return best;
}

double mean_edge_length(const TetMesh& mesh) {
  std::set<std::pair<int, int>> edges;
  for (const auto& t : mesh.tets)
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) edges.insert({std::min(t[i], t[j]), std::max(t[i], t[j])});
  if (edges.empty()) return 0.0;
  double sum = 0;
  for (const auto& [a, b] : edges) sum += norm(mesh.vertices[a] - mesh.vertices[b]);
  return sum / static_cast<double>(edges.size());
}

}  // namespace softgait
