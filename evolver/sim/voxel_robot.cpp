#include "softgait/evolve/voxel_robot.h"

#include <array>
#include <cmath>
#include <map>
#include <string>
#include <tuple>

#include "softgait/error.h"

namespace softgait::evolve {

TetMesh voxel_tet_mesh(const std::vector<Box3>& boxes, Vec3 origin, double cell) {
  if (!(cell > 0) || !std::isfinite(cell)) throw Error("voxel_tet_mesh: cell must be a positive number");
  Box3 all = boxes.empty() ? Box3{} : boxes[0];
  for (const Box3& b : boxes)
    for (int d = 0; d < 3; ++d) {
      all.lo[d] = std::min(all.lo[d], b.lo[d]);
      all.hi[d] = std::max(all.hi[d], b.hi[d]);
    }
  std::array<long, 3> lo{}, hi{};
  for (int d = 0; d < 3; ++d) {
    lo[d] = static_cast<long>(std::floor((all.lo[d] - origin[d]) / cell)) - 1;
    hi[d] = static_cast<long>(std::ceil((all.hi[d] - origin[d]) / cell)) + 1;
  }
  auto inside = [&](Vec3 p) {
    for (const Box3& b : boxes)
      if (p.x > b.lo.x && p.x < b.hi.x && p.y > b.lo.y && p.y < b.hi.y && p.z > b.lo.z && p.z < b.hi.z) return true;
    return false;
  };
  TetMesh mesh;
  std::map<std::tuple<long, long, long>, int> index;
  auto vertex = [&](long i, long j, long k) {
    const auto key = std::make_tuple(i, j, k);
    const auto it = index.find(key);
    if (it != index.end()) return it->second;
    const int id = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(origin + Vec3{double(i), double(j), double(k)} * cell);
    index.emplace(key, id);
    return id;
  };
  // The six axis orders of the paths from corner 000 to corner 111.
  static const int kOrders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (long i = lo[0]; i < hi[0]; ++i)
    for (long j = lo[1]; j < hi[1]; ++j)
      for (long k = lo[2]; k < hi[2]; ++k) {
        const Vec3 centre = origin + Vec3{i + 0.5, j + 0.5, k + 0.5} * cell;
        if (!inside(centre)) continue;
        for (const auto& order : kOrders) {
          std::array<long, 3> c{i, j, k};
          std::array<int, 4> tet{};
          tet[0] = vertex(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[order[s]];
            tet[s + 1] = vertex(c[0], c[1], c[2]);
          }
          const auto& v = mesh.vertices;
          if (tet_volume6(v[tet[0]], v[tet[1]], v[tet[2]], v[tet[3]]) < 0) std::swap(tet[2], tet[3]);
          mesh.tets.push_back(tet);
        }
      }
  if (mesh.tets.empty()) throw Error("voxel_tet_mesh: no grid cube lies inside the boxes");
  return mesh;
}

VoxelRobot voxel_quadruped(int divisions) {
  if (divisions < 1 || divisions > 16) throw Error("voxel_quadruped: divisions must be in 1..16, got " + std::to_string(divisions));
  const double u = 0.25;
  std::vector<Box3> boxes{{{-0.5, 0.25, -0.375}, {0.5, 0.5, 0.375}}};
  const double leg_x[2] = {0.25, -0.5};       // front, hind: the leg's low x
  const double leg_z[2] = {0.125, -0.375};    // left (+z), right: the leg's low z
  for (double x : leg_x)
    for (double z : leg_z) boxes.push_back({{x, 0.0, z}, {x + u, u, z + u}});
  VoxelRobot robot;
  robot.mesh = voxel_tet_mesh(boxes, {-0.5, 0.0, -0.375}, u / divisions);

  auto nearest = [&](Vec3 p) {
    int best = 0;
    double best_d = 1e300;
    for (size_t i = 0; i < robot.mesh.vertices.size(); ++i) {
      // Ties (coarse grids) go to the vertex nearer the mirror plane z = 0, keeping left and right
      // muscles mirror images.
      const double d = norm(robot.mesh.vertices[i] - p);
      const bool tie = std::abs(d - best_d) < 1e-12;
      if ((!tie && d < best_d) || (tie && std::abs(robot.mesh.vertices[i].z) < std::abs(robot.mesh.vertices[best].z))) {
        best_d = d;
        best = static_cast<int>(i);
      }
    }
    return best;
  };
  const char* fh[2] = {"f", "h"};
  const char* lr[2] = {"l", "r"};
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) {
      const double zc = leg_z[b] + 0.5 * u;
      const double faces[2] = {leg_x[a] + u, leg_x[a]};
      const char* names[2] = {"_front", "_back"};
      for (int f = 0; f < 2; ++f) {
        Muscle m;
        m.name = std::string(fh[a]) + lr[b] + names[f];
        m.anchors = {Vec3{faces[f], 0.0, zc}, Vec3{faces[f], 0.5, zc}};
        m.vertices = {nearest(m.anchors[0]), nearest(m.anchors[1])};
        robot.muscles.push_back(m);
      }
    }
  return robot;
}

std::vector<MuscleWave> quadruped_travelling_wave(double period) {
  if (!(period > 0)) throw Error("quadruped_travelling_wave: period must be positive");
  // Muscle order: fl, fr, hl, hr legs, each front then back. Leg firing order hr, hl, fr, fl.
  const double leg_slot[4] = {3, 2, 1, 0};  // fl, fr, hl, hr
  std::vector<MuscleWave> waves;
  for (int leg = 0; leg < 4; ++leg)
    for (int f = 0; f < 2; ++f) waves.push_back({period, 0.5, period * (0.25 * leg_slot[leg] + 0.5 * f)});
  return waves;
}

}  // namespace softgait::evolve
