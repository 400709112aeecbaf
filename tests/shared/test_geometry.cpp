#include "softgait/geometry.h"

#include <gtest/gtest.h>

#include "softgait/formats.h"
#include "test_meshes.h"

using namespace softgait;

TEST(Geometry, CubeTetVolumeEqualsSurfaceVolume) {
  TetMesh cube = test::grid_box({2.0, 1.0, 0.5}, {4, 2, 2});
  EXPECT_NEAR(volume(cube), 1.0, 1e-12);
  SurfaceMesh surface = boundary_surface(cube);
  EXPECT_NEAR(volume(surface), 1.0, 1e-12);
}

TEST(Geometry, EveryGridTetIsPositivelyOriented) {
  TetMesh cube = test::grid_box({1, 1, 1}, {3, 3, 3});
  for (const auto& t : cube.tets)
    EXPECT_GT(tet_volume6(cube.vertices[t[0]], cube.vertices[t[1]], cube.vertices[t[2]], cube.vertices[t[3]]), 0);
}

TEST(Geometry, BoundaryIsClosedAndOutward) {
  TetMesh cube = test::grid_box({1, 1, 1}, {3, 2, 2});
  std::vector<int> map;
  SurfaceMesh s = boundary_surface(cube, &map);
  // Closed: every directed edge has its reverse.
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : s.faces)
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  for (const auto& [e, n] : directed) {
    EXPECT_EQ(n, 1);
    EXPECT_EQ(directed.count({e.second, e.first}), 1u);
  }
  // A 4x3x3-vertex grid has 36 vertices, 2 interior.
  EXPECT_EQ(s.vertices.size(), 34u);
  EXPECT_EQ(map.size(), 34u);
  for (size_t i = 0; i < map.size(); ++i) EXPECT_EQ(s.vertices[i], cube.vertices[map[i]]);
  EXPECT_EQ(boundary_vertices(cube), map);
}

TEST(Geometry, DihedralAnglesOfARegularTet) {
  TetMesh t;
  t.vertices = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  t.tets = {{0, 1, 2, 3}};
  if (tet_volume6(t.vertices[0], t.vertices[1], t.vertices[2], t.vertices[3]) < 0) std::swap(t.tets[0][2], t.tets[0][3]);
  EXPECT_NEAR(min_dihedral_angle_deg(t), 70.528779, 1e-5);
  EXPECT_NEAR(mean_edge_length(t), std::sqrt(8.0), 1e-12);
}

TEST(Geometry, PlaneReflection) {
  Plane p{{0, 0, 1}, 0.5};
  Vec3 r = p.reflect({1, 2, 3});
  EXPECT_EQ(r, (Vec3{1, 2, -2}));
  EXPECT_DOUBLE_EQ(p.signed_distance({0, 0, 3}), 2.5);
  EXPECT_EQ(p.reflect(r), (Vec3{1, 2, 3}));
}

TEST(Geometry, RemapToSameMeshIsIdentity) {
  TetMesh m = test::grid_box({1, 1, 1}, {3, 3, 3});
  std::vector<Muscle> muscles = {{"a", {0, 5}, {m.vertices[0], m.vertices[5]}},
                                 {"b", {7, 20}, {m.vertices[7], m.vertices[20]}}};
  std::vector<std::array<double, 2>> dist;
  auto out = remap_muscles(muscles, m, {}, &dist);
  ASSERT_EQ(out.size(), 2u);
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].vertices, muscles[i].vertices);
    EXPECT_EQ(dist[i][0], 0.0);
    EXPECT_EQ(dist[i][1], 0.0);
  }
}

TEST(Geometry, RemapSnapsToNearestAndKeepsEndsDistinct) {
  TetMesh m = test::grid_box({1, 1, 1}, {1, 1, 1});  // 8 corners
  Muscle mu{"m", {0, 0}, {Vec3{0.1, 0.05, 0.0}, Vec3{0.05, 0.1, 0.0}}};
  auto out = remap_muscles({mu}, m);
  EXPECT_NE(out[0].vertices[0], out[0].vertices[1]);
  EXPECT_EQ(m.vertices[out[0].vertices[0]], (Vec3{0, 0, 0}));
}
