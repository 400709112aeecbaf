#include "softgait/muscle.h"

#include <algorithm>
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
    out[i].strength_scale = {1.0, 1.0, 1.0};  // a calibration belongs to the mesh it was computed on
    if (snap_distance) (*snap_distance)[i] = {d0, d1};
  }
  return out;
}

double strength_scale_at(const std::array<double, 3>& y, double nu) {
  const auto& x = kCalibrationPoissonRatios;
  nu = std::clamp(nu, x.front(), x.back());
  double out = 0;
  for (int i = 0; i < 3; ++i) {
    double l = 1;
    for (int j = 0; j < 3; ++j)
      if (j != i) l *= (nu - x[j]) / (x[i] - x[j]);
    out += l * y[i];
  }
  // Calibrated scales are smooth in nu and the quadratic stays near them (within 3% on the shipped
  // robot); one that would turn a muscle's pull into a push falls back to the smallest of the three.
  return out > 0 ? out : *std::min_element(y.begin(), y.end());
}

std::vector<double> lumped_volumes(const TetMesh& mesh) {
  std::vector<double> out(mesh.vertices.size(), 0.0);
  for (const auto& t : mesh.tets) {
    const double v = tet_volume6(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], mesh.vertices[t[3]]) / 6.0;
    for (int a = 0; a < 4; ++a) out[t[a]] += v / 4.0;
  }
  return out;
}

std::array<MuscleEnd, 2> muscle_ends(const std::vector<Vec3>& rest, const std::vector<double>& node_mass,
                                     const Muscle& m, double radius) {
  std::array<MuscleEnd, 2> ends;
  const int nv = static_cast<int>(rest.size());
  for (int e = 0; e < 2; ++e) {
    double total = 0;
    for (int i = 0; i < nv; ++i) {
      const double d_own = norm(rest[i] - m.anchors[e]);
      const double d_other = norm(rest[i] - m.anchors[1 - e]);
      const bool own_vertex = i == m.vertices[e];
      const bool other_vertex = i == m.vertices[1 - e];
      const bool nearer = e == 0 ? d_own <= d_other : d_own < d_other;  // ties go to end 0
      if (own_vertex || (!other_vertex && d_own <= radius && nearer)) {
        ends[e].nodes.push_back(i);
        total += node_mass[i];
      }
    }
    for (int i : ends[e].nodes) ends[e].weights.push_back(node_mass[i] / total);
  }
  return ends;
}

Vec3 end_centroid(const MuscleEnd& end, const std::vector<Vec3>& x) {
  Vec3 c{};
  for (size_t j = 0; j < end.nodes.size(); ++j) c += x[end.nodes[j]] * end.weights[j];
  return c;
}

}  // namespace softgait
