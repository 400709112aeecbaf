// Tetrahedralization of a third-party organic model at all five shipped densities, as found and
// as a copy rescaled by 37 and rotated about a skew axis (label "slow": minutes on 2 cores).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "softgait/author/import.h"
#include "softgait/author/tetrahedralize.h"
#include "softgait/formats.h"

namespace softgait::author {
namespace {

// `surface` scaled by `scale`, then rotated by `degrees` about the unit axis (1, 2, 3) / |.|, then moved.
SurfaceMesh transformed(SurfaceMesh surface, double scale, double degrees, const Vec3& shift) {
  const Vec3 k = Vec3{1, 2, 3} / norm(Vec3{1, 2, 3});
  const double a = degrees * 3.14159265358979323846 / 180, c = std::cos(a), s = std::sin(a);
  for (Vec3& v : surface.vertices) {
    const Vec3 p = v * scale;
    // Rodrigues: p cos a + (k x p) sin a + k (k . p)(1 - cos a).
    const Vec3 kxp{k.y * p.z - k.z * p.y, k.z * p.x - k.x * p.z, k.x * p.y - k.y * p.x};
    v = p * c + kxp * s + k * (dot(k, p) * (1 - c)) + shift;
  }
  return surface;
}

void expect_all_densities(const SurfaceMesh& surface) {
  const std::vector<DensitySpec> specs = default_densities();
  std::vector<TargetReport> reports;
  const auto meshes = tetrahedralize_densities(surface, specs, {}, {}, &reports);
  ASSERT_EQ(meshes.size(), specs.size());
  const double surface_volume = volume(surface);
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    SCOPED_TRACE(specs[i].name);
    const TetMesh& mesh = meshes[i];
    EXPECT_NEAR(static_cast<double>(mesh.vertices.size()) / specs[i].target_vertices, 1.0, 0.2);
    if (i > 0) {
      EXPECT_GT(mesh.vertices.size(), meshes[i - 1].vertices.size());
    }
    EXPECT_GE(min_dihedral_angle_deg(mesh), 10.0);
    for (const auto& t : mesh.tets)
      ASSERT_GT(tet_volume6(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], mesh.vertices[t[3]]), 0);
    SurfaceMesh boundary;
    ASSERT_NO_THROW(boundary = checked_boundary(mesh, specs[i].name));
    // At med and finer the tet mesh keeps the enclosed volume within 5%.
    if (specs[i].target_vertices >= 1000) {
      EXPECT_NEAR(volume(mesh) / surface_volume, 1.0, 0.05);
    }
    // Same input, same bytes: the reported size and settings give the search's mesh again.
    MeshQuality reported;
    reported.seed = reports[i].seed;
    reported.protect_features = reports[i].features_protected;
    reported.manifold = reports[i].manifold;
    EXPECT_EQ(format_tet(tetrahedralize(surface, reports[i].cell_size, reported)), format_tet(mesh));
  }
}

SurfaceMesh elephant() {
  const std::string path = std::string(SOFTGAIT_TEST_DATA) + "/models/elephant.off";
  EXPECT_TRUE(std::filesystem::exists(path)) << path;
  return import_model(path);
}

TEST(TetrahedralizeSlow, ElephantAllDensities) { expect_all_densities(elephant()); }

TEST(TetrahedralizeSlow, ElephantScaledAndRotatedAllDensities) {
  expect_all_densities(transformed(elephant(), 37, 50, Vec3{100, -20, 5}));
}

}  // namespace
}  // namespace softgait::author
