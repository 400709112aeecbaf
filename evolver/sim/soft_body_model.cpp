#include "softgait/evolve/soft_body_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "softgait/error.h"

namespace softgait::evolve {
namespace {

// Inverse of the 3x3 matrix whose columns are c1, c2, c3, row-major; false when singular.
bool invert_columns(Vec3 c1, Vec3 c2, Vec3 c3, std::array<double, 9>& out) {
  // Rows of the inverse are the cross products of column pairs over the determinant.
  const Vec3 r0 = cross(c2, c3), r1 = cross(c3, c1), r2 = cross(c1, c2);
  const double det = dot(c1, r0);
  if (!(std::abs(det) > 0) || !std::isfinite(det)) return false;
  const Vec3 rows[3] = {r0 / det, r1 / det, r2 / det};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out[3 * i + j] = rows[i][j];
  return true;
}

std::string where(const std::string& what, long index) { return what + " " + std::to_string(index); }

}  // namespace

SoftBodyModel::SoftBodyModel(const TetMesh& mesh, const std::vector<Muscle>& muscles, const ModelSettings& settings)
    : m_settings(settings), m_rest(mesh.vertices), m_tets(mesh.tets) {
  if (!(settings.mass_density > 0) || !std::isfinite(settings.mass_density))
    throw Error("soft body model: mass_density must be a positive number, got " + std::to_string(settings.mass_density));
  if (!(settings.muscle_radius > 0) || !std::isfinite(settings.muscle_radius))
    throw Error("soft body model: muscle_radius must be a positive number, got " + std::to_string(settings.muscle_radius));
  const int nv = vertex_count();
  const int nt = tet_count();
  if (nv < 4 || nt < 1)
    throw Error("soft body model: mesh needs at least 4 vertices and 1 tet, got " + std::to_string(nv) +
                " vertices and " + std::to_string(nt) + " tets");
  for (int i = 0; i < nv; ++i)
    if (!is_finite(m_rest[i])) throw Error("soft body model: " + where("vertex", i) + " is not finite");

  measure_tets();
  build_adjacency();
  place_muscles(muscles);
}

void SoftBodyModel::measure_tets() {
  const int nv = vertex_count();
  const int nt = tet_count();
  m_mass.assign(nv, 0.0);
  m_tet_volume.resize(nt);
  m_dm_inverse.resize(nt);
  m_min_altitude = std::numeric_limits<double>::infinity();
  for (int t = 0; t < nt; ++t) {
    const auto& tet = m_tets[t];
    for (int a = 0; a < 4; ++a) {
      if (tet[a] < 0 || tet[a] >= nv)
        throw Error("soft body model: " + where("tet", t) + ": vertex " + std::to_string(tet[a]) +
                    " out of range (mesh has " + std::to_string(nv) + " vertices)");
      for (int b = 0; b < a; ++b)
        if (tet[a] == tet[b]) throw Error("soft body model: " + where("tet", t) + " repeats vertex " + std::to_string(tet[a]));
    }
    const Vec3 x0 = m_rest[tet[0]], x1 = m_rest[tet[1]], x2 = m_rest[tet[2]], x3 = m_rest[tet[3]];
    const double v6 = tet_volume6(x0, x1, x2, x3);
    if (!(v6 > 0))
      throw Error("soft body model: " + where("tet", t) + " has non-positive volume " + std::to_string(v6 / 6) +
                  " (tets must be positively oriented)");
    if (!invert_columns(x1 - x0, x2 - x0, x3 - x0, m_dm_inverse[t]))
      throw Error("soft body model: " + where("tet", t) + " is degenerate");
    const double vol = v6 / 6.0;
    m_tet_volume[t] = vol;
    m_rest_volume += vol;
    for (int a = 0; a < 4; ++a) m_mass[tet[a]] += m_settings.mass_density * vol / 4.0;
    // Altitude over each face: 3 V / face area.
    const Vec3 p[4] = {x0, x1, x2, x3};
    for (int a = 0; a < 4; ++a) {
      const Vec3 f0 = p[(a + 1) % 4], f1 = p[(a + 2) % 4], f2 = p[(a + 3) % 4];
      const double area = 0.5 * norm(cross(f1 - f0, f2 - f0));
      m_min_altitude = std::min(m_min_altitude, 3.0 * vol / area);
    }
  }
  for (int i = 0; i < nv; ++i)
    if (!(m_mass[i] > 0)) throw Error("soft body model: " + where("vertex", i) + " belongs to no tet");

  Vec3 com{};
  for (int i = 0; i < nv; ++i) {
    m_total_mass += m_mass[i];
    com += m_rest[i] * m_mass[i];
  }
  m_rest_com = com / m_total_mass;
  m_rest_box = bounding_box(m_rest);

}

void SoftBodyModel::build_adjacency() {
  const int nv = vertex_count();
  const int nt = tet_count();
  // Node adjacency and per-tet block slots.
  std::vector<std::vector<int>> nbr(nv);
  for (int i = 0; i < nv; ++i) nbr[i].push_back(i);
  for (const auto& tet : m_tets)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b) nbr[tet[a]].push_back(tet[b]);
  m_adj_offsets.assign(nv + 1, 0);
  for (int i = 0; i < nv; ++i) {
    std::sort(nbr[i].begin(), nbr[i].end());
    nbr[i].erase(std::unique(nbr[i].begin(), nbr[i].end()), nbr[i].end());
    m_adj_offsets[i + 1] = m_adj_offsets[i] + static_cast<int>(nbr[i].size());
  }
  m_adj.reserve(m_adj_offsets[nv]);
  for (int i = 0; i < nv; ++i) m_adj.insert(m_adj.end(), nbr[i].begin(), nbr[i].end());
  // One connected piece: Bullet builds its node tree by merging neighbours and never finishes
  // when some nodes have none in common (and a split body is not one robot anyway).
  {
    std::vector<char> seen(nv, 0);
    std::vector<int> stack{0};
    seen[0] = 1;
    int reached = 1;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      for (int k = m_adj_offsets[i]; k < m_adj_offsets[i + 1]; ++k)
        if (!seen[m_adj[k]]) {
          seen[m_adj[k]] = 1;
          ++reached;
          stack.push_back(m_adj[k]);
        }
    }
    if (reached != nv)
      throw Error("soft body model: mesh is not connected (" + std::to_string(nv - reached) + " of " +
                  std::to_string(nv) + " vertices are not reachable from vertex 0 through tets)");
  }
  m_tet_blocks.resize(nt);
  for (int t = 0; t < nt; ++t)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        const int i = m_tets[t][a], j = m_tets[t][b];
        const auto first = m_adj.begin() + m_adj_offsets[i], last = m_adj.begin() + m_adj_offsets[i + 1];
        m_tet_blocks[t][4 * a + b] = static_cast<int>(std::lower_bound(first, last, j) - m_adj.begin());
      }

}

void SoftBodyModel::place_muscles(const std::vector<Muscle>& muscles) {
  const int nv = vertex_count();
  // Muscle ends: nodes within the radius of each anchor; a node near both ends goes to the nearer
  // one (its own vertex always stays with its end), weights proportional to mass.
  const double r = m_settings.muscle_radius;
  m_muscles.reserve(muscles.size());
  for (size_t k = 0; k < muscles.size(); ++k) {
    const Muscle& m = muscles[k];
    const std::string name = "muscle \"" + m.name + "\"";
    for (int e = 0; e < 2; ++e) {
      const int v = m.vertices[e];
      if (v < 0 || v >= nv)
        throw Error("soft body model: " + name + ": vertex " + std::to_string(v) + " out of range (mesh has " +
                    std::to_string(nv) + " vertices)");
      if (!is_finite(m.anchors[e])) throw Error("soft body model: " + name + ": anchor is not finite");
      const double d = norm(m_rest[v] - m.anchors[e]);
      if (d > r)
        throw Error("soft body model: " + name + ": vertex " + std::to_string(v) + " is " + std::to_string(d) +
                    " m from its anchor, expected within muscle_radius " + std::to_string(r) + " m");
    }
    if (m.vertices[0] == m.vertices[1]) throw Error("soft body model: " + name + ": both ends are vertex " + std::to_string(m.vertices[0]));
    for (double scale : m.strength_scale)
      if (!(scale > 0) || !std::isfinite(scale))
        throw Error("soft body model: " + name + ": strength scale " + std::to_string(scale) + " (expected a positive number)");
    MuscleNodes out;
    out.name = m.name;
    out.ends = muscle_ends(m_rest, m_mass, m, r);
    out.strength_scale = m.strength_scale;
    const Vec3 centre[2] = {end_centroid(out.ends[0], m_rest), end_centroid(out.ends[1], m_rest)};
    out.rest_length = norm(centre[1] - centre[0]);
    if (!(out.rest_length > 0)) throw Error("soft body model: " + name + ": its two ends have the same centre");
    m_muscles.push_back(std::move(out));
  }
}

}  // namespace softgait::evolve
