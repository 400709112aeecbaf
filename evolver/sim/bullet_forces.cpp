#include "bullet_forces.h"

#include <cmath>

namespace softgait::evolve::detail {
namespace {

struct V3 {
  double x, y, z;
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot3(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 cross3(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline V3 from_bt(const btVector3& v) { return {v.getX(), v.getY(), v.getZ()}; }
inline void add_to(btVector3& out, double s, V3 v) {
  out.setValue(out.getX() + s * v.x, out.getY() + s * v.y, out.getZ() + s * v.z);
}

// Columns of F = Ds Dm^-1, where Ds has columns e[0..2] and B = Dm^-1 is row-major.
inline void deformation_columns(const V3 e[3], const std::array<double, 9>& B, V3 f[3]) {
  for (int j = 0; j < 3; ++j) f[j] = B[j] * e[0] + B[3 + j] * e[1] + B[6 + j] * e[2];
}
// Rest shape-function gradients g[1..3] = rows of Dm^-1, g[0] = -(g1+g2+g3).
inline void rest_gradients(const std::array<double, 9>& B, V3 g[4]) {
  for (int a = 0; a < 3; ++a) g[a + 1] = {B[3 * a], B[3 * a + 1], B[3 * a + 2]};
  g[0] = -1.0 * (g[1] + g[2] + g[3]);
}
// P g for P given by its columns p[0..2].
inline V3 apply_columns(const V3 p[3], V3 g) { return g.x * p[0] + g.y * p[1] + g.z * p[2]; }

}  // namespace

NeoHookeanForce::NeoHookeanForce(const SoftBodyModel& model, double mu, double lambda, double damping)
    : m_model(model),
      m_mu(mu),
      m_lambda(lambda),
      m_mu_damp(damping * mu),
      m_lambda_damp(damping * lambda),
      m_damp(model.adjacency().size()) {}

void NeoHookeanForce::add_elastic(double scale, TVStack& force) const {
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol = m_model.tet_rest_volumes();
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 x0 = from_bt(psb->m_nodes[tet[0]].m_x);
    const V3 e[3] = {from_bt(psb->m_nodes[tet[1]].m_x) - x0, from_bt(psb->m_nodes[tet[2]].m_x) - x0,
                     from_bt(psb->m_nodes[tet[3]].m_x) - x0};
    V3 f[3];
    deformation_columns(e, inv[t], f);
    const V3 c[3] = {cross3(f[1], f[2]), cross3(f[2], f[0]), cross3(f[0], f[1])};  // cofactor columns
    const double J = dot3(f[0], c[0]);
    const double ic = dot3(f[0], f[0]) + dot3(f[1], f[1]) + dot3(f[2], f[2]);
    const double c1 = m_mu * (1.0 - 1.0 / (ic + 1.0));
    const double c2 = m_lambda * (J - 1.0) - 0.75 * m_mu;
    const V3 p[3] = {c1 * f[0] + c2 * c[0], c1 * f[1] + c2 * c[1], c1 * f[2] + c2 * c[2]};
    V3 g[4];
    rest_gradients(inv[t], g);
    const double s = -scale * vol[t];
    for (int a = 0; a < 4; ++a) add_to(force[tet[a]], s, apply_columns(p, g[a]));
  }
}

void NeoHookeanForce::addScaledExplicitForce(btScalar scale, TVStack& force) { add_elastic(scale, force); }

void NeoHookeanForce::addScaledForces(btScalar scale, TVStack& force) {
  addScaledDampingForce(scale, force);
  add_elastic(scale, force);
}

double NeoHookeanForce::totalElasticEnergy(btScalar) {
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  double energy = 0;
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 x0 = from_bt(psb->m_nodes[tet[0]].m_x);
    const V3 e[3] = {from_bt(psb->m_nodes[tet[1]].m_x) - x0, from_bt(psb->m_nodes[tet[2]].m_x) - x0,
                     from_bt(psb->m_nodes[tet[3]].m_x) - x0};
    V3 f[3];
    deformation_columns(e, m_model.tet_rest_inverse()[t], f);
    const double J = dot3(f[0], cross3(f[1], f[2]));
    const double ic = dot3(f[0], f[0]) + dot3(f[1], f[1]) + dot3(f[2], f[2]);
    const double a = J - 1.0 - 0.75 * m_mu / m_lambda;
    energy += m_model.tet_rest_volumes()[t] *
              (0.5 * m_mu * (ic - 3.0) + 0.5 * m_lambda * a * a - 0.5 * m_mu * std::log(ic + 1.0));
  }
  return energy;
}

void NeoHookeanForce::addScaledElasticForceDifferential(btScalar scale, const TVStack& dx, TVStack& df) {
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 x0 = from_bt(psb->m_nodes[tet[0]].m_x);
    const V3 e[3] = {from_bt(psb->m_nodes[tet[1]].m_x) - x0, from_bt(psb->m_nodes[tet[2]].m_x) - x0,
                     from_bt(psb->m_nodes[tet[3]].m_x) - x0};
    const V3 d0 = from_bt(dx[tet[0]]);
    const V3 de[3] = {from_bt(dx[tet[1]]) - d0, from_bt(dx[tet[2]]) - d0, from_bt(dx[tet[3]]) - d0};
    V3 f[3], dfm[3];
    deformation_columns(e, inv[t], f);
    deformation_columns(de, inv[t], dfm);
    const V3 c[3] = {cross3(f[1], f[2]), cross3(f[2], f[0]), cross3(f[0], f[1])};
    const V3 dc[3] = {cross3(dfm[1], f[2]) + cross3(f[1], dfm[2]), cross3(dfm[2], f[0]) + cross3(f[2], dfm[0]),
                      cross3(dfm[0], f[1]) + cross3(f[0], dfm[1])};
    const double J = dot3(f[0], c[0]);
    const double ic = dot3(f[0], f[0]) + dot3(f[1], f[1]) + dot3(f[2], f[2]);
    const double fdf = dot3(f[0], dfm[0]) + dot3(f[1], dfm[1]) + dot3(f[2], dfm[2]);
    const double cdf = dot3(c[0], dfm[0]) + dot3(c[1], dfm[1]) + dot3(c[2], dfm[2]);
    const double k1 = m_mu * (1.0 - 1.0 / (ic + 1.0));
    const double k2 = 2.0 * m_mu * fdf / ((ic + 1.0) * (ic + 1.0));
    const double k3 = m_lambda * cdf;
    const double k4 = m_lambda * (J - 1.0) - 0.75 * m_mu;
    V3 dp[3];
    for (int j = 0; j < 3; ++j) dp[j] = k1 * dfm[j] + k2 * f[j] + k3 * c[j] + k4 * dc[j];
    V3 g[4];
    rest_gradients(inv[t], g);
    const double s = -scale * m_model.tet_rest_volumes()[t];
    for (int a = 0; a < 4; ++a) add_to(df[tet[a]], s, apply_columns(dp, g[a]));
  }
}

void NeoHookeanForce::reinitialize(bool) {
  if (m_softBodies.size() > 0) assemble_damping();
}

void NeoHookeanForce::assemble_damping() {
  for (auto& b : m_damp) b.fill(0.0);
  if (m_mu_damp == 0 && m_lambda_damp == 0) return;
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol0 = m_model.tet_rest_volumes();
  const auto& slots = m_model.tet_blocks();
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 x0 = from_bt(psb->m_nodes[tet[0]].m_x);
    const V3 e1 = from_bt(psb->m_nodes[tet[1]].m_x) - x0, e2 = from_bt(psb->m_nodes[tet[2]].m_x) - x0,
             e3 = from_bt(psb->m_nodes[tet[3]].m_x) - x0;
    const V3 r1 = cross3(e2, e3), r2 = cross3(e3, e1), r3 = cross3(e1, e2);
    const double det = dot3(e1, r1);
    V3 g[4];
    double v;
    if (det > 0.05 * 6.0 * vol0[t]) {
      // Current-frame gradients: rows of Ds^-1.
      g[1] = (1.0 / det) * r1;
      g[2] = (1.0 / det) * r2;
      g[3] = (1.0 / det) * r3;
      g[0] = -1.0 * (g[1] + g[2] + g[3]);
      v = det / 6.0;
    } else {
      // A nearly flat or inverted tet has no usable current frame: damp it on its rest shape
      // (bounded, still positive semi-definite).
      rest_gradients(inv[t], g);
      v = vol0[t];
    }
    // K_ab = v [mu_d (g_a . g_b) I + mu_d g_b g_a^T + lambda_d g_a g_b^T]; K_ba = K_ab^T.
    double ga[4][3];
    for (int a = 0; a < 4; ++a) {
      ga[a][0] = g[a].x;
      ga[a][1] = g[a].y;
      ga[a][2] = g[a].z;
    }
    const double md = v * m_mu_damp, ld = v * m_lambda_damp;
    for (int a = 0; a < 4; ++a)
      for (int b = a; b < 4; ++b) {
        const double gg = md * (ga[a][0] * ga[b][0] + ga[a][1] * ga[b][1] + ga[a][2] * ga[b][2]);
        double k[9];
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) k[3 * i + j] = md * ga[b][i] * ga[a][j] + ld * ga[a][i] * ga[b][j];
        k[0] += gg;
        k[4] += gg;
        k[8] += gg;
        auto& ab = m_damp[slots[t][4 * a + b]];
        for (int q = 0; q < 9; ++q) ab[q] += k[q];
        if (b != a) {
          auto& ba = m_damp[slots[t][4 * b + a]];
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) ba[3 * i + j] += k[3 * j + i];
        }
      }
  }
}

void NeoHookeanForce::addScaledDampingForce(btScalar scale, TVStack& force) {
  const btSoftBody* psb = m_softBodies[0];
  TVStack v;
  v.resize(psb->m_nodes.size());
  for (int i = 0; i < psb->m_nodes.size(); ++i) v[i] = psb->m_nodes[i].m_v;
  addScaledDampingForceDifferential(scale, v, force);
}

void NeoHookeanForce::addScaledDampingForceDifferential(btScalar scale, const TVStack& dv, TVStack& df) {
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  const int n = m_model.vertex_count();
  for (int i = 0; i < n; ++i) {
    double sx = 0, sy = 0, sz = 0;
    for (int k = off[i]; k < off[i + 1]; ++k) {
      const auto& b = m_damp[k];
      const btVector3& x = dv[adj[k]];
      sx += b[0] * x.getX() + b[1] * x.getY() + b[2] * x.getZ();
      sy += b[3] * x.getX() + b[4] * x.getY() + b[5] * x.getZ();
      sz += b[6] * x.getX() + b[7] * x.getY() + b[8] * x.getZ();
    }
    df[i].setValue(df[i].getX() - scale * sx, df[i].getY() - scale * sy, df[i].getZ() - scale * sz);
  }
}

void NeoHookeanForce::buildDampingForceDifferentialDiagonal(btScalar scale, TVStack& diagA) {
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  for (int i = 0; i < m_model.vertex_count(); ++i)
    for (int k = off[i]; k < off[i + 1]; ++k)
      if (adj[k] == i) {
        const auto& b = m_damp[k];
        diagA[i].setValue(diagA[i].getX() - scale * b[0], diagA[i].getY() - scale * b[4], diagA[i].getZ() - scale * b[8]);
      }
}

MuscleForce::MuscleForce(const SoftBodyModel& model, double force, double poisson_ratio)
    : m_model(model), m_active(model.muscles().size(), 0) {
  for (const MuscleNodes& m : model.muscles()) m_force.push_back(force * strength_scale_at(m.strength_scale, poisson_ratio));
}

void MuscleForce::add(double scale, TVStack& force) const {
  const btSoftBody* psb = m_softBodies[0];
  const auto& muscles = m_model.muscles();
  for (size_t k = 0; k < muscles.size(); ++k) {
    if (!m_active[k]) continue;
    V3 centre[2];
    for (int e = 0; e < 2; ++e) {
      const MuscleEnd& end = muscles[k].ends[e];
      centre[e] = {0, 0, 0};
      for (size_t j = 0; j < end.nodes.size(); ++j)
        centre[e] = centre[e] + end.weights[j] * from_bt(psb->m_nodes[end.nodes[j]].m_x);
    }
    const V3 d = centre[1] - centre[0];
    const double len = std::sqrt(dot3(d, d));
    if (!(len > 0)) continue;
    const V3 u = (1.0 / len) * d;  // from end 0 towards end 1
    for (int e = 0; e < 2; ++e) {
      const MuscleEnd& end = muscles[k].ends[e];
      const double sign = e == 0 ? 1.0 : -1.0;
      for (size_t j = 0; j < end.nodes.size(); ++j) add_to(force[end.nodes[j]], sign * scale * m_force[k] * end.weights[j], u);
    }
  }
}

AxisLockForce::AxisLockForce(const SoftBodyModel& model, double z0, double rate)
    : m_model(model), m_z0(z0), m_rate(rate) {}

void AxisLockForce::add(double scale, TVStack& force) const {
  const btSoftBody* psb = m_softBodies[0];
  const auto& mass = m_model.node_masses();
  const int n = m_model.vertex_count();
  V3 com{0, 0, 0}, vel{0, 0, 0};
  for (int i = 0; i < n; ++i) {
    com = com + mass[i] * from_bt(psb->m_nodes[i].m_x);
    vel = vel + mass[i] * from_bt(psb->m_nodes[i].m_v);
  }
  com = (1.0 / m_model.total_mass()) * com;
  vel = (1.0 / m_model.total_mass()) * vel;
  double ly = 0, iyy = 0;
  for (int i = 0; i < n; ++i) {
    const V3 r = from_bt(psb->m_nodes[i].m_x) - com;
    const V3 v = from_bt(psb->m_nodes[i].m_v) - vel;
    ly += mass[i] * (r.z * v.x - r.x * v.z);
    iyy += mass[i] * (r.x * r.x + r.z * r.z);
  }
  const double omega = iyy > 0 ? ly / iyy : 0.0;
  const double az = -(m_rate * m_rate * (com.z - m_z0) + 2.0 * m_rate * vel.z);
  for (int i = 0; i < n; ++i) {
    const V3 r = from_bt(psb->m_nodes[i].m_x) - com;
    const V3 yaw{r.z, 0, -r.x};  // e_y x r
    add_to(force[i], scale * mass[i], V3{0, 0, az} + (-2.0 * m_rate * omega) * yaw);
  }
}

}  // namespace softgait::evolve::detail
