#include "softgait/author/mirror.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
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

TetMesh mirrored_tet_mesh(const TetMesh& half, const Plane& plane) {
  const int n = static_cast<int>(half.vertices.size());
  const double tolerance = kOnPlaneTolerance * bounding_box(half.vertices).diagonal();
  TetMesh both;
  both.vertices = half.vertices;
  std::vector<int> image(n);  // index of each vertex's mirror image
  std::vector<char> on_plane(n, 0);
  for (int i = 0; i < n; ++i) {
    Vec3& p = both.vertices[i];
    const double d = plane.signed_distance(p);
    if (d > tolerance)
      throw Error("mirror", 0, "the half mesh reaches " + std::to_string(d) + " across the symmetry plane");
    if (d >= -tolerance) {
      p = p - plane.normal * d;
      // An axis-aligned plane (the usual case) puts the vertex on it exactly.
      if (plane.normal.x == 0 && plane.normal.y == 0) p.z = plane.offset / plane.normal.z;
      if (plane.normal.x == 0 && plane.normal.z == 0) p.y = plane.offset / plane.normal.y;
      if (plane.normal.y == 0 && plane.normal.z == 0) p.x = plane.offset / plane.normal.x;
      on_plane[i] = 1;
      image[i] = i;
    } else {
      image[i] = static_cast<int>(both.vertices.size());
      both.vertices.push_back(plane.reflect(p));
    }
  }
  both.tets = half.tets;
  for (const auto& t : half.tets) {
    if (on_plane[t[0]] && on_plane[t[1]] && on_plane[t[2]] && on_plane[t[3]])
      throw Error("mirror", 0, "a tet of the half mesh lies flat on the symmetry plane");
    both.tets.push_back({image[t[0]], image[t[1]], image[t[3]], image[t[2]]});  // odd swap: the mirror's orientation
  }
  // The faces on the plane must each be shared by one tet of each half: count faces of the union.
  std::map<std::array<int, 3>, int> faces;
  for (const auto& t : both.tets)
    for (int skip = 0; skip < 4; ++skip) {
      std::array<int, 3> f{};
      for (int k = 0, j = 0; k < 4; ++k)
        if (k != skip) f[j++] = t[k];
      std::sort(f.begin(), f.end());
      ++faces[f];
    }
  for (const auto& [f, count] : faces)
    if (count > 2) throw Error("mirror", 0, "a face on the symmetry plane is shared by more than two tets");
  return canonical_tet_mesh(both);
}

}  // namespace softgait::author
