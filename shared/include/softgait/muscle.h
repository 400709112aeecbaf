#pragma once
/// A muscle: a named pair of tet-mesh vertices, with the model-space endpoint positions the
/// vertices were snapped from (kept so a muscle can be remapped to any other density).
#include <array>
#include <string>
#include <vector>

#include "softgait/geometry.h"

namespace softgait {

struct Muscle {
  std::string name;                ///< unique within a density: [A-Za-z0-9_.-], 1..64 characters
  std::array<int, 2> vertices{};   ///< 0-based tet-mesh vertex indices, distinct
  std::array<Vec3, 2> anchors{};   ///< endpoint positions the vertices were snapped from
};

/// True when `name` is a valid muscle name.
bool is_valid_muscle_name(const std::string& name);

/// Snap each muscle's anchors to the nearest vertex among `candidates` (indices into mesh.vertices;
/// all vertices when empty). Ties go to the lower index. Returns muscles with new vertex indices and
/// the same anchors; `snap_distance` (optional) receives #M x 2 distances.
std::vector<Muscle> remap_muscles(const std::vector<Muscle>& muscles, const TetMesh& mesh,
                                  const std::vector<int>& candidates = {},
                                  std::vector<std::array<double, 2>>* snap_distance = nullptr);

}  // namespace softgait
