// SoftBodyModel and the voxel test robot: invariants of the compiled model, and input validation.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "softgait/error.h"
#include "softgait/evolve/soft_body_model.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

TEST(VoxelRobot, MeshesArePositiveAndFillTheBoxes) {
  // Body 1 x 0.25 x 0.75 plus four 0.25^3 legs.
  const double expected = 1.0 * 0.25 * 0.75 + 4 * 0.25 * 0.25 * 0.25;
  for (int d : {1, 2, 3}) {
    const VoxelRobot robot = voxel_quadruped(d);
    for (const auto& t : robot.mesh.tets) {
      const auto& v = robot.mesh.vertices;
      EXPECT_GT(tet_volume6(v[t[0]], v[t[1]], v[t[2]], v[t[3]]), 0);
    }
    EXPECT_NEAR(volume(robot.mesh), expected, 1e-12);
    EXPECT_EQ(robot.muscles.size(), 8u);
    const Box3 box = bounding_box(robot.mesh.vertices);
    EXPECT_DOUBLE_EQ(box.lo.y, 0.0);
    EXPECT_DOUBLE_EQ(box.lo.z, -box.hi.z);  // symmetric about z = 0
  }
  EXPECT_EQ(voxel_quadruped(1).mesh.vertices.size(), 56u);
  EXPECT_EQ(voxel_quadruped(2).mesh.vertices.size(), 261u);
}

TEST(VoxelRobot, MusclesAreMirrorImages) {
  for (int d : {1, 2}) {
    const VoxelRobot robot = voxel_quadruped(d);
    for (int k = 0; k < 8; k += 4) {
      for (int f = 0; f < 2; ++f) {
        // Left leg muscle k + f and right leg muscle k + 2 + f.
        const Muscle& l = robot.muscles[k + f];
        const Muscle& r = robot.muscles[k + 2 + f];
        for (int e = 0; e < 2; ++e) {
          const Vec3 a = robot.mesh.vertices[l.vertices[e]], b = robot.mesh.vertices[r.vertices[e]];
          EXPECT_NEAR(a.x, b.x, 1e-12);
          EXPECT_NEAR(a.y, b.y, 1e-12);
          EXPECT_NEAR(a.z, -b.z, 1e-12);
        }
      }
    }
  }
}

TEST(SoftBodyModel, MassesWeightsAndRestData) {
  ModelSettings settings;
  settings.mass_density = 250.0;
  const VoxelRobot robot = voxel_quadruped(2);
  const SoftBodyModel model(robot.mesh, robot.muscles, settings);
  EXPECT_NEAR(model.total_mass(), 250.0 * volume(robot.mesh), 1e-9);
  EXPECT_NEAR(std::accumulate(model.node_masses().begin(), model.node_masses().end(), 0.0), model.total_mass(), 1e-9);
  EXPECT_NEAR(model.rest_com().z, 0.0, 1e-12);
  for (const MuscleNodes& m : model.muscles())
    for (const MuscleEnd& e : m.ends) {
      ASSERT_EQ(e.nodes.size(), e.weights.size());
      EXPECT_NEAR(std::accumulate(e.weights.begin(), e.weights.end(), 0.0), 1.0, 1e-12);
      for (int i : e.nodes) EXPECT_GT(i, -1);
    }
  // Rest inverse times rest edges is the identity.
  for (int t = 0; t < model.tet_count(); ++t) {
    const auto& tet = model.tets()[t];
    const auto& x = model.rest_positions();
    const Vec3 e[3] = {x[tet[1]] - x[tet[0]], x[tet[2]] - x[tet[0]], x[tet[3]] - x[tet[0]]};
    const auto& b = model.tet_rest_inverse()[t];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const double v = b[3 * i] * e[j].x + b[3 * i + 1] * e[j].y + b[3 * i + 2] * e[j].z;
        EXPECT_NEAR(v, i == j ? 1.0 : 0.0, 1e-12);
      }
  }
  // Every tet's 16 block slots point at the right adjacency entries.
  for (int t = 0; t < model.tet_count(); ++t)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        const int slot = model.tet_blocks()[t][4 * a + b];
        const int i = model.tets()[t][a];
        EXPECT_GE(slot, model.adjacency_offsets()[i]);
        EXPECT_LT(slot, model.adjacency_offsets()[i + 1]);
        EXPECT_EQ(model.adjacency()[slot], model.tets()[t][b]);
      }
}

TEST(SoftBodyModel, MuscleEndsCoverTheSameRegionAtEveryDensity) {
  // The ends' mass fraction of the body stays put as the mesh refines (fixed physical radius).
  std::vector<double> fraction;
  for (int d : {2, 3, 4}) {
    const VoxelRobot robot = voxel_quadruped(d);
    const SoftBodyModel model(robot.mesh, robot.muscles);
    const MuscleEnd& end = model.muscles()[0].ends[1];  // top end, inside the body
    double m = 0;
    for (int i : end.nodes) m += model.node_masses()[i];
    fraction.push_back(m / model.total_mass());
  }
  for (double f : fraction) EXPECT_NEAR(f / fraction.back(), 1.0, 0.35);
}

TEST(SoftBodyModel, RejectsInvalidInput) {
  const VoxelRobot robot = voxel_quadruped(1);
  TetMesh bad = robot.mesh;
  std::swap(bad.tets[3][0], bad.tets[3][1]);
  EXPECT_THROW(SoftBodyModel(bad, {}), Error);
  bad = robot.mesh;
  bad.tets[0][2] = 9999;
  EXPECT_THROW(SoftBodyModel(bad, {}), Error);
  bad = robot.mesh;
  bad.vertices.push_back({5, 5, 5});  // in no tet: it would be a massless node
  EXPECT_THROW(SoftBodyModel(bad, {}), Error);
  bad = robot.mesh;
  {
    // A second, separate tet.
    const int base = static_cast<int>(bad.vertices.size());
    bad.vertices.insert(bad.vertices.end(), {{5, 0, 0}, {6, 0, 0}, {5, 1, 0}, {5, 0, 1}});
    bad.tets.push_back({base, base + 1, base + 2, base + 3});
    EXPECT_THROW(SoftBodyModel(bad, {}), Error);
  }
  bad = robot.mesh;
  bad.vertices[0].x = std::nan("");
  EXPECT_THROW(SoftBodyModel(bad, {}), Error);
  std::vector<Muscle> muscles = robot.muscles;
  muscles[0].anchors[0] = {3, 3, 3};
  EXPECT_THROW(SoftBodyModel(robot.mesh, muscles), Error);
  muscles = robot.muscles;
  muscles[0].vertices[1] = muscles[0].vertices[0];
  EXPECT_THROW(SoftBodyModel(robot.mesh, muscles), Error);
  ModelSettings settings;
  settings.mass_density = -1;
  EXPECT_THROW(SoftBodyModel(robot.mesh, robot.muscles, settings), Error);
  try {
    bad = robot.mesh;
    bad.tets[0][2] = 9999;
    SoftBodyModel model(bad, {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("tet 0"), std::string::npos) << e.what();
  }
}
