#include "softgait/muscle.h"

#include <limits>

#include "softgait/error.h"

namespace softgait {

bool is_valid_muscle_name(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  for (char c : name) {
    bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' ||
              c == '-';
    if (!ok) return false;
  }
  return true;
}

namespace {
// Nearest candidate to p other than `exclude`; ties go to the lower index (candidates ascending).
int nearest(const TetMesh& mesh, const std::vector<int>& candidates, Vec3 p, int exclude, double* distance) {
  int best = -1;
  double best_d2 = std::numeric_limits<double>::infinity();
  auto consider = [&](int i) {
    if (i == exclude) return;
    Vec3 d = mesh.vertices[static_cast<size_t>(i)] - p;
    double d2 = dot(d, d);
    if (d2 < best_d2 || (d2 == best_d2 && i < best)) {
      best_d2 = d2;
      best = i;
    }
  };
  if (candidates.empty())
    for (int i = 0; i < static_cast<int>(mesh.vertices.size()); ++i) consider(i);
  else
    for (int i : candidates) consider(i);
  if (distance) *distance = std::sqrt(best_d2);
  return best;
}
}  // namespace

std::vector<Muscle> remap_muscles(const std::vector<Muscle>& muscles, const TetMesh& mesh,
                                  const std::vector<int>& candidates,
                                  std::vector<std::array<double, 2>>* snap_distance) {
  const size_t pool = candidates.empty() ? mesh.vertices.size() : candidates.size();
  if (pool < 2) throw Error("cannot place muscles: the mesh has fewer than two candidate vertices");
  std::vector<Muscle> out = muscles;
  if (snap_distance) snap_distance->assign(muscles.size(), {0.0, 0.0});
  for (size_t i = 0; i < out.size(); ++i) {
    double d0 = 0, d1 = 0;
    int a = nearest(mesh, candidates, out[i].anchors[0], -1, &d0);
    // Both ends on one vertex would make a muscle of zero length: the second end takes the nearest
    // other vertex (this happens only on meshes far coarser than the muscle).
    int b = nearest(mesh, candidates, out[i].anchors[1], a, &d1);
    out[i].vertices = {a, b};
    if (snap_distance) (*snap_distance)[i] = {d0, d1};
  }
  return out;
}

}  // namespace softgait
