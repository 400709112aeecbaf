#pragma once
// Small meshes built in code for tests.
#include <array>

#include "softgait/geometry.h"

namespace softgait::test {

/// A box [0,size] split into n cells per axis, each cube into 6 positively oriented tets
/// (Kuhn subdivision, conforming across cells).
inline TetMesh grid_box(Vec3 size, std::array<int, 3> n) {
  TetMesh m;
  auto id = [&](int i, int j, int k) { return (k * (n[1] + 1) + j) * (n[0] + 1) + i; };
  for (int k = 0; k <= n[2]; ++k)
    for (int j = 0; j <= n[1]; ++j)
      for (int i = 0; i <= n[0]; ++i)
        m.vertices.push_back({size.x * i / n[0], size.y * j / n[1], size.z * k / n[2]});
  // The six paths from corner 000 to 111 through the cube, one tet each.
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i)
        for (const auto& p : kPerm) {
          std::array<int, 3> c{i, j, k};
          std::array<int, 4> t{};
          t[0] = id(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[p[s]];
            t[s + 1] = id(c[0], c[1], c[2]);
          }
          const auto& v = m.vertices;
          if (tet_volume6(v[t[0]], v[t[1]], v[t[2]], v[t[3]]) < 0) std::swap(t[2], t[3]);
          m.tets.push_back(t);
        }
  return m;
}

}  // namespace softgait::test
