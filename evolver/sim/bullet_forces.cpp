#include "bullet_forces.h"

#include "simd.h"
#include "softgait/neo_hookean.h"

#include <algorithm>
#include <cmath>

namespace softgait::evolve::detail {
namespace {

using V3 = Vec3Of<double>;
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot3(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 from_bt(const btVector3& v) { return {v.getX(), v.getY(), v.getZ()}; }
inline void add_to(btVector3& out, double s, V3 v) {
  out.setValue(out.getX() + s * v.x, out.getY() + s * v.y, out.getZ() + s * v.z);
}

// Columns of F = Ds Dm^-1, where Ds has columns e[0..2] and B = Dm^-1 is row-major.
inline void deformation_columns(const V3 e[3], const std::array<double, 9>& B, V3 f[3]) {
  for (int j = 0; j < 3; ++j) f[j] = B[j] * e[0] + B[3 + j] * e[1] + B[6 + j] * e[2];
}
// Columns of tet `tet`'s deformation gradient at the soft body's current node positions.
inline void current_deformation(const btSoftBody* psb, const std::array<int, 4>& tet, const std::array<double, 9>& B,
                                V3 f[3]) {
  const V3 x0 = from_bt(psb->m_nodes[tet[0]].m_x);
  const V3 e[3] = {from_bt(psb->m_nodes[tet[1]].m_x) - x0, from_bt(psb->m_nodes[tet[2]].m_x) - x0,
                   from_bt(psb->m_nodes[tet[3]].m_x) - x0};
  deformation_columns(e, B, f);
}
// Rest shape-function gradients g[1..3] = rows of Dm^-1, g[0] = -(g1+g2+g3).
inline void rest_gradients(const std::array<double, 9>& B, V3 g[4]) {
  for (int a = 0; a < 3; ++a) g[a + 1] = {B[3 * a], B[3 * a + 1], B[3 * a + 2]};
  g[0] = -1.0 * (g[1] + g[2] + g[3]);
}
// P g for P given by its columns p[0..2].
inline V3 apply_columns(const V3 p[3], V3 g) { return g.x * p[0] + g.y * p[1] + g.z * p[2]; }

inline void load_columns(const std::array<double, 9>& a, V3 c[3]) {
  for (int j = 0; j < 3; ++j) c[j] = {a[3 * j], a[3 * j + 1], a[3 * j + 2]};
}
inline void store_columns(const V3 c[3], std::array<double, 9>& a) {
  for (int j = 0; j < 3; ++j) a[3 * j] = c[j].x, a[3 * j + 1] = c[j].y, a[3 * j + 2] = c[j].z;
}

// The damping blocks of one tet, written once for a scalar (double) and for four tets in the lanes
// of an AVX vector (v4d): the same operations in the same order, so every lane rounds as the
// scalar code does (this file is compiled with -ffp-contract=off, evolver/CMakeLists.txt).
//   x: the tet's node positions; rest: Dm^-1 row-major; vol0: rest volume; out k[p][9]: pair p of
//   (0,0) (0,1) .. (3,3), K_ab = v [mu_d (g_a . g_b) I + mu_d g_b g_a^T + lambda_d g_a g_b^T].
template <class T>
using P3 = Vec3Of<T>;

template <class T>
__attribute__((always_inline)) inline P3<T> sub(P3<T> a, P3<T> b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class T>
__attribute__((always_inline)) inline P3<T> cross(P3<T> a, P3<T> b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T, class M>
__attribute__((always_inline)) inline T pick(M m, T a, T b) {
  return m ? a : b;  // per lane for vectors
}

// The frame a tet is damped in: its shape-function gradients g[4][3] and volume v, current where
// the tet has a usable current frame; a nearly flat or inverted tet is damped on its rest shape
// (bounded, still positive semi-definite).
template <class T>
__attribute__((always_inline)) inline void tet_damping_frame(const P3<T> x[4], const T rest[9], T vol0, T g[4][3], T& v) {
  const P3<T> e1 = sub(x[1], x[0]), e2 = sub(x[2], x[0]), e3 = sub(x[3], x[0]);
  const P3<T> r1 = cross(e2, e3), r2 = cross(e3, e1), r3 = cross(e1, e2);
  const T det = e1.x * r1.x + e1.y * r1.y + e1.z * r1.z;
  const auto current = det > 0.05 * 6.0 * vol0;
  const T inv_det = 1.0 / det;
  const P3<T> rc[3] = {r1, r2, r3};
  for (int a = 0; a < 3; ++a) {
    g[a + 1][0] = pick(current, inv_det * rc[a].x, rest[3 * a]);
    g[a + 1][1] = pick(current, inv_det * rc[a].y, rest[3 * a + 1]);
    g[a + 1][2] = pick(current, inv_det * rc[a].z, rest[3 * a + 2]);
  }
  for (int c = 0; c < 3; ++c) g[0][c] = -1.0 * ((g[1][c] + g[2][c]) + g[3][c]);
  v = pick(current, det / 6.0, vol0);
}

template <class T>
__attribute__((always_inline)) inline void tet_pair_blocks(const T g[4][3], T v, double mu_d, double lambda_d, T k[10][9]) {
  const T md = v * mu_d, ld = v * lambda_d;
  for (int a = 0, p = 0; a < 4; ++a)
    for (int b = a; b < 4; ++b, ++p) {
      const T gg = md * (g[a][0] * g[b][0] + g[a][1] * g[b][1] + g[a][2] * g[b][2]);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) k[p][3 * i + j] = md * g[b][i] * g[a][j] + ld * g[a][i] * g[b][j];
      k[p][0] = k[p][0] + gg;
      k[p][4] = k[p][4] + gg;
      k[p][8] = k[p][8] + gg;
    }
}

template <class T>
__attribute__((always_inline)) inline void tet_damping_blocks(const P3<T> x[4], const T rest[9], T vol0, double mu_d,
                                                              double lambda_d, T k[10][9]) {
  T g[4][3], v;
  tet_damping_frame(x, rest, vol0, g, v);
  tet_pair_blocks(g, v, mu_d, lambda_d, k);
}

// The elastic forces on one tet's nodes (out f[a], already scaled by -scale * rest volume), written
// once for a scalar and for four tets in AVX lanes, like tet_damping_blocks.
template <class T>
__attribute__((always_inline)) inline void tet_elastic_forces(const P3<T> x[4], const T rest[9], T vol0,
                                                              const NeoHookeanTerm& term, double scale, T f_out[4][3]) {
  const P3<T> e[3] = {sub(x[1], x[0]), sub(x[2], x[0]), sub(x[3], x[0])};
  P3<T> f[3];  // columns of F = Ds Dm^-1
  for (int j = 0; j < 3; ++j)
    f[j] = {(rest[j] * e[0].x + rest[3 + j] * e[1].x) + rest[6 + j] * e[2].x,
            (rest[j] * e[0].y + rest[3 + j] * e[1].y) + rest[6 + j] * e[2].y,
            (rest[j] * e[0].z + rest[3 + j] * e[1].z) + rest[6 + j] * e[2].z};
  P3<T> p[3];
  neo_hookean_stress(term, f, p);
  T g[4][3];
  for (int a = 0; a < 3; ++a)
    for (int q = 0; q < 3; ++q) g[a + 1][q] = rest[3 * a + q];
  for (int q = 0; q < 3; ++q) g[0][q] = -1.0 * ((g[1][q] + g[2][q]) + g[3][q]);
  const T sc = -scale * vol0;
  for (int a = 0; a < 4; ++a) {
    // P g_a = (g_x p_0 + g_y p_1) + g_z p_2, then scaled
    f_out[a][0] = sc * ((g[a][0] * p[0].x + g[a][1] * p[1].x) + g[a][2] * p[2].x);
    f_out[a][1] = sc * ((g[a][0] * p[0].y + g[a][1] * p[1].y) + g[a][2] * p[2].y);
    f_out[a][2] = sc * ((g[a][0] * p[0].z + g[a][1] * p[1].z) + g[a][2] * p[2].z);
  }
}

// Adds one tet's pair blocks (k(p, q): entry q of pair p) to the damping matrix, each pair once, in
// the block whose row node has the lower index (NeoHookeanForce's constructor).
template <class K>
__attribute__((always_inline)) inline void add_pairs(const DampingPairSlots& slots, K k, PaddedBlock* damp) {
  for (int p = 0; p < 10; ++p) {
    const int slot = slots.slot[p];
    double* out = damp[slot >= 0 ? slot : -1 - slot].data();
    if (slot >= 0) {
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) out[at(i, j)] += k(p, 3 * i + j);
    } else {
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) out[at(i, j)] += k(p, 3 * j + i);
    }
  }
}

inline P3<double> node_x(const btSoftBody* psb, int i) {
  const btVector3& v = psb->m_nodes[i].m_x;
  return {v.getX(), v.getY(), v.getZ()};
}

#ifdef SOFTGAIT_HAVE_AVX_PATH
using simd::avx_available;
using simd::v4d;

// Four tets' node positions and rest data (Dm^-1 and the rest volume: NeoHookeanForce's
// constructor) in the lanes of vectors.
__attribute__((target("avx"))) inline void load_group(const btSoftBody* psb, const std::array<int, 4>* tet,
                                                      const double* rest, P3<v4d> x[4], v4d r[10]) {
  for (int a = 0; a < 4; ++a) {
    const P3<double> p0 = node_x(psb, tet[0][a]), p1 = node_x(psb, tet[1][a]), p2 = node_x(psb, tet[2][a]),
                     p3 = node_x(psb, tet[3][a]);
    x[a] = {v4d{p0.x, p1.x, p2.x, p3.x}, v4d{p0.y, p1.y, p2.y, p3.y}, v4d{p0.z, p1.z, p2.z, p3.z}};
  }
  for (int q = 0; q < 10; ++q) r[q] = simd::load(rest + 4 * q);
}

// Tets [0, 4 * groups) four at a time, in order; rest holds per group 9 vectors of Dm^-1 entries
// and one of rest volumes (NeoHookeanForce's constructor).
// The same for a second matrix of moduli `tet_part` into `part_damp` when that is not null.
__attribute__((target("avx"))) void assemble_groups_avx(const btSoftBody* psb, const std::array<int, 4>* tets,
                                                        const double* rest, size_t groups, ViscousModuli moduli,
                                                        const DampingPairSlots* slots, PaddedBlock* damp,
                                                        ViscousModuli tet_part, PaddedBlock* part_damp) {
  for (size_t grp = 0; grp < groups; ++grp) {
    const std::array<int, 4>* tet = tets + 4 * grp;
    P3<v4d> x[4];
    v4d r[10];
    load_group(psb, tet, rest + 40 * grp, x, r);
    v4d g[4][3], v;
    tet_damping_frame(x, r, r[9], g, v);
    v4d k[10][9];
    tet_pair_blocks(g, v, moduli.mu, moduli.lambda, k);
    for (int l = 0; l < 4; ++l) add_pairs(slots[4 * grp + l], [&](int p, int q) { return k[p][q][l]; }, damp);
    if (!part_damp) continue;
    tet_pair_blocks(g, v, tet_part.mu, tet_part.lambda, k);
    for (int l = 0; l < 4; ++l) add_pairs(slots[4 * grp + l], [&](int p, int q) { return k[p][q][l]; }, part_damp);
  }
}

// NeoHookeanForce::add_node_damping_product's loop over the nodes with a node's gradient L (and
// then its stress) as three columns in the lanes of vectors: lane i of column c is entry (i, c),
// each a separate multiply and add in the portable code's order. Lane 3 is padding and never
// stored.
__attribute__((target("avx"))) void node_damping_avx(int nodes, const int* off, const int* adj, const V3* grad,
                                                     const double* volume, double scale, double mu,
                                                     double kappa, const btVector3* x, btVector3* y) {
  for (int n = 0; n < nodes; ++n) {
    v4d l0 = {0, 0, 0, 0}, l1 = {0, 0, 0, 0}, l2 = {0, 0, 0, 0};
    for (int k = off[n]; k < off[n + 1]; ++k) {
      const v4d v = simd::load(x[adj[k]].m_floats);
      const V3 h = grad[k];
      l0 = l0 + v * h.x;
      l1 = l1 + v * h.y;
      l2 = l2 + v * h.z;
    }
    const double l[9] = {l0[0], l1[0], l2[0], l0[1], l1[1], l2[1], l0[2], l1[2], l2[2]};
    const double tr = l[0] + l[4] + l[8];
    const double s = scale * volume[n];
    double sigma[9];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) sigma[3 * i + j] = s * mu * (l[3 * i + j] + l[3 * j + i]);
    for (int i = 0; i < 3; ++i) sigma[4 * i] += s * (kappa - 2.0 / 3.0 * mu) * tr;
    const v4d s0 = {sigma[0], sigma[3], sigma[6], 0}, s1 = {sigma[1], sigma[4], sigma[7], 0},
              s2 = {sigma[2], sigma[5], sigma[8], 0};
    for (int k = off[n]; k < off[n + 1]; ++k) {
      const V3 h = grad[k];
      btScalar* out = y[adj[k]].m_floats;
      v4d t = s0 * h.x;
      t = t + s1 * h.y;
      t = t + s2 * h.z;
      const v4d sum = simd::load(out) + t;
      std::memcpy(out, &sum, 3 * sizeof(double));
    }
  }
}

// add_elastic for tets [0, 4 * groups), four at a time, in order (rest as for assemble_groups_avx).
__attribute__((target("avx"))) void elastic_groups_avx(const btSoftBody* psb, const std::array<int, 4>* tets,
                                                       const double* rest, size_t groups, const NeoHookeanTerm& term,
                                                       double scale, btVector3* force) {
  for (size_t grp = 0; grp < groups; ++grp) {
    const std::array<int, 4>* tet = tets + 4 * grp;
    P3<v4d> x[4];
    v4d r[10];
    load_group(psb, tet, rest + 40 * grp, x, r);
    v4d f[4][3];
    tet_elastic_forces(x, r, r[9], term, scale, f);
    for (int l = 0; l < 4; ++l)
      for (int a = 0; a < 4; ++a) {
        btVector3& out = force[tet[l][a]];
        out.setValue(out.getX() + f[a][0][l], out.getY() + f[a][1][l], out.getZ() + f[a][2][l]);
      }
  }
}

#endif

}  // namespace

std::unique_ptr<btSoftBody> make_soft_body(const SoftBodyModel& model, btSoftBodyWorldInfo* info, Vec3 offset) {
  const int n = model.vertex_count();
  btAlignedObjectArray<btVector3> x;
  btAlignedObjectArray<btScalar> m;
  x.resize(n, btVector3(0, 0, 0));
  m.resize(n, 0.0);
  for (int i = 0; i < n; ++i) {
    const Vec3 p = model.rest_positions()[i] + offset;
    x[i] = btVector3(p.x, p.y, p.z);
    m[i] = model.node_masses()[i];
  }
  return std::make_unique<btSoftBody>(info, n, &x[0], &m[0]);
}

NeoHookeanForce::NeoHookeanForce(const SoftBodyModel& model, double mu, double lambda, double damping,
                                 Elasticity elasticity)
    : m_model(model),
      m_mu_damp(damping * mu),
      m_lambda_damp(damping * lambda),
      m_elasticity(elasticity),
      m_whole(NeoHookeanTerm::whole({mu, lambda})),
      m_per_tet(NeoHookeanTerm::blend_per_tet({mu, lambda}, kNodalDeviatoricFraction)),
      m_per_node(NeoHookeanTerm::blend_per_node({mu, lambda}, kNodalDeviatoricFraction)),
      m_damp(model.adjacency().size()) {
  if (has_node_damping()) m_damp_tet_part.resize(model.adjacency().size());
  if (elasticity == Elasticity::NodalBlend) {
    m_node_volume.assign(model.vertex_count(), 0.0);
    for (size_t t = 0; t < model.tets().size(); ++t)
      for (int a = 0; a < 4; ++a) m_node_volume[model.tets()[t][a]] += model.tet_rest_volumes()[t] / 4.0;
  }
  // assemble_damping's layout: per tet and local pair a <= b, the block of the pair's lower node
  // index as row (-1 - slot where that is K_ba, added transposed); then each block below the
  // diagonal with its mirror above it.
  const auto& tets = model.tets();
  const auto& blocks = model.tet_blocks();
  m_pair_slots.resize(tets.size());
  for (size_t t = 0; t < tets.size(); ++t)
    for (int a = 0, p = 0; a < 4; ++a)
      for (int b = a; b < 4; ++b, ++p)
        m_pair_slots[t].slot[p] = tets[t][a] <= tets[t][b] ? blocks[t][4 * a + b] : -1 - blocks[t][4 * b + a];
  // For the AVX path: per group of four tets, the 9 entries of Dm^-1 and the rest volume, by lane.
  const size_t groups = tets.size() / 4;
  m_rest_lanes.assign(groups * 10 * 4, 0.0);
  for (size_t t = 0; t < 4 * groups; ++t) {
    double* g = &m_rest_lanes[(t / 4) * 40 + t % 4];
    for (int q = 0; q < 9; ++q) g[4 * q] = model.tet_rest_inverse()[t][q];
    g[36] = model.tet_rest_volumes()[t];
  }
  const auto& off = model.adjacency_offsets();
  const auto& adj = model.adjacency();
  for (int i = 0; i < model.vertex_count(); ++i)
    for (int k = off[i]; k < off[i + 1]; ++k) {
      const int j = adj[k];
      if (j >= i) continue;
      const int upper = static_cast<int>(std::lower_bound(adj.begin() + off[j], adj.begin() + off[j + 1], i) - adj.begin());
      m_mirror.emplace_back(k, upper);
    }
}

void NeoHookeanForce::nodal_deformation() const {
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol = m_model.tet_rest_volumes();
  m_tet_f.resize(tets.size());
  m_node_f.assign(m_model.vertex_count(), std::array<double, 9>{});
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    V3 f[3];
    current_deformation(psb, tet, inv[t], f);
    store_columns(f, m_tet_f[t]);
    const double w = vol[t] / 4.0;
    for (int a = 0; a < 4; ++a)
      for (int q = 0; q < 9; ++q) m_node_f[tet[a]][q] += w * m_tet_f[t][q];
  }
  for (size_t n = 0; n < m_node_f.size(); ++n)
    if (m_node_volume[n] > 0)
      for (double& q : m_node_f[n]) q /= m_node_volume[n];
}

void NeoHookeanForce::nodal_stresses() const {
  m_node_p.resize(m_node_f.size());
  for (size_t n = 0; n < m_node_f.size(); ++n) {
    V3 f[3], p[3];
    load_columns(m_node_f[n], f);
    neo_hookean_stress(m_per_node, f, p);
    store_columns(p, m_node_p[n]);
  }
  // E_n = V_n Psi_n(F_n) with dF_n / dF_t = V_t / (4 V_n): the node's stress acts on each of its
  // tets with weight 1/4 (times the tet's V_t, applied with the tet's own term).
  const auto& tets = m_model.tets();
  m_tet_p.resize(tets.size());
  for (size_t t = 0; t < tets.size(); ++t) {
    V3 f[3], p[3];
    load_columns(m_tet_f[t], f);
    neo_hookean_stress(m_per_tet, f, p);
    store_columns(p, m_tet_p[t]);
    for (int k = 0; k < 4; ++k)
      for (int q = 0; q < 9; ++q) m_tet_p[t][q] += 0.25 * m_node_p[tets[t][k]][q];
  }
}

void NeoHookeanForce::add_elastic_nodal(double scale, TVStack& force) const {
  nodal_deformation();
  nodal_stresses();
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol = m_model.tet_rest_volumes();
  for (size_t t = 0; t < tets.size(); ++t) {
    V3 p[3], g[4];
    load_columns(m_tet_p[t], p);
    rest_gradients(inv[t], g);
    const double s = -scale * vol[t];
    for (int a = 0; a < 4; ++a) add_to(force[tets[t][a]], s, apply_columns(p, g[a]));
  }
}

double NeoHookeanForce::nodal_energy() const {
  nodal_deformation();
  double energy = 0;
  for (size_t t = 0; t < m_tet_f.size(); ++t) {
    V3 f[3];
    load_columns(m_tet_f[t], f);
    energy += m_model.tet_rest_volumes()[t] * neo_hookean_energy(m_per_tet, f);
  }
  for (size_t n = 0; n < m_node_f.size(); ++n) {
    V3 f[3];
    load_columns(m_node_f[n], f);
    if (m_node_volume[n] > 0) energy += m_node_volume[n] * neo_hookean_energy(m_per_node, f);
  }
  return energy;
}

void NeoHookeanForce::add_nodal_differential(double scale, const TVStack& dx, TVStack& df) const {
  nodal_deformation();
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol = m_model.tet_rest_volumes();
  std::vector<std::array<double, 9>> dft(tets.size()), dfn(m_node_f.size(), std::array<double, 9>{}), dpn(m_node_f.size());
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 d0 = from_bt(dx[tet[0]]);
    const V3 de[3] = {from_bt(dx[tet[1]]) - d0, from_bt(dx[tet[2]]) - d0, from_bt(dx[tet[3]]) - d0};
    V3 d[3];
    deformation_columns(de, inv[t], d);
    store_columns(d, dft[t]);
    for (int k = 0; k < 4; ++k)
      for (int q = 0; q < 9; ++q) dfn[tet[k]][q] += vol[t] / 4.0 * dft[t][q];
  }
  for (size_t n = 0; n < dfn.size(); ++n) {
    if (m_node_volume[n] > 0)
      for (double& q : dfn[n]) q /= m_node_volume[n];
    V3 f[3], d[3], dp[3];
    load_columns(m_node_f[n], f);
    load_columns(dfn[n], d);
    neo_hookean_stress_differential(m_per_node, f, d, dp);
    store_columns(dp, dpn[n]);
  }
  for (size_t t = 0; t < tets.size(); ++t) {
    V3 f[3], d[3], dp[3], g[4];
    load_columns(m_tet_f[t], f);
    load_columns(dft[t], d);
    neo_hookean_stress_differential(m_per_tet, f, d, dp);
    std::array<double, 9> sum;
    store_columns(dp, sum);
    for (int k = 0; k < 4; ++k)
      for (int q = 0; q < 9; ++q) sum[q] += 0.25 * dpn[tets[t][k]][q];
    load_columns(sum, dp);
    rest_gradients(inv[t], g);
    const double s = -scale * vol[t];
    for (int k = 0; k < 4; ++k) add_to(df[tets[t][k]], s, apply_columns(dp, g[k]));
  }
}

void NeoHookeanForce::add_elastic(double scale, TVStack& force) const {
  if (m_elasticity == Elasticity::NodalBlend) {
    add_elastic_nodal(scale, force);
    return;
  }
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol = m_model.tet_rest_volumes();
  size_t t = 0;
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (m_simd && avx_available()) {
    const size_t groups = tets.size() / 4;
    elastic_groups_avx(psb, tets.data(), m_rest_lanes.data(), groups, m_whole, scale, &force[0]);
    t = 4 * groups;
  }
#endif
  for (; t < tets.size(); ++t) {
    P3<double> x[4];
    for (int a = 0; a < 4; ++a) x[a] = node_x(psb, tets[t][a]);
    double f[4][3];
    tet_elastic_forces(x, inv[t].data(), vol[t], m_whole, scale, f);
    for (int a = 0; a < 4; ++a) {
      btVector3& out = force[tets[t][a]];
      out.setValue(out.getX() + f[a][0], out.getY() + f[a][1], out.getZ() + f[a][2]);
    }
  }
}

void NeoHookeanForce::addScaledExplicitForce(btScalar scale, TVStack& force) { add_elastic(scale, force); }

void NeoHookeanForce::addScaledForces(btScalar scale, TVStack& force) {
  addScaledDampingForce(scale, force);
  add_elastic(scale, force);
}

double NeoHookeanForce::totalElasticEnergy(btScalar) {
  if (m_elasticity == Elasticity::NodalBlend) return nodal_energy();
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  double energy = 0;
  for (size_t t = 0; t < tets.size(); ++t) {
    V3 f[3];
    current_deformation(psb, tets[t], m_model.tet_rest_inverse()[t], f);
    energy += m_model.tet_rest_volumes()[t] * neo_hookean_energy(m_whole, f);
  }
  return energy;
}

void NeoHookeanForce::addScaledElasticForceDifferential(btScalar scale, const TVStack& dx, TVStack& df) {
  if (m_elasticity == Elasticity::NodalBlend) {
    add_nodal_differential(scale, dx, df);
    return;
  }
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  for (size_t t = 0; t < tets.size(); ++t) {
    const auto& tet = tets[t];
    const V3 d0 = from_bt(dx[tet[0]]);
    const V3 de[3] = {from_bt(dx[tet[1]]) - d0, from_bt(dx[tet[2]]) - d0, from_bt(dx[tet[3]]) - d0};
    V3 f[3], dfm[3];
    current_deformation(psb, tet, inv[t], f);
    deformation_columns(de, inv[t], dfm);
    V3 dp[3];
    neo_hookean_stress_differential(m_whole, f, dfm, dp);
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
  for (auto& b : m_damp_tet_part) b.fill(0.0);
  if (m_mu_damp == 0 && m_lambda_damp == 0) return;
  // Each tet's pairs are added once, to the block whose row node has the lower index (K_ab or,
  // transposed, K_ba); the blocks below the diagonal are copied from there afterwards, the same
  // bits as adding K_ba to them (every block sums its tets' terms in tet order either way).
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol0 = m_model.tet_rest_volumes();
  const ViscousModuli whole{m_mu_damp, m_lambda_damp}, tet_part = tet_viscous_part();
  PaddedBlock* part = has_node_damping() ? m_damp_tet_part.data() : nullptr;
  size_t t = 0;
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (m_simd && avx_available()) {
    const size_t groups = tets.size() / 4;
    assemble_groups_avx(psb, tets.data(), m_rest_lanes.data(), groups, whole, m_pair_slots.data(), m_damp.data(), tet_part,
                        part);
    t = 4 * groups;
  }
#endif
  for (; t < tets.size(); ++t) {
    P3<double> x[4];
    for (int a = 0; a < 4; ++a) x[a] = node_x(psb, tets[t][a]);
    double g[4][3], v, k[10][9];
    tet_damping_frame(x, inv[t].data(), vol0[t], g, v);
    tet_pair_blocks(g, v, whole.mu, whole.lambda, k);
    add_pairs(m_pair_slots[t], [&](int p, int q) { return k[p][q]; }, m_damp.data());
    if (!part) continue;
    tet_pair_blocks(g, v, tet_part.mu, tet_part.lambda, k);
    add_pairs(m_pair_slots[t], [&](int p, int q) { return k[p][q]; }, part);
  }
  for (std::vector<PaddedBlock>* blocks : {&m_damp, &m_damp_tet_part})
    for (const auto& [lower, upper] : m_mirror) {
      if (blocks->empty()) break;
      const auto& u = (*blocks)[upper];
      auto& l = (*blocks)[lower];
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) l[at(i, j)] = u[at(j, i)];
    }
  if (part) assemble_node_damping();
}

ViscousModuli NeoHookeanForce::tet_viscous_part() const {
  // (1 - a) of the deviatoric viscous stress 2 mu_d dev sym(L) = mu_d (L + L^T) - 2/3 mu_d tr(L) I.
  const double share = 1.0 - kNodalDeviatoricFraction;
  return {share * m_mu_damp, -2.0 / 3.0 * share * m_mu_damp};
}

void NeoHookeanForce::assemble_node_damping() {
  // Node n's velocity gradient L_n = sum_k v_adj[k] h_k^T over its adjacency k: the average of its
  // tets' L_t = sum_a v_a g_a^T with weights V_t / 4, so h_k = sum over the tets holding both nodes
  // of V_t / 4 g_j(t) / W_n, W_n the tets' V_t / 4 summed (each in the frame it is damped in).
  const btSoftBody* psb = m_softBodies[0];
  const auto& tets = m_model.tets();
  const auto& inv = m_model.tet_rest_inverse();
  const auto& vol0 = m_model.tet_rest_volumes();
  const auto& slots = m_model.tet_blocks();
  const auto& off = m_model.adjacency_offsets();
  m_node_gradient.assign(m_model.adjacency().size(), V3{0, 0, 0});
  m_node_damp_volume.assign(m_model.vertex_count(), 0.0);
  for (size_t t = 0; t < tets.size(); ++t) {
    P3<double> x[4];
    for (int a = 0; a < 4; ++a) x[a] = node_x(psb, tets[t][a]);
    double g[4][3], v;
    tet_damping_frame(x, inv[t].data(), vol0[t], g, v);
    const double w = v / 4.0;
    for (int a = 0; a < 4; ++a) {
      m_node_damp_volume[tets[t][a]] += w;
      for (int b = 0; b < 4; ++b) {
        V3& h = m_node_gradient[slots[t][4 * a + b]];
        h = h + w * V3{g[b][0], g[b][1], g[b][2]};
      }
    }
  }
  for (int n = 0; n < m_model.vertex_count(); ++n) {
    const double wn = m_node_damp_volume[n];
    if (wn > 0)
      for (int k = off[n]; k < off[n + 1]; ++k) m_node_gradient[k] = (1.0 / wn) * m_node_gradient[k];
  }
}

void NeoHookeanForce::add_node_damping_product(double scale, const TVStack& x, TVStack& y) const {
  if (!has_node_damping()) return;
  // y += scale N x, N = sum_n W_n G_n^T S G_n: node n's viscous stress S(L_n) (the node part, a of
  // the deviatoric and all of the volumetric kappa_d = lambda_d + 2/3 mu_d) on its gradient L_n,
  // acting back on each neighbour j as W_n S h_j.
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  const double a = kNodalDeviatoricFraction, mu = a * m_mu_damp;
  const double kappa = m_lambda_damp + 2.0 / 3.0 * m_mu_damp;
  const V3* grad = m_node_gradient.data();
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (m_simd && avx_available()) {
    node_damping_avx(m_model.vertex_count(), off.data(), adj.data(), grad, m_node_damp_volume.data(), scale, mu,
                     kappa, &x[0], &y[0]);
    return;
  }
#endif
  for (int n = 0; n < m_model.vertex_count(); ++n) {
    double l[9] = {};  // row-major
    for (int k = off[n]; k < off[n + 1]; ++k) {
      const btScalar* v = x[adj[k]].m_floats;
      const V3 h = grad[k];
      for (int i = 0; i < 3; ++i) {
        l[3 * i] += v[i] * h.x;
        l[3 * i + 1] += v[i] * h.y;
        l[3 * i + 2] += v[i] * h.z;
      }
    }
    const double tr = l[0] + l[4] + l[8];
    const double s = scale * m_node_damp_volume[n];
    double sigma[9];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) sigma[3 * i + j] = s * mu * (l[3 * i + j] + l[3 * j + i]);
    for (int i = 0; i < 3; ++i) sigma[4 * i] += s * (kappa - 2.0 / 3.0 * mu) * tr;
    for (int k = off[n]; k < off[n + 1]; ++k) {
      const V3 h = grad[k];
      btScalar* out = y[adj[k]].m_floats;
      for (int i = 0; i < 3; ++i) out[i] += (sigma[3 * i] * h.x + sigma[3 * i + 1] * h.y) + sigma[3 * i + 2] * h.z;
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
  subtract_scaled_product(one_ring_damping_rows(), scale, dv, df, m_simd);
  add_node_damping_product(-scale, dv, df);
}

void NeoHookeanForce::buildDampingForceDifferentialDiagonal(btScalar scale, TVStack& diagA) {
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  for (int i = 0; i < m_model.vertex_count(); ++i)
    for (int k = off[i]; k < off[i + 1]; ++k)
      if (adj[k] == i) {
        const auto& b = m_damp[k];
        diagA[i].setValue(diagA[i].getX() - scale * b[at(0, 0)], diagA[i].getY() - scale * b[at(1, 1)],
                          diagA[i].getZ() - scale * b[at(2, 2)]);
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
