#include "softgait/author/mirror.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include "softgait/error.h"

namespace softgait::author {

TetMesh canonical_tet_mesh(const TetMesh& mesh) {
  std::vector<char> used(mesh.vertices.size(), 0);
  for (const auto& t : mesh.tets)
    for (int v : t) used[v] = 1;
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(mesh.vertices.size()); ++i)
    if (used[i]) order.push_back(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const Vec3 &p = mesh.vertices[a], &q = mesh.vertices[b];
    return std::tie(p.x, p.y, p.z) < std::tie(q.x, q.y, q.z);
  });
  std::vector<int> index(mesh.vertices.size(), -1);
  TetMesh out;
  out.vertices.reserve(order.size());
  for (int i : order) {
    index[i] = static_cast<int>(out.vertices.size());
    out.vertices.push_back(mesh.vertices[i]);
  }
  out.tets.reserve(mesh.tets.size());
  const auto& v = out.vertices;
  for (const auto& cell : mesh.tets) {
    std::array<int, 4> t{index[cell[0]], index[cell[1]], index[cell[2]], index[cell[3]]};
    if (tet_volume6(v[t[0]], v[t[1]], v[t[2]], v[t[3]]) < 0) std::swap(t[2], t[3]);
    // Bring the smallest index first with an even permutation, then rotate the other three.
    const int k = static_cast<int>(std::min_element(t.begin(), t.end()) - t.begin());
    if (k == 1) t = {t[1], t[0], t[3], t[2]};
    if (k == 2) t = {t[2], t[3], t[0], t[1]};
    if (k == 3) t = {t[3], t[2], t[1], t[0]};
    while (t[1] > t[2] || t[1] > t[3]) t = {t[0], t[2], t[3], t[1]};
    out.tets.push_back(t);
  }
  std::sort(out.tets.begin(), out.tets.end());
  return out;
}

std::vector<char> on_plane(const std::vector<Vec3>& points, const Plane& plane) {
  const double tolerance = kOnPlaneTolerance * bounding_box(points).diagonal();
  std::vector<char> out(points.size(), 0);
  for (size_t i = 0; i < points.size(); ++i) out[i] = std::abs(plane.signed_distance(points[i])) <= tolerance;
  return out;
}

std::optional<std::vector<int>> mirror_map(const std::vector<Vec3>& vertices, const Plane& plane) {
  const double tolerance = kOnPlaneTolerance * bounding_box(vertices).diagonal();
  // The vertices in x order: each image is looked up among those within the tolerance in x.
  std::vector<int> by_x(vertices.size());
  for (size_t i = 0; i < by_x.size(); ++i) by_x[i] = static_cast<int>(i);
  std::sort(by_x.begin(), by_x.end(), [&](int a, int b) { return vertices[a].x < vertices[b].x; });
  std::vector<int> image(vertices.size(), -1);
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Vec3 p = plane.reflect(vertices[i]);
    auto it = std::lower_bound(by_x.begin(), by_x.end(), p.x - tolerance,
                               [&](int v, double x) { return vertices[v].x < x; });
    int found = -1;
    for (; it != by_x.end() && vertices[*it].x <= p.x + tolerance; ++it)
      if (norm(vertices[*it] - p) <= tolerance) {
        if (found >= 0) return std::nullopt;  // two candidates: the tolerance cannot tell them apart
        found = *it;
      }
    if (found < 0) return std::nullopt;
    image[i] = found;
  }
  for (size_t i = 0; i < image.size(); ++i)
    if (image[static_cast<size_t>(image[i])] != static_cast<int>(i)) return std::nullopt;
  return image;
}

TetMesh mirrored_tet_mesh(const TetMesh& half, const Plane& plane, std::string* problem) {
  const int n = static_cast<int>(half.vertices.size());
  const std::vector<char> shared = on_plane(half.vertices, plane);
  std::string found;  // the first problem
  TetMesh both;
  both.vertices = half.vertices;
  std::vector<int> image(n);  // index of each vertex's mirror image
  for (int i = 0; i < n; ++i) {
    Vec3& p = both.vertices[i];
    const double d = plane.signed_distance(p);
    if (d > 0 && !shared[i] && found.empty())
      found = "vertex " + std::to_string(i) + " of the half mesh lies " + std::to_string(d) +
              " across the symmetry plane (expected none beyond it)";
    if (shared[i]) {
      p = p - plane.normal * d;
      // An axis-aligned plane (the usual case) puts the vertex on it exactly.
      if (plane.normal.x == 0 && plane.normal.y == 0) p.z = plane.offset / plane.normal.z;
      if (plane.normal.x == 0 && plane.normal.z == 0) p.y = plane.offset / plane.normal.y;
      if (plane.normal.y == 0 && plane.normal.z == 0) p.x = plane.offset / plane.normal.x;
      image[i] = i;
    } else {
      image[i] = static_cast<int>(both.vertices.size());
      both.vertices.push_back(plane.reflect(p));
    }
  }
  both.tets = half.tets;
  for (size_t k = 0; k < half.tets.size(); ++k) {
    const auto& t = half.tets[k];
    if (shared[t[0]] && shared[t[1]] && shared[t[2]] && shared[t[3]] && found.empty())
      found = "tet " + std::to_string(k) + " of the half mesh lies flat on the symmetry plane";
    both.tets.push_back({image[t[0]], image[t[1]], image[t[3]], image[t[2]]});  // odd swap: the mirror's orientation
  }
  if (!found.empty()) {
    if (!problem) throw Error(found);
    *problem = found;
  }
  return canonical_tet_mesh(both);
}

}  // namespace softgait::author
