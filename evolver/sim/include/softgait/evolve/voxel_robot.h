#pragma once
/// Structured tet meshes of box unions, and the voxel test quadruped that tests and benchmarks
/// share until the shipped robot's CGAL meshes exist. Each grid cube is split into 6 positively
/// oriented tets around its main diagonal (a conforming Freudenthal-Kuhn triangulation).
#include <vector>

#include "softgait/geometry.h"
#include "softgait/evolve/simulate.h"
#include "softgait/muscle.h"

namespace softgait::evolve {

/// Tet mesh of the grid cubes (edge `cell`, grid anchored at `origin`) whose centres lie in any of
/// `boxes`. Throws Error if cell <= 0 or no cube is selected.
TetMesh voxel_tet_mesh(const std::vector<Box3>& boxes, Vec3 origin, double cell);

/// A mesh and its muscles.
struct VoxelRobot {
  TetMesh mesh;
  std::vector<Muscle> muscles;
};

/// The test quadruped: body [-0.5, 0.5] x [0.25, 0.5] x [-0.375, 0.375] m on four 0.25 m cube legs,
/// feet at y = 0, symmetric about z = 0 (front is +x). Eight vertical muscles, on the front and the
/// back face of each leg, from the foot (y = 0) to the body's top (y = 0.5), in the order
/// fl_front, fl_back, fr_front, fr_back, hl_front, hl_back, hr_front, hr_back (f/h: front/hind,
/// l/r: +z/-z). `divisions` cells per 0.25 m: 1 -> 46 vertices, 2 -> 207, 3 -> 556, 4 -> 1165.
VoxelRobot voxel_quadruped(int divisions);

/// A hand-written travelling-wave gait for voxel_quadruped's muscles: the legs fire in the order
/// hind right, hind left, front right, front left, a quarter period apart, each leg's back muscle
/// half a period after its front one; duty 0.5.
std::vector<MuscleWave> quadruped_travelling_wave(double period);

}  // namespace softgait::evolve
