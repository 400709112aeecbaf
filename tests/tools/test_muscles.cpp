#include "softgait/author/muscles.h"

#include <gtest/gtest.h>

#include "softgait/author/import.h"
#include "softgait/author/tetrahedralize.h"
#include "softgait/error.h"

using namespace softgait;
using namespace softgait::author;

namespace {
const std::string kRobot = std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/quadruped.obj";

const SurfaceMesh& robot() {
  static const SurfaceMesh s = import_model(kRobot);
  return s;
}
const TetMesh& robot_mesh() {
  static const TetMesh m = tetrahedralize_to_target(robot(), 1000);
  return m;
}
const Plane kMirror{{0, 0, 1}, 0.0};
}  // namespace

TEST(Muscles, FindsTheRobotsSymmetryPlane) {
  Plane p = find_symmetry_plane(robot());
  EXPECT_EQ(p.normal, (Vec3{0, 0, 1}));
  EXPECT_NEAR(p.offset, 0.0, 1e-12);
}

TEST(Muscles, FindsAPlaneAcrossX) {
  // The robot turned by 90 degrees about y: its mirror plane is now x = 0.
  SurfaceMesh turned = robot();
  for (Vec3& v : turned.vertices) v = {v.z, v.y, -v.x};
  Plane p = find_symmetry_plane(turned);
  EXPECT_EQ(p.normal, (Vec3{1, 0, 0}));
  EXPECT_NEAR(p.offset, 0.0, 1e-9);
}

TEST(Muscles, RayHitsAndMisses) {
  SurfaceQuery q(robot());
  auto hit = q.ray({0, 1, 0}, {0, -1, 0}, 2.0);  // straight down onto the torso's top (y = 0.42)
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->point.y, 0.42, 1e-6);  // the model went through assimp's floats
  EXPECT_NEAR(hit->normal.y, 1.0, 1e-12);
  EXPECT_FALSE(q.ray({0, 1, 0}, {0, 1, 0}, 2.0));
  auto c = q.closest({0, 0.5, 0});
  EXPECT_NEAR(c.distance, 0.08, 1e-6);
}

TEST(Muscles, MirrorOfASurfacePointIsItsReflection) {
  SurfaceQuery q(robot());
  // Surface points on the left side, on faces of every orientation, including points whose naive
  // ray toward the plane would pass through the body.
  for (Vec3 p : {Vec3{0.5, 0.02, -0.13}, Vec3{0.42, 0.02, -0.2}, Vec3{0.45, 0.42, -0.15}, Vec3{0.3, 0.22, -0.15},
                 Vec3{-0.42, 0.1, -0.06}, Vec3{0.1, 0.3, -0.2}}) {
    ASSERT_LT(q.closest(p).distance, 1e-6) << "test point not on the surface";
    Vec3 m = mirror_point(q, kMirror, p, 0.03);
    EXPECT_LT(norm(m - kMirror.reflect(p)), 1e-6) << p.x << " " << p.y << " " << p.z;
  }
}

TEST(Muscles, MirrorOfANearbyPointLandsOnTheSurface) {
  SurfaceQuery q(robot());
  // Slightly off the surface (a user's rounded coordinate): the mirror lands on the surface.
  Vec3 p{0.2, 0.425, -0.1};
  Vec3 m = mirror_point(q, kMirror, p, 0.03);
  EXPECT_LT(q.closest(m).distance, 1e-9);
  EXPECT_LT(norm(m - kMirror.reflect(p)), 0.006);
}

TEST(Muscles, MirroredMusclesSnapWithinOneEdgeLengthOfTheReflection) {
  MuscleSpec spec;
  spec.list = {{"fl_front_l", {Vec3{0.5, 0.02, -0.13}, "", -1}, {Vec3{0.5, 0.40, -0.13}, "", -1}, true},
               {"back_l", {Vec3{0.45, 0.42, -0.15}, "", -1}, {Vec3{-0.45, 0.42, -0.15}, "", -1}, true},
               {"belly_l", {Vec3{0.30, 0.22, -0.15}, "", -1}, {Vec3{-0.30, 0.22, -0.15}, "", -1}, true}};
  auto resolved = resolve_muscles(spec, robot(), kMirror, {}, "spec.json");
  ASSERT_EQ(resolved.size(), 6u);
  EXPECT_EQ(resolved[1].name, "fl_front_r");
  EXPECT_EQ(resolved[1].mirror_of, "fl_front_l");
  const TetMesh& mesh = robot_mesh();
  const double edge = mean_edge_length(mesh);
  auto snapped = snap_muscles(resolved, mesh, true, "med");
  std::vector<int> surface = boundary_vertices(mesh);
  for (size_t i = 0; i < snapped.size(); i += 2) {
    for (int k = 0; k < 2; ++k) {
      Vec3 original = mesh.vertices[snapped[i].vertices[k]];
      Vec3 mirrored = mesh.vertices[snapped[i + 1].vertices[k]];
      EXPECT_LT(norm(mirrored - kMirror.reflect(original)), edge) << snapped[i].name;
      EXPECT_TRUE(std::binary_search(surface.begin(), surface.end(), snapped[i].vertices[k]));
    }
  }
}

TEST(Muscles, RemappingToTheSameDensityIsTheIdentity) {
  const TetMesh& mesh = robot_mesh();
  std::vector<int> surface = boundary_vertices(mesh);
  std::vector<ResolvedMuscle> r = {{"a", {mesh.vertices[surface[3]], mesh.vertices[surface[40]]}, ""},
                                   {"b", {mesh.vertices[surface[7]], mesh.vertices[surface[90]]}, ""}};
  auto once = snap_muscles(r, mesh, true, "med");
  EXPECT_EQ(once[0].vertices, (std::array<int, 2>{surface[3], surface[40]}));
  EXPECT_EQ(once[1].vertices, (std::array<int, 2>{surface[7], surface[90]}));
  auto again = remap_muscles(once, mesh, surface);
  for (size_t i = 0; i < once.size(); ++i) EXPECT_EQ(again[i].vertices, once[i].vertices);
  for (double e : snap_errors(once, mesh)) EXPECT_EQ(e, 0.0);
}

TEST(Muscles, VertexEndpointsAndTheirErrors) {
  Density d;
  d.name = "med";
  d.tet = robot_mesh();
  MuscleSpec spec;
  spec.list = {{"m", {std::nullopt, "med", 5}, {std::nullopt, "med", 9}, false}};
  auto r = resolve_muscles(spec, robot(), kMirror, {&d}, "spec.json");
  EXPECT_EQ(r[0].anchors[0], d.tet.vertices[5]);
  spec.list[0].b.vertex = 1 << 30;
  try {
    resolve_muscles(spec, robot(), kMirror, {&d}, "spec.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("spec.json: muscles.list[0].b: vertex 1073741824 out of range"),
              std::string::npos) << e.what();
  }
  spec.list[0].b.density = "max";
  EXPECT_THROW(resolve_muscles(spec, robot(), kMirror, {&d}, "spec.json"), Error);
}

TEST(Muscles, CollidingMusclesAreAnErrorNamingBoth) {
  const TetMesh& mesh = robot_mesh();
  std::vector<ResolvedMuscle> r = {{"a", {Vec3{0.5, 0.02, -0.13}, Vec3{0.5, 0.4, -0.13}}, ""},
                                   {"b", {Vec3{0.5, 0.021, -0.13}, Vec3{0.5, 0.401, -0.13}}, ""}};
  try {
    snap_muscles(r, mesh, true, "med");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("density \"med\": muscles \"a\" and \"b\" snap to the same two vertices"),
              std::string::npos) << e.what();
  }
}
