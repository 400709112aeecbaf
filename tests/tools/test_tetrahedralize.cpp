// Tetrahedralization: volume fidelity, orientation, closed boundary, tet quality, vertex targets,
// determinism, refusal of open input, and mirror-symmetric meshes (mirror.h).
#include "softgait/author/tetrahedralize.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <utility>

#include "softgait/author/import.h"
#include "test_util.h"
#include "softgait/author/mirror.h"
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

// A density that does not mesh does not stop the others; the error names it, why, and the nearest
// density (in vertices) that meshes. A sphere has no mesh of 8 vertices (its coarsest has 14).
TEST(Tetrahedralize, ADensityThatDoesNotMeshNamesTheNearestThatDoes) {
  const SurfaceMesh sphere = icosphere(2);
  const std::string e = error_of([&] { tetrahedralize_densities(sphere, {{"tiny", 8}, {"low", 100}, {"med", 300}}); });
  EXPECT_EQ(e.rfind("density tiny (8 vertices) does not mesh: tetrahedralize: no mesh passes", 0), 0u) << e;
  EXPECT_NE(e.find("no cell size gives 8 vertices within 20%"), std::string::npos) << e;
  EXPECT_NE(e.find("the nearest density that meshes is low (100 vertices): give tiny a count nearer low's, or leave it out"),
            std::string::npos) << e;
  const std::string none = error_of([&] { tetrahedralize_densities(sphere, {{"a", 6}, {"b", 8}}); });
  EXPECT_NE(none.find("density a (6 vertices) does not mesh"), std::string::npos) << none;
  EXPECT_NE(none.find("; nor does b; no density meshes"), std::string::npos) << none;
}

// A slab much thinner than the cells is refined without end at a coarse target; the refinement
// budget stops each mesher instead (small here, so that the test is quick), and the error says so.
TEST(Tetrahedralize, ARefinementStopsAtItsVertexBudget) {
  SurfaceMesh slab = cube(1.0);
  for (Vec3& v : slab.vertices) v.z *= 0.01;
  TargetOptions options;
  options.min_refine_vertices = 2000;
  options.refine_vertices_per_target = 20;
  options.max_runs = 3;  // a stopped refinement sends the search coarser; three steps say enough
  const std::string e = error_of([&] { tetrahedralize_to_target(slab, 100, {}, options); });
  EXPECT_NE(e.find("the refinement passed 2000 vertices and was stopped (expected a model without parts much "
                   "thinner than the cells)"),
            std::string::npos)
      << e;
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

// Every vertex's mirror image is a vertex and every tet's a tet: the mesh is its own mirror image.
void expect_mirror_symmetric(const TetMesh& mesh, const Plane& plane) {
  std::map<std::array<double, 3>, int> index;
  for (int i = 0; i < static_cast<int>(mesh.vertices.size()); ++i)
    index[{mesh.vertices[i].x, mesh.vertices[i].y, mesh.vertices[i].z}] = i;
  std::vector<int> image(mesh.vertices.size(), -1);
  for (int i = 0; i < static_cast<int>(mesh.vertices.size()); ++i) {
    const Vec3 r = plane.reflect(mesh.vertices[i]);
    const auto it = index.find({r.x, r.y, r.z});
    ASSERT_NE(it, index.end()) << "vertex " << i << " has no mirror image";
    image[i] = it->second;
  }
  std::map<std::array<int, 4>, int> tets;
  for (auto t : mesh.tets) {
    std::sort(t.begin(), t.end());
    ++tets[t];
  }
  for (const auto& t : mesh.tets) {
    std::array<int, 4> m{image[t[0]], image[t[1]], image[t[2]], image[t[3]]};
    std::sort(m.begin(), m.end());
    EXPECT_EQ(tets.count(m), 1u) << "a tet has no mirror image";
  }
}

TEST(Mirror, HalfCubeMirroredIsTheCubeAndBadHalvesAreRefused) {
  SurfaceMesh whole = cube(2.0);
  for (Vec3& p : whole.vertices) p = p - Vec3{1, 1, 1};
  const Plane plane{{1, 0, 0}, 0.0};  // x = 0: reflection is exact (a sign), so is the symmetry
  const SurfaceMesh half = half_surface(whole, plane);
  EXPECT_NEAR(volume(half), 4.0, 1e-12);
  for (const Vec3& p : half.vertices) EXPECT_LE(p.x, 0.0);
  MeshQuality quality;
  quality.mirror_plane = plane;
  const TetMesh mesh = tetrahedralize(half, 0.8, quality);
  expect_valid(mesh);
  EXPECT_NEAR(volume(mesh), 8.0, 1e-9);
  expect_mirror_symmetric(mesh, plane);
  // Canonical order: the same mesh from a shuffled copy gives the same bytes.
  TetMesh shuffled = mesh;
  std::reverse(shuffled.tets.begin(), shuffled.tets.end());
  for (auto& t : shuffled.tets) t = {t[1], t[2], t[0], t[3]};
  EXPECT_EQ(format_tet(canonical_tet_mesh(shuffled)), format_tet(mesh));
  // A plane that misses the body, and a half that reaches across its plane.
  EXPECT_THROW(half_surface(whole, Plane{{1, 0, 0}, 5.0}), Error);
  TetMesh across;
  across.vertices = {{-1, 0, 0}, {1, 0, 0}, {-1, 1, 0}, {-1, 0, 1}};
  across.tets = {{0, 1, 2, 3}};
  EXPECT_THROW(mirrored_tet_mesh(across, plane), Error);
}

// The shipped robot meshed as a half and its mirror image (the default of softgait-author build):
// every density is its own mirror image, keeps the model's shape exactly and hits its target, and
// the reported size gives the same bytes again.
TEST(Tetrahedralize, ShippedQuadrupedMirrored) {
  const SurfaceMesh surface = import_model(std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/quadruped.obj");
  const Plane plane{{0, 0, 1}, 0.0};
  const SurfaceMesh half = half_surface(surface, plane);
  MeshQuality quality;
  quality.mirror_plane = plane;
  std::vector<TargetReport> reports;
  const std::vector<DensitySpec> specs = {{"low", 100}, {"medlow", 300}, {"med", 1000}};
  const auto meshes = tetrahedralize_densities(half, specs, quality, {}, &reports);
  ASSERT_EQ(meshes.size(), specs.size());
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    SCOPED_TRACE(specs[i].name);
    expect_valid(meshes[i], 11.0);
    expect_mirror_symmetric(meshes[i], plane);
    EXPECT_EQ(reports[i].vertices, static_cast<int>(meshes[i].vertices.size()));
    EXPECT_NEAR(static_cast<double>(meshes[i].vertices.size()) / specs[i].target_vertices, 1.0, 0.2);
    EXPECT_TRUE(reports[i].features_protected);
    EXPECT_NEAR(volume(meshes[i]) / volume(surface), 1.0, 1e-9);
    EXPECT_LT(measure_shape(surface, boundary_surface(meshes[i])).hausdorff_ratio, 1e-9);
    MeshQuality reported = quality;
    reported.seed = reports[i].seed;
    reported.remesh_edge_length = reports[i].remesh_edge_length;
    EXPECT_EQ(format_tet(tetrahedralize(half, reports[i].cell_size, reported)), format_tet(meshes[i]));
  }
}

}  // namespace
}  // namespace softgait::author
