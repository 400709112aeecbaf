// Does the evolver's elastic model converge under refinement, and do coarse linear tets lock?
// (Issue "One robot at every density", part 3.) Two parts:
//  - finite-difference checks of NeoHookeanForce (evolver/sim/bullet_forces.h, internal) on small
//    random deformed meshes at Poisson ratios 0.3 and 0.45: the elastic force against the energy's
//    gradient, its differential against the force, the damping force against the gradient of its
//    dissipation function and its differential against the damping force;
//  - a cantilever (L x h x h box, h/L = 1/20, clamped at x = 0) at five densities, linearised at rest
//    (K from the force's differential, the model's lumped masses), against Euler-Bernoulli: tip
//    deflection under its own weight and first bending frequency. The tables are printed; the
//    assertions hold what the model does today (stiff at every density, converging monotonically
//    to the beam's answer; the tolerances only at the finer densities, see the bounds).
// Prototypes of locking remedies (nodal integration of the volumetric and part of the deviatoric
// energy) are assembled here as linear stiffness matrices and printed beside the model's numbers.
// One of them is the production force's Elasticity::NodalBlend: the same checks (finite
// differences, its linearisation against the prototype's, the cantilever) run on it too.
#include <gtest/gtest.h>

#include <BulletSoftBody/btSoftBody.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "bullet_forces.h"
#include "softgait/evolve/material.h"
#include "softgait/evolve/soft_body_model.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::detail;
using TV = btAlignedObjectArray<btVector3>;
using Sparse = Eigen::SparseMatrix<double>;
using Triplets = std::vector<Eigen::Triplet<double>>;

namespace {

constexpr double kGravity = 9.81;  // m/s^2
constexpr double kPi = 3.14159265358979323846;

Material material_at(double nu) {
  Material m;
  m.poisson_ratio = nu;
  m.damping = 0.02;
  return m;
}

// The force with the material's parameters mapped as the simulation maps them (simulate.cpp), so
// that small strains have E and nu.
std::unique_ptr<NeoHookeanForce> make_force(const SoftBodyModel& model, const Material& m,
                                            Elasticity elasticity = Elasticity::Tet) {
  const NeoHookeanModuli nh = stable_neo_hookean_moduli(m.shear_modulus, lame_lambda(m));
  return std::make_unique<NeoHookeanForce>(model, nh.mu, nh.lambda, m.damping, elasticity);
}

// A soft body whose node i is the model's vertex i, at positions x (#V).
struct Body {
  btSoftBodyWorldInfo info;
  std::unique_ptr<btSoftBody> body;
  int n;
  Body(const SoftBodyModel& model, const std::vector<Vec3>& x) : n(model.vertex_count()) {
    btAlignedObjectArray<btVector3> p;
    btAlignedObjectArray<btScalar> m;
    p.resize(n, btVector3(0, 0, 0));
    m.resize(n, 0.0);
    for (int i = 0; i < n; ++i) {
      p[i] = btVector3(x[i].x, x[i].y, x[i].z);
      m[i] = model.node_masses()[i];
    }
    body = std::make_unique<btSoftBody>(&info, n, &p[0], &m[0]);
    for (int i = 0; i < n; ++i) body->m_nodes[i].index = i;
  }
  TV zeros() const {
    TV v;
    v.resize(n, btVector3(0, 0, 0));
    return v;
  }
  double& x(int i, int d) { return body->m_nodes[i].m_x[d]; }
  double& v(int i, int d) { return body->m_nodes[i].m_v[d]; }
};

double max_abs(const TV& a) {
  double m = 0;
  for (int i = 0; i < a.size(); ++i)
    for (int d = 0; d < 3; ++d) m = std::max(m, std::abs(double(a[i][d])));
  return m;
}

double max_abs_difference(const TV& a, const TV& b) {
  double m = 0;
  for (int i = 0; i < a.size(); ++i)
    for (int d = 0; d < 3; ++d) m = std::max(m, std::abs(double(a[i][d]) - double(b[i][d])));
  return m;
}

enum class Split { Five, Six };
const char* name(Split s) { return s == Split::Five ? "5-tet" : "6-tet"; }

// The box [0, size.x] x [0, size.y] x [0, size.z] as n[0] x n[1] x n[2] hexes, each split into 5 tets
// (alternating with the hex's parity so that neighbours' face diagonals match) or 6 (Kuhn: around
// the hex's main diagonal). Vertex (i, j, k) is i + (n0+1) (j + (n1+1) k).
TetMesh box_mesh(std::array<int, 3> n, Vec3 size, Split split) {
  TetMesh mesh;
  const auto id = [&](int i, int j, int k) { return i + (n[0] + 1) * (j + (n[1] + 1) * k); };
  for (int k = 0; k <= n[2]; ++k)
    for (int j = 0; j <= n[1]; ++j)
      for (int i = 0; i <= n[0]; ++i)
        mesh.vertices.push_back({size.x * i / n[0], size.y * j / n[1], size.z * k / n[2]});
  // Hex corners by bits (x 1, y 2, z 4).
  static const int five_even[5][4] = {{1, 2, 4, 7}, {0, 1, 2, 4}, {3, 1, 2, 7}, {5, 1, 4, 7}, {6, 2, 4, 7}};
  static const int five_odd[5][4] = {{0, 3, 5, 6}, {1, 0, 3, 5}, {2, 0, 3, 6}, {4, 0, 5, 6}, {7, 3, 5, 6}};
  static const int six[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        int c[8];
        for (int b = 0; b < 8; ++b) c[b] = id(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1));
        const int count = split == Split::Five ? 5 : 6;
        for (int t = 0; t < count; ++t) {
          const int* local = split == Split::Six ? six[t] : ((i + j + k) % 2 == 0 ? five_even[t] : five_odd[t]);
          std::array<int, 4> tet{c[local[0]], c[local[1]], c[local[2]], c[local[3]]};
          const auto& v = mesh.vertices;
          if (tet_volume6(v[tet[0]], v[tet[1]], v[tet[2]], v[tet[3]]) < 0) std::swap(tet[2], tet[3]);
          mesh.tets.push_back(tet);
        }
      }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// Finite-difference checks

// Small meshes: one tet (the scalar path only), 15 tets (three groups of four on the vector path
// and three scalar tets), 48 tets; deformed by a random rotation, stretch and jitter.
std::vector<TetMesh> small_meshes() {
  TetMesh one;
  one.vertices = {{0, 0, 0}, {0.3, 0.02, -0.01}, {0.05, 0.25, 0.03}, {-0.02, 0.04, 0.28}};
  one.tets = {{0, 1, 2, 3}};
  return {one, box_mesh({3, 1, 1}, {0.3, 0.1, 0.1}, Split::Five), box_mesh({2, 2, 2}, {0.2, 0.2, 0.2}, Split::Six)};
}

std::vector<Vec3> random_deformation(const TetMesh& mesh, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  for (;;) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    Eigen::Matrix3d a = Eigen::AngleAxisd(3.0 * u(rng), axis).toRotationMatrix();
    Eigen::Matrix3d stretch = Eigen::Matrix3d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) stretch(r, c) += 0.25 * u(rng);
    a = a * stretch;
    const double edge = mean_edge_length(mesh);
    std::vector<Vec3> x;
    for (const Vec3& p : mesh.vertices) {
      const Eigen::Vector3d q = a * Eigen::Vector3d(p.x, p.y, p.z);
      x.push_back({q.x() + 0.1 * edge * u(rng) + 0.5, q.y() + 0.1 * edge * u(rng) + 1.0, q.z() + 0.1 * edge * u(rng)});
    }
    bool ok = true;  // every tet keeps at least a fifth of its volume, not inverted
    for (const auto& t : mesh.tets)
      ok = ok && tet_volume6(x[t[0]], x[t[1]], x[t[2]], x[t[3]]) >
                     0.2 * tet_volume6(mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]], mesh.vertices[t[3]]);
    if (ok) return x;
  }
}

// The damping's dissipation function D(v) = sum_t v_t [mu_d |sym L|^2 + lambda_d / 2 tr(L)^2] with
// L = sum_a v_a g_a^T in the current frame (g_a: current shape-function gradients, v_t: current
// volume), written out from bullet_forces.h's definition of the damping stress; its force is -dD/dv.
double dissipation(const SoftBodyModel& model, const Body& b, double mu_d, double lambda_d) {
  double d = 0;
  for (const auto& tet : model.tets()) {
    Eigen::Matrix3d ds;
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) ds(r, c) = b.body->m_nodes[tet[c + 1]].m_x[r] - b.body->m_nodes[tet[0]].m_x[r];
    const Eigen::Matrix3d inv = ds.inverse();
    Eigen::Vector3d g[4];
    for (int a = 0; a < 3; ++a) g[a + 1] = inv.row(a).transpose();
    g[0] = -(g[1] + g[2] + g[3]);
    Eigen::Matrix3d l = Eigen::Matrix3d::Zero();
    for (int a = 0; a < 4; ++a) {
      const btVector3& v = b.body->m_nodes[tet[a]].m_v;
      l += Eigen::Vector3d(v[0], v[1], v[2]) * g[a].transpose();
    }
    const Eigen::Matrix3d s = 0.5 * (l + l.transpose());
    d += ds.determinant() / 6.0 * (mu_d * s.squaredNorm() + 0.5 * lambda_d * l.trace() * l.trace());
  }
  return d;
}

struct FdWorst {
  double force = 0, differential = 0, symmetry = 0, damping = 0, damping_differential = 0, damping_diagonal = 0;
};

// Every check on one deformed mesh; returns the relative errors (max abs error / max abs value).
FdWorst fd_errors(const TetMesh& mesh, double nu, std::mt19937& rng, Elasticity elasticity = Elasticity::Tet) {
  const SoftBodyModel model(mesh, {});
  Body b(model, random_deformation(mesh, rng));
  const Material mat = material_at(nu);
  auto nh = make_force(model, mat, elasticity);
  nh->addSoftBody(b.body.get());
  const int n = b.n;
  std::uniform_real_distribution<double> u(-1, 1);
  FdWorst w;
  const double h = 1e-6;  // m (the meshes are ~0.3 m: truncation and rounding both near 1e-10 relative)

  // Force = -dE/dx, every coordinate.
  TV force = b.zeros(), fd = b.zeros();
  nh->addScaledExplicitForce(1.0, force);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      const double x0 = b.x(i, d);
      b.x(i, d) = x0 + h;
      const double ep = nh->totalElasticEnergy(0);
      b.x(i, d) = x0 - h;
      const double em = nh->totalElasticEnergy(0);
      b.x(i, d) = x0;
      fd[i][d] = -(ep - em) / (2 * h);
    }
  w.force = max_abs_difference(force, fd) / max_abs(force);

  // Differential = d force / dx along random directions; and symmetric (an energy's Hessian).
  TV dirs[2] = {b.zeros(), b.zeros()}, df[2] = {b.zeros(), b.zeros()};
  for (int k = 0; k < 2; ++k) {
    for (int i = 0; i < n; ++i) dirs[k][i] = btVector3(u(rng), u(rng), u(rng));
    nh->addScaledElasticForceDifferential(1.0, dirs[k], df[k]);
    TV fp = b.zeros(), fm = b.zeros(), central = b.zeros();
    for (int i = 0; i < n; ++i) b.body->m_nodes[i].m_x += h * dirs[k][i];
    nh->addScaledExplicitForce(1.0, fp);
    for (int i = 0; i < n; ++i) b.body->m_nodes[i].m_x -= 2 * h * dirs[k][i];
    nh->addScaledExplicitForce(1.0, fm);
    for (int i = 0; i < n; ++i) b.body->m_nodes[i].m_x += h * dirs[k][i];
    for (int i = 0; i < n; ++i) central[i] = (fp[i] - fm[i]) / (2 * h);
    w.differential = std::max(w.differential, max_abs_difference(df[k], central) / max_abs(df[k]));
  }
  double a01 = 0, a10 = 0, scale = 0;
  for (int i = 0; i < n; ++i) {
    a01 += dirs[0][i].dot(df[1][i]);
    a10 += dirs[1][i].dot(df[0][i]);
    scale += dirs[0][i].length() * df[1][i].length();
  }
  w.symmetry = std::abs(a01 - a10) / scale;

  // Damping force = -dD/dv at random velocities, with C assembled at the current positions.
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) b.v(i, d) = u(rng);
  nh->assemble_damping();
  const NeoHookeanModuli moduli = stable_neo_hookean_moduli(mat.shear_modulus, lame_lambda(mat));
  const double mu_d = mat.damping * moduli.mu, lambda_d = mat.damping * moduli.lambda;
  TV damp = b.zeros(), fdd = b.zeros();
  nh->addScaledDampingForce(1.0, damp);
  const double hv = 1e-6;  // m/s
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      const double v0 = b.v(i, d);
      b.v(i, d) = v0 + hv;
      const double dp = dissipation(model, b, mu_d, lambda_d);
      b.v(i, d) = v0 - hv;
      const double dm = dissipation(model, b, mu_d, lambda_d);
      b.v(i, d) = v0;
      fdd[i][d] = -(dp - dm) / (2 * hv);
    }
  w.damping = max_abs_difference(damp, fdd) / max_abs(damp);

  // Damping differential = d (damping force) / dv along a random direction, from the force itself.
  TV dv = b.zeros(), ddf = b.zeros(), dpf = b.zeros(), dmf = b.zeros(), central = b.zeros();
  for (int i = 0; i < n; ++i) dv[i] = btVector3(u(rng), u(rng), u(rng));
  nh->addScaledDampingForceDifferential(1.0, dv, ddf);
  for (int i = 0; i < n; ++i) b.body->m_nodes[i].m_v += hv * dv[i];
  nh->addScaledDampingForce(1.0, dpf);
  for (int i = 0; i < n; ++i) b.body->m_nodes[i].m_v -= 2 * hv * dv[i];
  nh->addScaledDampingForce(1.0, dmf);
  for (int i = 0; i < n; ++i) central[i] = (dpf[i] - dmf[i]) / (2 * hv);
  w.damping_differential = max_abs_difference(ddf, central) / max_abs(ddf);

  // The diagonal the solver's preconditioner reads: the differential's own diagonal.
  TV diag = b.zeros(), probed = b.zeros();
  nh->buildDampingForceDifferentialDiagonal(1.0, diag);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) {
      TV e = b.zeros(), out = b.zeros();
      e[i][d] = 1.0;
      nh->addScaledDampingForceDifferential(1.0, e, out);
      probed[i][d] = out[i][d];
    }
  w.damping_diagonal = max_abs_difference(diag, probed) / max_abs(probed);
  return w;
}

// ---------------------------------------------------------------------------------------------
// Linear stiffness at rest

// The nodes within `reach` adjacency steps of each node (itself included), sorted: the blocks of
// K = -d(force)/dx that can be non-zero are these pairs, reach 1 for per-tet energies, 2 where an
// energy term lives on a node's averaged F (Elasticity::NodalBlend).
std::vector<std::vector<int>> neighbourhoods(const SoftBodyModel& model, int reach) {
  const auto& off = model.adjacency_offsets();
  const auto& adj = model.adjacency();
  std::vector<std::vector<int>> out(model.vertex_count());
  for (int i = 0; i < model.vertex_count(); ++i) {
    std::vector<int> front{i}, all{i};
    for (int r = 0; r < reach; ++r) {
      std::vector<int> next;
      for (int j : front)
        for (int k = off[j]; k < off[j + 1]; ++k) next.push_back(adj[k]);
      std::sort(next.begin(), next.end());
      next.erase(std::unique(next.begin(), next.end()), next.end());
      std::vector<int> merged;
      std::set_union(all.begin(), all.end(), next.begin(), next.end(), std::back_inserter(merged));
      all.swap(merged);
      front.swap(next);
    }
    out[i] = all;
  }
  return out;
}

// Colours such that no two nodes coupled to a common node share one (greedy): probing the force
// differential with one unit displacement per node of a colour reads each block once.
std::vector<int> probe_colours(const std::vector<std::vector<int>>& nb, int& count) {
  std::vector<int> colour(nb.size(), -1), used;
  for (int i = 0; i < static_cast<int>(nb.size()); ++i) {
    for (int j : nb[i])
      for (int q : nb[j])
        if (colour[q] >= 0) used[colour[q]] = i;
    int c = 0;
    while (c < static_cast<int>(used.size()) && used[c] == i) ++c;
    if (c == static_cast<int>(used.size())) used.push_back(-1);
    colour[i] = c;
  }
  count = static_cast<int>(used.size());
  return colour;
}

// K = -d(elastic force)/dx at the body's positions, 3V x 3V, read from addScaledElasticForceDifferential
// (reach: neighbourhoods').
Sparse model_stiffness(NeoHookeanForce& nh, const SoftBodyModel& model, int reach = 1) {
  int colours = 0;
  const std::vector<std::vector<int>> nb = neighbourhoods(model, reach);
  const std::vector<int> colour = probe_colours(nb, colours);
  const int n = model.vertex_count();
  Triplets trip;
  TV dx, df;
  for (int c = 0; c < colours; ++c)
    for (int d = 0; d < 3; ++d) {
      dx.resize(0);
      dx.resize(n, btVector3(0, 0, 0));
      df.resize(0);
      df.resize(n, btVector3(0, 0, 0));
      for (int i = 0; i < n; ++i)
        if (colour[i] == c) dx[i][d] = 1.0;
      nh.addScaledElasticForceDifferential(1.0, dx, df);
      for (int j = 0; j < n; ++j)
        for (int i : nb[j])
          if (colour[i] == c)
            for (int r = 0; r < 3; ++r) trip.emplace_back(3 * j + r, 3 * i + d, -df[j][r]);
    }
  Sparse k(3 * n, 3 * n);
  k.setFromTriplets(trip.begin(), trip.end());
  return k;
}

// Linear elasticity on linear tets, assembled here from the textbook definitions. A material's
// quadratic strain energy density W(H) of the displacement gradient H is given by its 9 x 9 Hessian
// in vec(H) (row-major, H_ij = du_i/dX_j at 3 i + j). Each term is integrated either per tet (the
// standard linear tet) or at the nodes, on the nodal average H_n = sum_t (V_t / 4) H_t / V_n,
// V_n = sum_t V_t / 4 over the node's tets (nodal integration: Bonet and Burton 1998 for the
// volumetric term alone, "averaged nodal pressure"; Dohrmann et al. 2000 / NS-FEM for all of it).
using Hessian9 = Eigen::Matrix<double, 9, 9>;

Hessian9 shear_hessian(double mu) {  // mu |sym H|^2
  Hessian9 c = Hessian9::Identity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c(3 * i + j, 3 * j + i) += 1.0;
  return mu * c;
}
Hessian9 trace_hessian(double lambda) {  // lambda / 2 tr(H)^2
  Hessian9 c = Hessian9::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) c(4 * i, 4 * j) = lambda;
  return c;
}

struct TetGradients {
  std::vector<double> volume;                       // #T, m^3
  std::vector<Eigen::Matrix<double, 9, 12>> vec_h;  // #T: vec(H) from the tet's 12 node displacements
};

TetGradients tet_gradients(const TetMesh& mesh) {
  TetGradients out;
  for (const auto& tet : mesh.tets) {
    Eigen::Matrix3d dm;
    for (int c = 0; c < 3; ++c) {
      const Vec3 e = mesh.vertices[tet[c + 1]] - mesh.vertices[tet[0]];
      dm.col(c) << e.x, e.y, e.z;
    }
    const Eigen::Matrix3d inv = dm.inverse();
    Eigen::Vector3d g[4];
    for (int a = 0; a < 3; ++a) g[a + 1] = inv.row(a).transpose();
    g[0] = -(g[1] + g[2] + g[3]);
    Eigen::Matrix<double, 9, 12> b = Eigen::Matrix<double, 9, 12>::Zero();
    for (int a = 0; a < 4; ++a)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) b(3 * i + j, 3 * a + i) = g[a][j];
    out.volume.push_back(dm.determinant() / 6.0);
    out.vec_h.push_back(b);
  }
  return out;
}

// K of the energy sum_t V_t W_elem(H_t) + sum_n V_n W_node(H_n), 3V x 3V.
Sparse linear_stiffness(const TetMesh& mesh, const Hessian9& per_tet, const Hessian9& per_node) {
  const TetGradients tg = tet_gradients(mesh);
  const int nv = static_cast<int>(mesh.vertices.size());
  Triplets trip;
  if (!per_tet.isZero())
    for (size_t t = 0; t < mesh.tets.size(); ++t) {
      const Eigen::Matrix<double, 12, 12> k = tg.volume[t] * tg.vec_h[t].transpose() * per_tet * tg.vec_h[t];
      for (int a = 0; a < 4; ++a)
        for (int b = 0; b < 4; ++b)
          for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) trip.emplace_back(3 * mesh.tets[t][a] + i, 3 * mesh.tets[t][b] + j, k(3 * a + i, 3 * b + j));
    }
  if (!per_node.isZero()) {
    std::vector<double> vn(nv, 0.0);
    for (size_t t = 0; t < mesh.tets.size(); ++t)
      for (int a = 0; a < 4; ++a) vn[mesh.tets[t][a]] += tg.volume[t] / 4.0;
    Triplets avg;  // 9 V x 3 V: vec(H_n) from the displacements
    for (size_t t = 0; t < mesh.tets.size(); ++t)
      for (int a = 0; a < 4; ++a) {
        const int node = mesh.tets[t][a];
        const double w = tg.volume[t] / 4.0 / vn[node];
        for (int r = 0; r < 9; ++r)
          for (int b = 0; b < 4; ++b)
            for (int i = 0; i < 3; ++i)
              if (tg.vec_h[t](r, 3 * b + i) != 0.0) avg.emplace_back(9 * node + r, 3 * mesh.tets[t][b] + i, w * tg.vec_h[t](r, 3 * b + i));
      }
    Sparse bn(9 * nv, 3 * nv), c(9 * nv, 9 * nv);
    bn.setFromTriplets(avg.begin(), avg.end());
    Triplets ct;
    for (int node = 0; node < nv; ++node)
      for (int r = 0; r < 9; ++r)
        for (int q = 0; q < 9; ++q)
          if (per_node(r, q) != 0.0) ct.emplace_back(9 * node + r, 9 * node + q, vn[node] * per_node(r, q));
    c.setFromTriplets(ct.begin(), ct.end());
    const Sparse kn = Sparse(bn.transpose()) * c * bn;
    for (int col = 0; col < kn.outerSize(); ++col)
      for (Sparse::InnerIterator it(kn, col); it; ++it) trip.emplace_back(static_cast<int>(it.row()), static_cast<int>(it.col()), it.value());
  }
  Sparse k(3 * nv, 3 * nv);
  k.setFromTriplets(trip.begin(), trip.end());
  return k;
}

// ---------------------------------------------------------------------------------------------
// The cantilever

constexpr double kLength = 1.0;        // m
constexpr double kThickness = 0.05;    // m: h/L = 1/20 (Timoshenko's shear term is 0.2-0.3% of the tip deflection)
constexpr double kDensity = 100.0;     // kg/m^3 (ModelSettings' default)
constexpr int kCellsPerThickness = 20; // hexes along the length per hex through the thickness (cubes)

TetMesh beam_mesh(int n, Split split) {
  return box_mesh({kCellsPerThickness * n, n, n}, {kLength, kThickness, kThickness}, split);
}

// Euler-Bernoulli references for the beam of material m.
double eb_tip_deflection(const Material& m) {
  const double e = youngs_modulus(m), i = std::pow(kThickness, 4) / 12.0, a = kThickness * kThickness;
  return kDensity * kGravity * a * std::pow(kLength, 4) / (8.0 * e * i);
}
double eb_frequency(const Material& m) {
  const double e = youngs_modulus(m), i = std::pow(kThickness, 4) / 12.0, a = kThickness * kThickness;
  const double beta = 1.8751040687;  // first root of 1 + cos b cosh b = 0
  return beta * beta / (2.0 * kPi) * std::sqrt(e * i / (kDensity * a * std::pow(kLength, 4)));
}
// Timoshenko's correction to the uniform-load tip deflection: 1 + 2 (1 + nu) / (3 kappa) (h/L)^2,
// kappa = 10 (1 + nu) / (12 + 11 nu) for a rectangular section.
double timoshenko_factor(double nu) {
  const double kappa = 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu);
  return 1.0 + 2.0 * (1.0 + nu) / (3.0 * kappa) * std::pow(kThickness / kLength, 2);
}

struct BeamResponse {
  double tip = 0;        // m, mean downward displacement of the tip face under gravity
  double f1 = 0;         // Hz, lowest natural frequency
  double f2_split = 0;   // f2 / f1 - 1 (the square section's two bending modes: a mesh-isotropy check)
  bool ok = false;
};

// Static and modal response of K (3V x 3V, free) clamped at x = 0, with the lumped masses.
BeamResponse respond(const TetMesh& mesh, const std::vector<double>& mass, const Sparse& k_full) {
  const int nv = static_cast<int>(mesh.vertices.size());
  std::vector<int> dof(3 * nv, -1);
  int nf = 0;
  for (int i = 0; i < nv; ++i)
    if (mesh.vertices[i].x > 1e-9 * kLength)
      for (int d = 0; d < 3; ++d) dof[3 * i + d] = nf++;
  Triplets trip;
  for (int col = 0; col < k_full.outerSize(); ++col)
    for (Sparse::InnerIterator it(k_full, col); it; ++it)
      if (dof[it.row()] >= 0 && dof[it.col()] >= 0) trip.emplace_back(dof[it.row()], dof[it.col()], it.value());
  Sparse k(nf, nf);
  k.setFromTriplets(trip.begin(), trip.end());
  Eigen::VectorXd m(nf), gy = Eigen::VectorXd::Zero(nf), gz = Eigen::VectorXd::Zero(nf);
  for (int i = 0; i < nv; ++i)
    for (int d = 0; d < 3; ++d)
      if (dof[3 * i + d] >= 0) {
        m[dof[3 * i + d]] = mass[i];
        if (d == 1) gy[dof[3 * i + d]] = -mass[i] * kGravity;
        if (d == 2) gz[dof[3 * i + d]] = -mass[i] * kGravity;
      }
  Eigen::SimplicialLDLT<Sparse> ldlt(k);
  BeamResponse out;
  if (ldlt.info() != Eigen::Success) return out;
  const Eigen::VectorXd uy = ldlt.solve(gy), uz = ldlt.solve(gz);
  double tip = 0;
  int tip_nodes = 0;
  for (int i = 0; i < nv; ++i)
    if (mesh.vertices[i].x > (1.0 - 1e-9) * kLength) {
      tip -= uy[dof[3 * i + 1]];
      ++tip_nodes;
    }
  out.tip = tip / tip_nodes;
  // Lowest modes of K phi = w^2 M phi by subspace iteration (4 vectors, started from the two static
  // deflections), Rayleigh-Ritz on each iterate.
  Eigen::MatrixXd x(nf, 4);
  x.col(0) = uy;
  x.col(1) = uz;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int r = 0; r < nf; ++r) x(r, 2) = u(rng), x(r, 3) = u(rng);
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(4), last;
  for (int it = 0; it < 100; ++it) {
    const Eigen::MatrixXd y = ldlt.solve(m.asDiagonal() * x);
    const Eigen::MatrixXd kr = y.transpose() * (k * y), mr = y.transpose() * m.asDiagonal() * y;
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(kr, mr);
    if (es.info() != Eigen::Success) return out;
    x = y * es.eigenvectors();
    last = lambda;
    lambda = es.eigenvalues();
    if (it > 2 && std::abs(lambda[1] - last[1]) < 1e-12 * lambda[1]) break;
  }
  out.f1 = std::sqrt(lambda[0]) / (2.0 * kPi);
  out.f2_split = std::sqrt(lambda[1] / lambda[0]) - 1.0;
  out.ok = true;
  return out;
}

// The evolver's force, or a prototype remedy for locking (linear, assembled here):
//  - AveragedNodalPressure: deviatoric term per tet, volumetric term at the nodes (Bonet and Burton
//    1998; for linear tets the same as an F-bar on nodal-averaged volume change);
//  - NodalStrain: everything at the nodes (Dohrmann et al. 2000, NS-FEM): soft, converges from above;
//  - HalfNodal: the volumetric term at the nodes and the deviatoric term half per tet, half at the
//    nodes (the blend of stiff element and soft nodal integration of alpha-FEM, Liu et al. 2008,
//    alpha = 1/2, with the volumetric term as in AveragedNodalPressure).
//  - EvolverNodal: the production force's Elasticity::NodalBlend, HalfNodal's nonlinear form.
enum class Model { Evolver, AveragedNodalPressure, NodalStrain, HalfNodal, EvolverNodal };
const char* name(Model m) {
  switch (m) {
    case Model::Evolver: return "evolver (linear tets)";
    case Model::EvolverNodal: return "evolver, elasticity nodal";
    case Model::AveragedNodalPressure: return "prototype: averaged nodal pressure";
    case Model::NodalStrain: return "prototype: nodal-averaged strain";
    case Model::HalfNodal: return "prototype: nodal pressure + half-nodal deviatoric strain";
  }
  return "";
}

Sparse beam_stiffness(const TetMesh& mesh, const SoftBodyModel& model, const Material& mat, Model which) {
  if (which == Model::Evolver || which == Model::EvolverNodal) {
    Body b(model, mesh.vertices);
    const bool nodal = which == Model::EvolverNodal;
    auto nh = make_force(model, mat, nodal ? Elasticity::NodalBlend : Elasticity::Tet);
    nh->addSoftBody(b.body.get());
    return model_stiffness(*nh, model, nodal ? 2 : 1);
  }
  const double mu = mat.shear_modulus, lambda = lame_lambda(mat), kappa = lambda + 2.0 / 3.0 * mu;
  const Hessian9 dev = shear_hessian(mu) - trace_hessian(2.0 / 3.0 * mu), vol = trace_hessian(kappa);
  switch (which) {
    case Model::AveragedNodalPressure: return linear_stiffness(mesh, dev, vol);
    case Model::NodalStrain: return linear_stiffness(mesh, Hessian9::Zero(), dev + vol);
    default: return linear_stiffness(mesh, 0.5 * dev, 0.5 * dev + vol);
  }
}

struct Row {
  int n = 0, vertices = 0, tets = 0;
  double tip = 0, f1 = 0;  // ratios to Euler-Bernoulli (0 where the solve failed)
  double split = 0;        // f2 / f1 - 1
};

Row beam_row(int n, double nu, Split split, Model which) {
  const TetMesh mesh = beam_mesh(n, split);
  ModelSettings settings;
  settings.mass_density = kDensity;
  const SoftBodyModel model(mesh, {}, settings);
  const Material mat = material_at(nu);
  const BeamResponse r = respond(mesh, model.node_masses(), beam_stiffness(mesh, model, mat, which));
  Row row;
  row.n = n;
  row.vertices = model.vertex_count();
  row.tets = model.tet_count();
  row.tip = r.ok ? r.tip / eb_tip_deflection(mat) : 0.0;
  row.f1 = r.ok ? r.f1 / eb_frequency(mat) : 0.0;
  row.split = r.f2_split;
  return row;
}

// Hexes through the thickness (and 20 times as many along the length).
const std::vector<int> kResolutions{1, 2, 3, 4, 6};

std::vector<Row> beam_table(double nu, Split split, Model which, const std::vector<int>& resolutions = kResolutions) {
  std::vector<Row> rows;
  for (int n : resolutions) rows.push_back(beam_row(n, nu, split, which));
  std::printf("\ncantilever %.2f x %.3f x %.3f m, %s hexes, nu %.2f, %s (Timoshenko / EB tip: %.4f)\n", kLength,
              kThickness, kThickness, name(split), nu, name(which), timoshenko_factor(nu));
  std::printf("  n  vertices    tets  tip/EB  tip/finest   f1/EB  f1/finest  f2/f1-1\n");
  for (const Row& r : rows)
    std::printf("%3d  %8d  %6d  %6.4f  %10.4f  %6.4f  %9.4f  %7.1e\n", r.n, r.vertices, r.tets, r.tip,
                r.tip / rows.back().tip, r.f1, r.f1 / rows.back().f1, r.split);
  return rows;
}

// Richardson extrapolation of a quantity converging like 1/n^2 from resolutions n1 < n2.
double richardson(double q1, int n1, double q2, int n2) {
  const double a = double(n1) * n1, b = double(n2) * n2;
  return (b * q2 - a * q1) / (b - a);
}

bool full_tables() {
  const char* v = std::getenv("SOFTGAIT_CANTILEVER_FULL");
  return v != nullptr && std::string(v) == "1";
}

}  // namespace

// ---------------------------------------------------------------------------------------------

TEST(ElasticFiniteDifferences, ForcesAndDifferentialsAtTwoPoissonRatios) {
  FdWorst worst;
  for (const double nu : {0.3, 0.45}) {
    std::mt19937 rng(nu == 0.3 ? 17 : 29);
    for (const TetMesh& mesh : small_meshes())
      for (int rep = 0; rep < 2; ++rep) {
        const FdWorst w = fd_errors(mesh, nu, rng);
        SCOPED_TRACE(testing::Message() << "nu " << nu << ", " << mesh.tets.size() << " tets, repeat " << rep);
        EXPECT_LT(w.force, 1e-6);
        EXPECT_LT(w.differential, 1e-6);
        EXPECT_LT(w.symmetry, 1e-12);
        EXPECT_LT(w.damping, 1e-6);
        EXPECT_LT(w.damping_differential, 1e-6);
        EXPECT_LT(w.damping_diagonal, 1e-14);
        worst.force = std::max(worst.force, w.force);
        worst.differential = std::max(worst.differential, w.differential);
        worst.symmetry = std::max(worst.symmetry, w.symmetry);
        worst.damping = std::max(worst.damping, w.damping);
        worst.damping_differential = std::max(worst.damping_differential, w.damping_differential);
        worst.damping_diagonal = std::max(worst.damping_diagonal, w.damping_diagonal);
      }
  }
  std::printf("worst relative errors: force %.1e, differential %.1e (asymmetry %.1e), damping force %.1e, "
              "damping differential %.1e, its diagonal %.1e\n",
              worst.force, worst.differential, worst.symmetry, worst.damping, worst.damping_differential,
              worst.damping_diagonal);
}

// At rest the force's differential is the standard linear tet's stiffness with the material's
// Young's modulus and Poisson ratio (the parameter mapping of make_force / simulate.cpp), so the
// beams below measure linear tets, and the prototypes' assembly is the same discretisation.
TEST(ElasticLinearisation, AtRestIsLinearElasticityWithTheMaterialsModuli) {
  for (const double nu : {0.0, 0.3, 0.45})
    for (const Split split : {Split::Five, Split::Six}) {
      const TetMesh mesh = box_mesh({4, 2, 1}, {0.4, 0.1, 0.05}, split);
      const SoftBodyModel model(mesh, {});
      const Material mat = material_at(nu);
      const Eigen::MatrixXd ours(beam_stiffness(mesh, model, mat, Model::Evolver));
      const Eigen::MatrixXd textbook(
          linear_stiffness(mesh, shear_hessian(mat.shear_modulus) + trace_hessian(lame_lambda(mat)), Hessian9::Zero()));
      const double scale = textbook.cwiseAbs().maxCoeff();
      EXPECT_LT((ours - textbook).cwiseAbs().maxCoeff(), 1e-10 * scale) << nu << " " << name(split);
      // The prototypes split the same energy: deviatoric plus volumetric per tet is it again.
      const double kappa = lame_lambda(mat) + 2.0 / 3.0 * mat.shear_modulus;
      const Eigen::MatrixXd split_energy(linear_stiffness(
          mesh, shear_hessian(mat.shear_modulus) - trace_hessian(2.0 / 3.0 * mat.shear_modulus) + trace_hessian(kappa),
          Hessian9::Zero()));
      EXPECT_LT((split_energy - textbook).cwiseAbs().maxCoeff(), 1e-10 * scale);
    }
}

// The evolver's linear tets lock: stiff at every density, more so at nu 0.45 and on the 6-tet split,
// converging to Euler-Bernoulli from below. The acceptance (every density within 10% of the
// finest, the finest within 5% of EB) holds today only from n = 4 for the tip (n = 3 for f1) on the
// 5-tet split, and the finest tip misses 5% (the bounds below are what holds). A single stiffness
// factor per density, fitted on the static tip, also fixes f1 (the last column).
TEST(CantileverConvergence, EvolverLinearTets) {
  std::vector<Row> five[2];
  for (int p = 0; p < 2; ++p) {
    const double nu = p == 0 ? 0.3 : 0.45;
    five[p] = beam_table(nu, Split::Five, Model::Evolver);
    const std::vector<Row>& rows = five[p];
    const Row& fine = rows.back();
    SCOPED_TRACE(testing::Message() << "5-tet, nu " << nu);
    for (size_t r = 0; r < rows.size(); ++r) {
      EXPECT_LT(rows[r].tip, 1.0) << rows[r].n;  // linear tets are too stiff, at every density
      EXPECT_GT(rows[r].f1, 1.0) << rows[r].n;
      if (r > 0) {
        EXPECT_GT(rows[r].tip, rows[r - 1].tip) << rows[r].n;  // and converge monotonically
        EXPECT_LT(rows[r].f1, rows[r - 1].f1) << rows[r].n;
      }
      if (rows[r].n >= 4) {
        EXPECT_GT(rows[r].tip / fine.tip, 0.9) << rows[r].n;
      }
      if (rows[r].n >= 3) {
        EXPECT_LT(rows[r].f1 / fine.f1, 1.1) << rows[r].n;
      }
      // Calibrated on the static tip (E scaled by tip_n / tip_finest), f1 within 5% of the finest.
      EXPECT_NEAR(rows[r].f1 / fine.f1 * std::sqrt(rows[r].tip / fine.tip), 1.0, 0.05) << rows[r].n;
    }
    EXPECT_GT(fine.tip, 0.92);
    EXPECT_NEAR(fine.f1, 1.0, 0.05);
    // The continuum limit is the beam's: extrapolated from n = 4 and 6, within 3% of EB (Timoshenko's
    // correction is 0.3%, the clamp's a little more).
    const Row& four = rows[rows.size() - 2];
    EXPECT_NEAR(richardson(four.tip, four.n, fine.tip, fine.n), timoshenko_factor(nu), 0.03);
    EXPECT_NEAR(richardson(four.f1, four.n, fine.f1, fine.n), 1.0, 0.03);
  }
  for (size_t r = 0; r < five[0].size(); ++r) EXPECT_LT(five[1][r].tip, five[0][r].tip) << five[0][r].n;  // worse at 0.45
  std::printf("\nper-density stiffness factor fitted on the static tip (tip_n / tip_finest), 5-tet:\n"
              "  n  factor@0.30  factor@0.45  f1/finest after fit @0.30  @0.45  tip/finest @0.45 with the 0.30 factor\n");
  for (size_t r = 0; r < five[0].size(); ++r) {
    const double c3 = five[0][r].tip / five[0].back().tip, c45 = five[1][r].tip / five[1].back().tip;
    std::printf("%3d  %11.4f  %11.4f  %25.4f  %5.4f  %.4f\n", five[0][r].n, c3, c45,
                five[0][r].f1 / five[0].back().f1 * std::sqrt(c3), five[1][r].f1 / five[1].back().f1 * std::sqrt(c45),
                c45 / c3);
  }
  // The Kuhn (6-tet) split of the same hexes locks more (volumetric locking at 0.45).
  for (const double nu : {0.3, 0.45}) {
    const std::vector<Row> rows = beam_table(nu, Split::Six, Model::Evolver);
    for (size_t r = 0; r < rows.size(); ++r) {
      EXPECT_LT(rows[r].tip, five[nu == 0.3 ? 0 : 1][r].tip) << rows[r].n;
      if (r > 0) {
        EXPECT_GT(rows[r].tip, rows[r - 1].tip) << rows[r].n;
      }
    }
  }
}

// Prototype remedies on the coarse beams (n <= 4; SOFTGAIT_CANTILEVER_FULL=1 runs both splits at
// every density and NodalStrain too, about 3 minutes). Averaged nodal pressure alone helps little
// where the locking is in shear (5-tet, nu 0.3); with half of the deviatoric term at the nodes as
// well, n >= 2 is within 10% of EB and n >= 3 within 5%.
TEST(CantileverConvergence, PrototypeRemedies) {
  const bool full = full_tables();
  const std::vector<int> coarse{1, 2, 3, 4};
  for (const double nu : {0.3, 0.45}) {
    const std::vector<int>& res = full ? kResolutions : coarse;
    const std::vector<Row> lin = beam_table(nu, Split::Five, Model::Evolver, res);
    const std::vector<Row> anp = beam_table(nu, Split::Five, Model::AveragedNodalPressure, res);
    const std::vector<Row> half = beam_table(nu, Split::Five, Model::HalfNodal, res);
    SCOPED_TRACE(testing::Message() << "nu " << nu);
    for (size_t r = 0; r < res.size(); ++r) {
      EXPECT_GT(anp[r].tip, lin[r].tip) << res[r];
      EXPECT_LT(anp[r].tip, 1.0) << res[r];
      if (res[r] >= 2) {
        EXPECT_NEAR(half[r].tip, 1.0, 0.1) << res[r];
        EXPECT_NEAR(half[r].f1, 1.0, 0.1) << res[r];
      }
      if (res[r] >= 3) {
        EXPECT_NEAR(half[r].tip, 1.0, 0.05) << res[r];
        EXPECT_NEAR(half[r].f1, 1.0, 0.05) << res[r];
      }
    }
    if (full) {
      beam_table(nu, Split::Five, Model::NodalStrain);
      for (const Model m : {Model::AveragedNodalPressure, Model::NodalStrain, Model::HalfNodal}) beam_table(nu, Split::Six, m);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Elasticity::NodalBlend, the production force

// Its force is minus the gradient of its energy and its differential the force's, at both Poisson
// ratios on the small meshes (the single tet: every node's F is the tet's).
TEST(ElasticFiniteDifferences, NodalBlendForcesAndDifferentials) {
  FdWorst worst;
  for (const double nu : {0.3, 0.45}) {
    std::mt19937 rng(nu == 0.3 ? 41 : 43);
    for (const TetMesh& mesh : small_meshes())
      for (int rep = 0; rep < 2; ++rep) {
        const FdWorst w = fd_errors(mesh, nu, rng, Elasticity::NodalBlend);
        SCOPED_TRACE(testing::Message() << "nu " << nu << ", " << mesh.tets.size() << " tets, repeat " << rep);
        EXPECT_LT(w.force, 1e-6);
        EXPECT_LT(w.differential, 1e-6);
        EXPECT_LT(w.symmetry, 1e-12);
        worst.force = std::max(worst.force, w.force);
        worst.differential = std::max(worst.differential, w.differential);
        worst.symmetry = std::max(worst.symmetry, w.symmetry);
      }
  }
  std::printf("elasticity nodal, worst relative errors: force %.1e, differential %.1e (asymmetry %.1e)\n", worst.force,
              worst.differential, worst.symmetry);
}

// Under a uniform deformation every node's F is the tets' F, so the blend is the per-tet energy
// again: the same energy and forces as Elasticity::Tet (a patch test: interior nodes feel no net
// force); a rigid motion of the rest shape stores no energy and makes no force.
TEST(ElasticNodalBlend, UniformDeformationIsThePerTetEnergyAndRigidMotionIsFree) {
  const TetMesh mesh = box_mesh({3, 2, 2}, {0.3, 0.2, 0.2}, Split::Five);
  const SoftBodyModel model(mesh, {});
  Eigen::Matrix3d a;
  a << 1.1, 0.2, -0.05, 0.03, 0.9, 0.1, -0.1, 0.05, 1.2;
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (const double nu : {0.3, 0.45}) {
    const Material mat = material_at(nu);
    for (int which = 0; which < 2; ++which) {
      const Eigen::Matrix3d& m = which == 0 ? a : rot;
      std::vector<Vec3> x;
      for (const Vec3& p : mesh.vertices) {
        const Eigen::Vector3d q = m * Eigen::Vector3d(p.x, p.y, p.z);
        x.push_back({q.x() + 0.3, q.y() - 0.2, q.z() + 1.0});
      }
      Body b(model, x);
      auto tet = make_force(model, mat, Elasticity::Tet), nodal = make_force(model, mat, Elasticity::NodalBlend);
      tet->addSoftBody(b.body.get());
      nodal->addSoftBody(b.body.get());
      TV ft = b.zeros(), fn = b.zeros();
      tet->addScaledExplicitForce(1.0, ft);
      nodal->addScaledExplicitForce(1.0, fn);
      const double et = tet->totalElasticEnergy(0), en = nodal->totalElasticEnergy(0);
      if (which == 0) {
        EXPECT_NEAR(en, et, 1e-12 * std::abs(et)) << nu;
        EXPECT_LT(max_abs_difference(fn, ft), 1e-10 * max_abs(ft)) << nu;
      } else {
        // zero to rounding, against the mu V of a unit strain
        EXPECT_NEAR(en, 0.0, 1e-12 * mat.shear_modulus * volume(mesh)) << nu;
        EXPECT_LT(max_abs(fn), 1e-9 * mat.shear_modulus * 0.01) << nu;  // N, against ~mu h^2 = 100 N
      }
    }
  }
}

// At rest NodalBlend's stiffness is the HalfNodal prototype's (deviatoric and volumetric split at
// the small-strain bulk modulus), so the prototype's cantilever numbers are the production force's.
TEST(ElasticNodalBlend, AtRestIsTheHalfNodalPrototype) {
  for (const double nu : {0.0, 0.3, 0.45})
    for (const Split split : {Split::Five, Split::Six}) {
      const TetMesh mesh = box_mesh({4, 2, 1}, {0.4, 0.1, 0.05}, split);
      const SoftBodyModel model(mesh, {});
      const Material mat = material_at(nu);
      const Eigen::MatrixXd ours(beam_stiffness(mesh, model, mat, Model::EvolverNodal));
      const Eigen::MatrixXd prototype(beam_stiffness(mesh, model, mat, Model::HalfNodal));
      EXPECT_LT((ours - prototype).cwiseAbs().maxCoeff(), 1e-10 * prototype.cwiseAbs().maxCoeff()) << nu << " " << name(split);
    }
}

// The cantilever with the production NodalBlend force: from n = 2 every density within 10% of the
// finest and the finest within 5% of Euler-Bernoulli (tip and f1), at both Poisson ratios; n = 1
// (one hex through the thickness) is still stiff, more so at nu 0.45 (printed, bounded loosely).
// The finest is n = 4 (n = 6 too with SOFTGAIT_CANTILEVER_FULL=1: its distance-two stiffness
// alone takes longer than the rest of this file).
TEST(CantileverConvergence, EvolverNodalBlend) {
  for (const double nu : {0.3, 0.45}) {
    const std::vector<Row> rows =
        beam_table(nu, Split::Five, Model::EvolverNodal, full_tables() ? kResolutions : std::vector<int>{1, 2, 3, 4});
    const Row& fine = rows.back();
    SCOPED_TRACE(testing::Message() << "nodal, nu " << nu);
    EXPECT_NEAR(fine.tip, 1.0, 0.05);
    EXPECT_NEAR(fine.f1, 1.0, 0.05);
    for (const Row& r : rows) {
      if (r.n >= 2) {
        EXPECT_NEAR(r.tip / fine.tip, 1.0, 0.1) << r.n;
        EXPECT_NEAR(r.f1 / fine.f1, 1.0, 0.1) << r.n;
      } else {
        EXPECT_GT(r.tip, 0.5) << r.n;  // against 0.34-0.36 with linear tets
        EXPECT_LT(r.tip, 0.7) << r.n;
      }
    }
  }
}
