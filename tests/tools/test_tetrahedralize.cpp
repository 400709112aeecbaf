// Tetrahedralization: volume fidelity, orientation, closed boundary, tet quality, vertex targets,
// determinism, and refusal of open input.
#include "softgait/author/tetrahedralize.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <utility>

#include "softgait/author/import.h"
#include "softgait/author/shape.h"
#include "softgait/error.h"
#include "softgait/formats.h"

namespace softgait::author {
namespace {

SurfaceMesh cube(double side) {
  SurfaceMesh m;
  for (int i = 0; i < 8; ++i) m.vertices.push_back({side * (i & 1), side * ((i >> 1) & 1), side * ((i >> 2) & 1)});
  m.faces = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
             {2, 6, 7}, {2, 7, 3}, {1, 3, 7}, {1, 7, 5}, {0, 4, 6}, {0, 6, 2}};
  return m;
}

// Unit icosphere: an icosahedron subdivided `levels` times, vertices projected to the sphere.
SurfaceMesh icosphere(int levels) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  SurfaceMesh m;
  m.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.faces = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
             {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
             {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& v : m.vertices) v = v / norm(v);
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> middle;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = middle.find(key);
      if (it != middle.end()) return it->second;
      const Vec3 p = (m.vertices[a] + m.vertices[b]) * 0.5;
      m.vertices.push_back(p / norm(p));
      return middle[key] = static_cast<int>(m.vertices.size()) - 1;
    };
    std::vector<std::array<int, 3>> faces;
    for (const auto& f : m.faces) {
      const int a = mid(f[0], f[1]), b = mid(f[1], f[2]), c = mid(f[2], f[0]);
      faces.push_back({f[0], a, c});
      faces.push_back({f[1], b, a});
      faces.push_back({f[2], c, b});
      faces.push_back({a, b, c});
    }
    m.faces = faces;
  }
  return m;
}

// Invariants every tetrahedralization must satisfy.
void expect_valid(const TetMesh& tet, double min_angle = 10) {
  ASSERT_FALSE(tet.tets.empty());
  std::vector<char> used(tet.vertices.size(), 0);
  for (const auto& t : tet.tets) {
    EXPECT_GT(tet_volume6(tet.vertices[t[0]], tet.vertices[t[1]], tet.vertices[t[2]], tet.vertices[t[3]]), 0);
    for (int i : t) {
      ASSERT_GE(i, 0);
      ASSERT_LT(i, static_cast<int>(tet.vertices.size()));
      used[i] = 1;
    }
  }
  for (char u : used) EXPECT_TRUE(u) << "a vertex used by no tet";
  EXPECT_GE(min_dihedral_angle_deg(tet), min_angle);
  SurfaceMesh boundary;
  ASSERT_NO_THROW(boundary = checked_boundary(tet, "mesh"));
  EXPECT_NEAR(volume(boundary), volume(tet), 1e-9 * volume(tet));
}

TEST(Tetrahedralize, CubeKeepsItsVolumeExactly) {
  const SurfaceMesh surface = cube(2.0);
  const TetMesh tet = tetrahedralize(surface, 0.5);
  expect_valid(tet);
  EXPECT_NEAR(volume(tet), 8.0, 1e-9);
  // Sharp features are protected: all eight corners are mesh vertices.
  int corners = 0;
  for (const Vec3& v : tet.vertices)
    if ((v.x == 0 || v.x == 2) && (v.y == 0 || v.y == 2) && (v.z == 0 || v.z == 2)) ++corners;
  EXPECT_EQ(corners, 8);
}

TEST(Tetrahedralize, SphereVolumeWithinTwoPercent) {
  const SurfaceMesh surface = icosphere(3);  // 1280 faces
  TargetReport report;
  const TetMesh tet = tetrahedralize_to_target(surface, 1000, {}, {}, &report);
  expect_valid(tet);
  const double ratio = volume(tet) / volume(surface);
  EXPECT_NEAR(ratio, 1.0, 0.02) << "tet volume " << volume(tet) << " surface volume " << volume(surface);
}

TEST(Tetrahedralize, HitsSmallTargets) {
  const SurfaceMesh box = cube(1.0);
  const SurfaceMesh sphere = icosphere(2);
  for (int target : {100, 300}) {
    for (const SurfaceMesh* s : {&box, &sphere}) {
      TargetReport report;
      const TetMesh tet = tetrahedralize_to_target(*s, target, {}, {}, &report);
      SCOPED_TRACE("target " + std::to_string(target) + " got " + std::to_string(tet.vertices.size()));
      EXPECT_NEAR(static_cast<double>(tet.vertices.size()) / target, 1.0, 0.2);
      EXPECT_EQ(report.vertices, static_cast<int>(tet.vertices.size()));
      EXPECT_GT(report.cell_size, 0);
      EXPECT_GE(report.runs, 1);
      expect_valid(tet);
    }
  }
}

TEST(Tetrahedralize, DeterministicAndReproducibleFromReportedSize) {
  const SurfaceMesh surface = icosphere(2);
  TargetReport first, second;
  const std::string a = format_tet(tetrahedralize_to_target(surface, 300, {}, {}, &first));
  const std::string b = format_tet(tetrahedralize_to_target(surface, 300, {}, {}, &second));
  EXPECT_EQ(a, b);
  EXPECT_EQ(first.cell_size, second.cell_size);
  // The search's result is exactly the mesh of the size it reports.
  MeshQuality reported;
  reported.seed = first.seed;
  EXPECT_EQ(format_tet(tetrahedralize(surface, first.cell_size, reported)), a);
}

TEST(Tetrahedralize, DensitiesShareTheSearch) {
  const SurfaceMesh surface = icosphere(2);
  std::vector<TargetReport> reports;
  const std::vector<DensitySpec> specs = {{"a", 100}, {"b", 300}, {"c", 1000}};
  const auto meshes = tetrahedralize_densities(surface, specs, {}, {}, &reports);
  ASSERT_EQ(meshes.size(), 3u);
  ASSERT_EQ(reports.size(), 3u);
  for (std::size_t i = 0; i < specs.size(); ++i) {
    EXPECT_NEAR(static_cast<double>(meshes[i].vertices.size()) / specs[i].target_vertices, 1.0, 0.2);
    MeshQuality reported;
    reported.seed = reports[i].seed;
    EXPECT_EQ(format_tet(meshes[i]), format_tet(tetrahedralize(surface, reports[i].cell_size, reported)));
  }
  EXPECT_GT(reports[0].cell_size, reports[1].cell_size);
  EXPECT_GT(reports[1].cell_size, reports[2].cell_size);
}

TEST(Tetrahedralize, DefaultDensities) {
  const auto d = default_densities();
  ASSERT_EQ(d.size(), 5u);
  EXPECT_EQ(d.front().name, "low");
  EXPECT_EQ(d.front().target_vertices, 100);
  EXPECT_EQ(d.back().name, "max");
  EXPECT_EQ(d.back().target_vertices, 10000);
  for (std::size_t i = 1; i < d.size(); ++i) EXPECT_GT(d[i].target_vertices, d[i - 1].target_vertices);
}

TEST(Tetrahedralize, RefusesOpenSurface) {
  SurfaceMesh open = cube(1.0);
  open.faces.pop_back();
  EXPECT_THROW(tetrahedralize(open, 0.3), Error);
  EXPECT_THROW(tetrahedralize_to_target(open, 100), Error);
  EXPECT_THROW(tetrahedralize(cube(1.0), -1.0), Error);
}

TEST(Tetrahedralize, ShippedQuadruped) {
  const std::string path = std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/quadruped.obj";
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const SurfaceMesh surface = import_model(path);
  std::vector<TargetReport> reports;
  const std::vector<DensitySpec> specs = {{"low", 100}, {"medlow", 300}, {"med", 1000}};
  const auto meshes = tetrahedralize_densities(surface, specs, {}, {}, &reports);
  ASSERT_EQ(meshes.size(), specs.size());
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    SCOPED_TRACE(specs[i].name);
    expect_valid(meshes[i]);
    EXPECT_GE(min_dihedral_angle_deg(meshes[i]), 12.0);
    EXPECT_NEAR(static_cast<double>(meshes[i].vertices.size()) / specs[i].target_vertices, 1.0, 0.2);
    // With protected features (remeshed or not) the box union is meshed exactly.
    EXPECT_TRUE(reports[i].features_protected);
    EXPECT_NEAR(volume(meshes[i]) / volume(surface), 1.0, 1e-9);
    EXPECT_LT(measure_shape(surface, boundary_surface(meshes[i])).hausdorff_ratio, 1e-9);
  }
  // Protecting the thin legs' edges alone takes ~540 vertices: the coarse densities are that mesh
  // coarsened by remeshing, which keeps the edges with fewer vertices.
  EXPECT_GT(reports[0].remesh_edge_length, 0);
  EXPECT_GT(reports[1].remesh_edge_length, 0);
  EXPECT_EQ(reports[2].remesh_edge_length, 0);
  // The reported size, seed and edge length give the search's mesh again.
  for (std::size_t i = 0; i < 2; ++i) {
    MeshQuality reported;
    reported.seed = reports[i].seed;
    reported.remesh_edge_length = reports[i].remesh_edge_length;
    EXPECT_EQ(format_tet(tetrahedralize(surface, reports[i].cell_size, reported)), format_tet(meshes[i])) << specs[i].name;
  }
}

// An organic model (CGAL's elephant, 2775 vertices, a copy of its data set): on its curved thin
// parts (legs, trunk, tusks, tail) coarse complexes can have a non-manifold boundary (an edge in
// four faces), and its few "sharp" tessellation edges, if protected, keep slivers. All five
// densities and a rescaled, rotated copy: test_tetrahedralize_slow.
TEST(Tetrahedralize, OrganicModel) {
  const std::string path = std::string(SOFTGAIT_TEST_DATA) + "/models/elephant.off";
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const SurfaceMesh surface = import_model(path);
  const std::vector<DensitySpec> specs = {{"low", 100}, {"medlow", 300}, {"med", 1000}};
  std::vector<TargetReport> reports;
  const auto meshes = tetrahedralize_densities(surface, specs, {}, {}, &reports);
  ASSERT_EQ(meshes.size(), specs.size());
  const double volume_tolerance[] = {0.25, 0.15, 0.05};  // at 100 vertices the legs and trunk are thin
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    SCOPED_TRACE(specs[i].name);
    expect_valid(meshes[i]);  // min dihedral >= 10 degrees, closed manifold boundary
    EXPECT_NEAR(static_cast<double>(meshes[i].vertices.size()) / specs[i].target_vertices, 1.0, 0.2);
    EXPECT_NEAR(volume(meshes[i]) / volume(surface), 1.0, volume_tolerance[i]);
    if (i > 0) {
      EXPECT_GT(meshes[i].vertices.size(), meshes[i - 1].vertices.size());
    }
  }
  // Same input, same bytes: the reported size and settings give the search's mesh again (retries
  // with other seeds, ODT smoothing and sliver peeling included).
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    MeshQuality reported;
    reported.seed = reports[i].seed;
    reported.protect_features = reports[i].features_protected;
    reported.manifold = reports[i].manifold;
    EXPECT_EQ(format_tet(tetrahedralize(surface, reports[i].cell_size, reported)), format_tet(meshes[i]))
        << specs[i].name;
  }
}

}  // namespace
}  // namespace softgait::author
