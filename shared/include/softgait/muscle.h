#pragma once
/// A muscle: a named pair of tet-mesh vertices, with the model-space endpoint positions the
/// vertices were snapped from (kept so a muscle can be remapped to any other density).
#include <array>
#include <string>
#include <vector>

#include "softgait/geometry.h"

namespace softgait {

/// m: each muscle end pulls on the nodes whose rest positions lie within this distance of the end's
/// anchor (see muscle_ends). Fixed, because a bundle's strength calibration is computed with it.
inline constexpr double kMuscleRadius = 0.15;

/// The evolver's default muscle strength c and reference area A_ref (m^2): a muscle pulls with
/// c * E * A_ref (E: Young's modulus). The author's nonlinear strength calibration is made at them.
inline constexpr double kDefaultMuscleStrength = 0.1;
inline constexpr double kMuscleReferenceArea = 0.012;

/// Poisson ratios at which a muscle's strength scale is calibrated (see Muscle::strength_scale).
inline constexpr std::array<double, 3> kCalibrationPoissonRatios{0.0, 0.25, 0.45};

struct Muscle {
  std::string name;                ///< unique within a density: [A-Za-z0-9_.-], 1..64 characters
  std::array<int, 2> vertices{};   ///< 0-based tet-mesh vertex indices, distinct
  std::array<Vec3, 2> anchors{};   ///< endpoint positions the vertices were snapped from
  /// Multiplies the muscle's force on this mesh, one value per kCalibrationPoissonRatios entry, so
  /// that it strains the body as much as on the bundle's densest mesh (the author's calibration:
  /// linear-elastic static compliance, free body, densest / this mesh). 1 on the densest mesh.
  std::array<double, 3> strength_scale{1.0, 1.0, 1.0};
};

/// A strength scale at Poisson ratio `nu`: the quadratic through its three calibrated values, with
/// nu clamped to the calibrated range [0, 0.45]; where the quadratic is not positive (never for
/// smooth calibrations), the smallest of the three.
double strength_scale_at(const std::array<double, 3>& strength_scale, double nu);

/// One muscle end on a mesh: the nodes it pulls on and their weights.
struct MuscleEnd {
  std::vector<int> nodes;       ///< ascending vertex indices, always including the muscle's own vertex
  std::vector<double> weights;  ///< same length as nodes: node mass / the end's mass, summing to 1
};

/// Lumped node volumes of a tet mesh (a quarter of each tet's volume to each of its corners);
/// node masses are these times the density. Assumes positively oriented tets.
std::vector<double> lumped_volumes(const TetMesh& mesh);

/// The two ends of `muscle` on a mesh with rest positions `rest` and node masses (or volumes)
/// `node_mass`: each end takes the nodes within `radius` of its anchor that are nearer to it than to
/// the other anchor (ties go to end 0; a muscle's own vertex always stays with its end), weighted by
/// mass. The muscle's vertices must be valid and distinct.
std::array<MuscleEnd, 2> muscle_ends(const std::vector<Vec3>& rest, const std::vector<double>& node_mass,
                                     const Muscle& muscle, double radius);

/// Mass-weighted centroid of an end at positions x.
Vec3 end_centroid(const MuscleEnd& end, const std::vector<Vec3>& x);

/// True when `name` is a valid muscle name.
bool is_valid_muscle_name(const std::string& name);

/// Snap each muscle's anchors to the nearest vertex among `candidates` (indices into mesh.vertices;
/// all vertices when empty). Ties go to the lower index. Returns muscles with new vertex indices, the
/// same anchors and strength scales of 1 (uncalibrated); `snap_distance` (optional) receives #M x 2 distances.
std::vector<Muscle> remap_muscles(const std::vector<Muscle>& muscles, const TetMesh& mesh,
                                  const std::vector<int>& candidates = {},
                                  std::vector<std::array<double, 2>>* snap_distance = nullptr);

}  // namespace softgait
