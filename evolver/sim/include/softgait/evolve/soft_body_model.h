#pragma once
/// The immutable, compiled form of one mesh density: rest shape, masses, muscle node sets and the
/// per-tet rest data every simulation of that mesh needs. Built once, shared read-only by any number
/// of concurrent evaluations (like MuJoCo's mjModel).
#include <array>
#include <string>
#include <vector>

#include "softgait/geometry.h"
#include "softgait/muscle.h"

namespace softgait::evolve {

/// Choices fixed per experiment (not evolved).
struct ModelSettings {
  double mass_density = 100.0;  ///< kg/m^3 (a foam-like solid: the 1 m test quadruped weighs 25 kg)
  /// m: each muscle end pulls on every node whose rest position lies within this distance of the
  /// end's anchor, spread by mass, so a muscle acts on the same material region at every density.
  /// A bundle's strength calibration is computed at kMuscleRadius.
  double muscle_radius = kMuscleRadius;
};

/// A muscle compiled against one mesh.
struct MuscleNodes {
  std::string name;
  std::array<MuscleEnd, 2> ends;
  double rest_length = 0;  ///< m, distance between the two ends' weighted rest centroids
  /// The bundle's calibration (Muscle::strength_scale): the force multiplier at each
  /// kCalibrationPoissonRatios entry; the simulation evaluates it at the material's Poisson ratio.
  std::array<double, 3> strength_scale{1.0, 1.0, 1.0};
};

/// Read-only simulation model of one tet mesh. Throws Error from the constructor on invalid input
/// (empty mesh, non-finite vertex, index out of range, non-positive tet volume, vertex in no tet,
/// muscle anchor farther than muscle_radius from its vertex, ...).
class SoftBodyModel {
 public:
  SoftBodyModel(const TetMesh& mesh, const std::vector<Muscle>& muscles, const ModelSettings& settings = {});

  int vertex_count() const { return static_cast<int>(m_rest.size()); }
  int tet_count() const { return static_cast<int>(m_tets.size()); }
  const ModelSettings& settings() const { return m_settings; }
  const std::vector<Vec3>& rest_positions() const { return m_rest; }           ///< #V x 3, m
  const std::vector<std::array<int, 4>>& tets() const { return m_tets; }       ///< #T x 4
  const std::vector<double>& node_masses() const { return m_mass; }            ///< #V, kg (lumped: rho V_t / 4)
  const std::vector<double>& tet_rest_volumes() const { return m_tet_volume; }  ///< #T, m^3
  /// #T x 3 x 3 (row-major) inverse of the rest edge matrix [X1-X0, X2-X0, X3-X0].
  const std::vector<std::array<double, 9>>& tet_rest_inverse() const { return m_dm_inverse; }
  const std::vector<MuscleNodes>& muscles() const { return m_muscles; }

  double total_mass() const { return m_total_mass; }     ///< kg
  double rest_volume() const { return m_rest_volume; }   ///< m^3
  Vec3 rest_com() const { return m_rest_com; }           ///< mass-weighted centre of the rest shape
  Box3 rest_box() const { return m_rest_box; }           ///< bounding box of the rest shape
  double min_rest_altitude() const { return m_min_altitude; }  ///< m, smallest tet altitude (sets solver cost)

  /// Node adjacency (two nodes are adjacent when they share a tet; every node is its own neighbour)
  /// in compressed rows: neighbours of node i are adjacency()[adjacency_offsets()[i] ..
  /// adjacency_offsets()[i+1]), ascending. #V+1 offsets.
  const std::vector<int>& adjacency_offsets() const { return m_adj_offsets; }
  const std::vector<int>& adjacency() const { return m_adj; }
  /// #T x 16: for tet t and local nodes (a, b), the index into adjacency() of the pair
  /// (tets()[t][a], tets()[t][b]), at [4 a + b]. Lets per-tet 3x3 blocks be summed into a block matrix.
  const std::vector<std::array<int, 16>>& tet_blocks() const { return m_tet_blocks; }

 private:
  // The constructor's stages, in order; each throws Error on what it checks.
  void measure_tets();                                 // masses, volumes, rest shape, altitudes
  void build_adjacency();                              // node adjacency, connectivity, tet block slots
  void place_muscles(const std::vector<Muscle>& muscles);  // muscle ends and rest lengths

  ModelSettings m_settings;
  std::vector<Vec3> m_rest;
  std::vector<std::array<int, 4>> m_tets;
  std::vector<double> m_mass, m_tet_volume;
  std::vector<std::array<double, 9>> m_dm_inverse;
  std::vector<MuscleNodes> m_muscles;
  double m_total_mass = 0, m_rest_volume = 0, m_min_altitude = 0;
  Vec3 m_rest_com{};
  Box3 m_rest_box{};
  std::vector<int> m_adj_offsets, m_adj;
  std::vector<std::array<int, 16>> m_tet_blocks;
};

/// Mass-weighted centre of the model's nodes at the positions `position(i)` gives (a Vec3 for node
/// i). The one summation order, so every centre of mass of the same positions is bitwise the same.
template <class Position>
Vec3 centre_of_mass(const SoftBodyModel& model, Position position) {
  const std::vector<double>& m = model.node_masses();
  double x = 0, y = 0, z = 0;
  for (int i = 0; i < model.vertex_count(); ++i) {
    const Vec3 p = position(i);
    x += m[i] * p.x;
    y += m[i] * p.y;
    z += m[i] * p.z;
  }
  return Vec3{x, y, z} / model.total_mass();
}
/// The centre of mass at #V node positions `x`.
inline Vec3 centre_of_mass(const SoftBodyModel& model, const std::vector<Vec3>& x) {
  return centre_of_mass(model, [&](int i) { return x[static_cast<size_t>(i)]; });
}

}  // namespace softgait::evolve
