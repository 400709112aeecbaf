// The simulation's Bullet forces (evolver/sim/bullet_forces.h, internal): derivatives against finite
// differences, agreement with Bullet's own Neo-Hookean, and the conservation properties that the
// momentum checks rely on.
#include <gtest/gtest.h>

#include <BulletSoftBody/btDeformableNeoHookeanForce.h>
#include <BulletSoftBody/btSoftBody.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include <Eigen/Dense>

#include "block_cholesky.h"
#include "block_matvec.h"
#include "bullet_forces.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::detail;
using TV = btAlignedObjectArray<btVector3>;

namespace {

// A soft body holding the model's nodes at a deformed, rotated and translated configuration.
struct Fixture {
  VoxelRobot robot = voxel_quadruped(1);
  SoftBodyModel model{robot.mesh, robot.muscles};
  btSoftBodyWorldInfo info;
  std::unique_ptr<btSoftBody> body;
  int n = model.vertex_count();

  Fixture() {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(-0.02, 0.02);
    const btQuaternion q(btVector3(1, 2, 3).normalized(), 0.7);
    const btMatrix3x3 r(q);
    btAlignedObjectArray<btVector3> x;
    btAlignedObjectArray<btScalar> m;
    x.resize(n, btVector3(0, 0, 0));
    m.resize(n, 0.0);
    for (int i = 0; i < n; ++i) {
      const Vec3 p = model.rest_positions()[i];
      x[i] = r * btVector3(p.x * 1.1 + jitter(rng), p.y * 0.9 + jitter(rng), p.z + jitter(rng)) + btVector3(0.3, 1.0, -0.2);
      m[i] = model.node_masses()[i];
    }
    body = std::make_unique<btSoftBody>(&info, n, &x[0], &m[0]);
    for (int i = 0; i < n; ++i) body->m_nodes[i].index = i;
  }
  TV zeros() const {
    TV v;
    v.resize(n, btVector3(0, 0, 0));
    return v;
  }
};

double max_abs(const TV& a) {
  double m = 0;
  for (int i = 0; i < a.size(); ++i)
    for (int d = 0; d < 3; ++d) m = std::max(m, std::abs(double(a[i][d])));
  return m;
}

}  // namespace

TEST(NeoHookeanForce, ElasticForceIsMinusTheEnergyGradient) {
  Fixture f;
  NeoHookeanForce nh(f.model, 2e4, 8e4, 0.01);
  nh.addSoftBody(f.body.get());
  TV force = f.zeros();
  nh.addScaledExplicitForce(1.0, force);
  const double h = 1e-6;
  double worst = 0;
  for (int i = 0; i < f.n; i += 5)
    for (int d = 0; d < 3; ++d) {
      btVector3& x = f.body->m_nodes[i].m_x;
      const double x0 = x[d];
      x[d] = x0 + h;
      const double ep = nh.totalElasticEnergy(0);
      x[d] = x0 - h;
      const double em = nh.totalElasticEnergy(0);
      x[d] = x0;
      worst = std::max(worst, std::abs(-(ep - em) / (2 * h) - force[i][d]));
    }
  EXPECT_LT(worst, 1e-5 * max_abs(force));
}

TEST(NeoHookeanForce, ElasticDifferentialMatchesFiniteDifferences) {
  Fixture f;
  NeoHookeanForce nh(f.model, 2e4, 8e4, 0.01);
  nh.addSoftBody(f.body.get());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  TV dx = f.zeros();
  for (int i = 0; i < f.n; ++i) dx[i] = btVector3(u(rng), u(rng), u(rng));
  TV df = f.zeros();
  nh.addScaledElasticForceDifferential(1.0, dx, df);
  const double h = 1e-6;
  TV fp = f.zeros(), fm = f.zeros();
  for (int i = 0; i < f.n; ++i) f.body->m_nodes[i].m_x += h * dx[i];
  nh.addScaledExplicitForce(1.0, fp);
  for (int i = 0; i < f.n; ++i) f.body->m_nodes[i].m_x -= 2 * h * dx[i];
  nh.addScaledExplicitForce(1.0, fm);
  TV err = f.zeros();
  for (int i = 0; i < f.n; ++i) err[i] = (fp[i] - fm[i]) / (2 * h) - df[i];
  EXPECT_LT(max_abs(err), 1e-5 * max_abs(df));
}

TEST(NeoHookeanForce, ElasticForceEqualsBulletsNeoHookean) {
  Fixture f;
  NeoHookeanForce ours(f.model, 2e4, 8e4, 0.0);
  ours.addSoftBody(f.body.get());
  // Bullet's force reads rest data from tets built on the rest shape, then the deformed shape.
  btSoftBodyWorldInfo info;
  btAlignedObjectArray<btVector3> x;
  btAlignedObjectArray<btScalar> m;
  x.resize(f.n, btVector3(0, 0, 0));
  m.resize(f.n, 1.0);
  for (int i = 0; i < f.n; ++i) {
    const Vec3 p = f.model.rest_positions()[i];
    x[i] = btVector3(p.x, p.y, p.z);
  }
  btSoftBody rest(&info, f.n, &x[0], &m[0]);
  for (const auto& t : f.model.tets()) rest.appendTetra(t[0], t[1], t[2], t[3]);
  rest.initializeDmInverse();
  btSoftBody::TetraScratch s0;
  s0.m_F.setIdentity();
  s0.m_cofF.setIdentity();
  s0.m_corotation.setIdentity();
  s0.m_trace = 3;
  s0.m_J = 1;
  rest.m_tetraScratches.resize(rest.m_tetras.size(), s0);
  rest.m_tetraScratchesTn.resize(rest.m_tetras.size(), s0);
  for (int i = 0; i < f.n; ++i) {
    rest.m_nodes[i].index = i;
    rest.m_nodes[i].m_q = f.body->m_nodes[i].m_x;
  }
  rest.updateDeformation();
  btDeformableNeoHookeanForce theirs(2e4, 8e4, 0.0);
  theirs.addSoftBody(&rest);
  TV a = f.zeros(), b = f.zeros();
  ours.addScaledExplicitForce(1.0, a);
  theirs.addScaledElasticForce(1.0, b);
  TV err = f.zeros();
  for (int i = 0; i < f.n; ++i) err[i] = a[i] - b[i];
  EXPECT_LT(max_abs(err), 1e-9 * max_abs(a));
}

TEST(NeoHookeanForce, DampingIsSymmetricPositiveAndBlindToRigidMotion) {
  Fixture f;
  NeoHookeanForce nh(f.model, 2e4, 8e4, 0.02);
  nh.addSoftBody(f.body.get());
  nh.assemble_damping();
  // Rigid velocity field: translation plus rotation about an arbitrary point.
  const btVector3 u(0.3, -1.2, 0.5), w(0.7, 0.2, -1.1), c(1.0, 2.0, 3.0);
  TV v = f.zeros(), df = f.zeros();
  for (int i = 0; i < f.n; ++i) v[i] = u + w.cross(f.body->m_nodes[i].m_x - c);
  nh.addScaledDampingForceDifferential(1.0, v, df);
  // Scale: the damping force of a deformation-rate field of the same size.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> r(-1, 1);
  TV dv = f.zeros(), ddf = f.zeros();
  for (int i = 0; i < f.n; ++i) dv[i] = btVector3(r(rng), r(rng), r(rng));
  nh.addScaledDampingForceDifferential(1.0, dv, ddf);
  EXPECT_LT(max_abs(df), 1e-10 * max_abs(ddf));
  double vcv = 0;
  for (int i = 0; i < f.n; ++i) vcv -= dv[i].dot(ddf[i]);  // force = -C v, so v.C.v = -v.f
  EXPECT_GT(vcv, 0);
  const auto& off = f.model.adjacency_offsets();
  const auto& adj = f.model.adjacency();
  const auto& blocks = nh.damping_blocks();
  for (int i = 0; i < f.n; ++i)
    for (int k = off[i]; k < off[i + 1]; ++k) {
      const int j = adj[k];
      int kt = off[j];
      while (adj[kt] != i) ++kt;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) EXPECT_NEAR(blocks[k][at(a, b)], blocks[kt][at(b, a)], 1e-9 * std::abs(blocks[k][0]) + 1e-12);
    }
  // Against a dense assembly written out here from the definition, every block of both triangles
  // (the assembly adds each tet pair once and mirrors it, so symmetry alone would not show a wrong
  // pair): C = sum over tets of v [mu_d (g_a . g_b) I + mu_d g_b g_a^T + lambda_d g_a g_b^T], g_a the
  // current frame's shape-function gradients (every tet of this mildly deformed body keeps one).
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * f.n, 3 * f.n);
  const double mu_d = 0.02 * 2e4, lambda_d = 0.02 * 8e4;
  for (const auto& tet : f.model.tets()) {
    Eigen::Matrix3d ds;
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) ds(r, c) = f.body->m_nodes[tet[c + 1]].m_x[r] - f.body->m_nodes[tet[0]].m_x[r];
    ASSERT_GT(ds.determinant(), 0);
    const Eigen::Matrix3d inv = ds.inverse();
    Eigen::Vector3d g[4];
    for (int a = 0; a < 3; ++a) g[a + 1] = inv.row(a).transpose();
    g[0] = -(g[1] + g[2] + g[3]);
    const double v = ds.determinant() / 6.0;
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        dense.block<3, 3>(3 * tet[a], 3 * tet[b]) +=
            v * (mu_d * g[a].dot(g[b]) * Eigen::Matrix3d::Identity() + mu_d * g[b] * g[a].transpose() +
                 lambda_d * g[a] * g[b].transpose());
  }
  const double scale = dense.cwiseAbs().maxCoeff();
  for (int i = 0; i < f.n; ++i)
    for (int k = off[i]; k < off[i + 1]; ++k)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          ASSERT_NEAR(blocks[k][at(a, b)], dense(3 * i + a, 3 * adj[k] + b), 1e-10 * scale) << i << " " << adj[k];
}

// Under the nodal element the damping is integrated as the elasticity is: v^T C v is twice the
// dissipation written out here from the definition, (1 - a) of the deviatoric viscous stress per
// tet on L_t and the rest per node on L_n, the tets' L_t averaged with weights V_t / 4 (a =
// kNodalDeviatoricFraction). C is symmetric, blind to rigid motions, equal to the per-tet C_tet
// under a uniform velocity gradient (then L_n = L_t) and below it otherwise (node averaging only
// lowers a convex dissipation).
TEST(NeoHookeanForce, NodalDampingIsTheBlendsDissipationAndBelowThePerTetOne) {
  Fixture f;
  const double mu_d = 0.02 * 2e4, lambda_d = 0.02 * 8e4, a = kNodalDeviatoricFraction;
  NeoHookeanForce nodal(f.model, 2e4, 8e4, 0.02, Elasticity::NodalBlend), tet(f.model, 2e4, 8e4, 0.02);
  for (NeoHookeanForce* nh : {&nodal, &tet}) {
    nh->addSoftBody(f.body.get());
    nh->assemble_damping();
  }
  ASSERT_TRUE(nodal.has_node_damping());
  ASSERT_FALSE(tet.has_node_damping());
  auto force = [&](NeoHookeanForce& nh, const TV& v) {
    TV df = f.zeros();
    nh.addScaledDampingForceDifferential(1.0, v, df);
    return df;
  };
  auto dot = [&](const TV& x, const TV& y) {
    double s = 0;
    for (int i = 0; i < f.n; ++i) s += x[i].dot(y[i]);
    return s;
  };
  // 2 x the dissipation: sum of V sigma(L) : L, sigma = 2 m dev sym L + k tr L I.
  auto twice_dissipation = [&](const TV& v) {
    std::vector<Eigen::Matrix3d> node_l(f.n, Eigen::Matrix3d::Zero());
    std::vector<double> node_w(f.n, 0.0);
    auto power = [](const Eigen::Matrix3d& l, double m, double k) {
      const Eigen::Matrix3d sym = 0.5 * (l + l.transpose());
      const Eigen::Matrix3d dev = sym - sym.trace() / 3.0 * Eigen::Matrix3d::Identity();
      return 2.0 * m * (dev.array() * dev.array()).sum() + k * sym.trace() * sym.trace();
    };
    double sum = 0;
    for (const auto& t : f.model.tets()) {
      Eigen::Matrix3d ds;
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) ds(r, c) = f.body->m_nodes[t[c + 1]].m_x[r] - f.body->m_nodes[t[0]].m_x[r];
      const Eigen::Matrix3d inv = ds.inverse();
      Eigen::Matrix3d dv;
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) dv(r, c) = v[t[c + 1]][r] - v[t[0]][r];
      const Eigen::Matrix3d l = dv * inv;
      const double vol = ds.determinant() / 6.0;
      sum += vol * power(l, (1.0 - a) * mu_d, 0.0);
      for (int k = 0; k < 4; ++k) {
        node_l[t[k]] += vol / 4.0 * l;
        node_w[t[k]] += vol / 4.0;
      }
    }
    for (int n = 0; n < f.n; ++n) sum += node_w[n] * power(node_l[n] / node_w[n], a * mu_d, lambda_d + 2.0 / 3.0 * mu_d);
    return sum;
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> r(-1, 1);
  TV u = f.zeros(), w = f.zeros();
  for (int i = 0; i < f.n; ++i) {
    u[i] = btVector3(r(rng), r(rng), r(rng));
    w[i] = btVector3(r(rng), r(rng), r(rng));
  }
  const TV cu = force(nodal, u), cw = force(nodal, w);
  const double ucu = -dot(u, cu);
  EXPECT_NEAR(ucu, twice_dissipation(u), 1e-10 * ucu);
  EXPECT_NEAR(dot(w, cu), dot(u, cw), 1e-10 * ucu);  // symmetric
  EXPECT_LT(ucu, -dot(u, force(tet, u)));           // below the per-tet damping
  // A rigid motion: no force.
  const btVector3 t(0.3, -1.2, 0.5), omega(0.7, 0.2, -1.1), c(1.0, 2.0, 3.0);
  TV rigid = f.zeros();
  for (int i = 0; i < f.n; ++i) rigid[i] = t + omega.cross(f.body->m_nodes[i].m_x - c);
  EXPECT_LT(max_abs(force(nodal, rigid)), 1e-10 * max_abs(cu));
  // A uniform velocity gradient: the per-tet force.
  const btMatrix3x3 grad(0.4, -0.3, 0.1, 0.2, 0.5, -0.6, -0.1, 0.3, 0.2);
  TV affine = f.zeros();
  for (int i = 0; i < f.n; ++i) affine[i] = grad * f.body->m_nodes[i].m_x;
  const TV blended = force(nodal, affine), per_tet = force(tet, affine);
  TV diff = f.zeros();
  for (int i = 0; i < f.n; ++i) diff[i] = blended[i] - per_tet[i];
  EXPECT_LT(max_abs(diff), 1e-9 * max_abs(per_tet));
}

// The damping system's factorisation against a dense solve: M + dt C of the deformed voxel robot,
// with some nodes' rows and columns projected as the ground contact projects them.
TEST(BlockCholesky, SolvesTheProjectedDampingSystem) {
  Fixture f;
  NeoHookeanForce nh(f.model, 9000.0, 20000.0, 0.01);
  nh.addSoftBody(f.body.get());
  nh.assemble_damping();
  const auto& off = f.model.adjacency_offsets();
  const auto& adj = f.model.adjacency();
  const double dt = 1.0 / 120;
  // S_i: identity, a plane (normal n removed), or zero (a node held still).
  std::vector<Eigen::Matrix3d> proj(f.n, Eigen::Matrix3d::Identity());
  const Eigen::Vector3d normal = Eigen::Vector3d(0.2, 1.0, -0.1).normalized();
  for (int i = 0; i < f.n; i += 7) proj[i] -= normal * normal.transpose();
  for (int i = 3; i < f.n; i += 11) proj[i].setZero();
  std::vector<Block> a(adj.size());
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * f.n, 3 * f.n);
  for (int i = 0; i < f.n; ++i)
    for (int k = off[i]; k < off[i + 1]; ++k) {
      const int j = adj[k];
      Eigen::Matrix3d b;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) b(r, c) = dt * nh.damping_blocks()[k][at(r, c)];
      if (i == j) b += f.model.node_masses()[i] * Eigen::Matrix3d::Identity();
      Eigen::Matrix3d sys = proj[i] * b * proj[j];
      if (i == j) sys += Eigen::Matrix3d::Identity() - proj[i];
      dense.block<3, 3>(3 * i, 3 * j) = sys;
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a[k].data()) = sys;
    }
  BlockCholesky chol;
  chol.analyze(f.n, off.data(), adj.data());
  EXPECT_GE(chol.factor_blocks(), static_cast<long>(adj.size() - f.n) / 2);  // at least the matrix's lower triangle
  ASSERT_TRUE(chol.factor(a));
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> r(-1, 1);
  std::vector<double> b(3 * f.n), x;
  for (double& v : b) v = r(rng);
  chol.solve(b, x);
  const Eigen::VectorXd want = dense.llt().solve(Eigen::Map<const Eigen::VectorXd>(b.data(), b.size()));
  ASSERT_EQ(x.size(), b.size());
  for (size_t q = 0; q < x.size(); ++q) EXPECT_NEAR(x[q], want[q], 1e-10 * (std::abs(want[q]) + 1)) << q;
  // The same inputs give the same bits, on the vector path and the portable one; a matrix that is
  // not positive definite is refused.
  std::vector<double> again, portable;
  ASSERT_TRUE(chol.factor(a));
  chol.solve(b, again);
  EXPECT_EQ(again, x);
  ASSERT_TRUE(chol.factor(a, false));
  chol.solve(b, portable);
  EXPECT_EQ(portable, x);
  const auto self = std::find(adj.begin() + off[5], adj.begin() + off[6], 5);  // node 5's diagonal block
  ASSERT_NE(self, adj.begin() + off[6]);
  a[self - adj.begin()][0] = -1.0;
  EXPECT_FALSE(chol.factor(a));
  EXPECT_THROW(chol.solve(b, x), std::logic_error);  // after a failed factorisation
}

// The damping assembly and the elastic force compute four tets at a time in AVX lanes, and the
// damping force's product (under the nodal element also its node part) runs on AVX: the same bits
// as the portable code, also for tets flattened or inverted (damped on their rest shape).
TEST(NeoHookeanForce, VectorPathGivesTheSameBitsAsThePortableOne) {
  Fixture f;
  // Flatten a few tets: move one node of every 9th tet onto the plane of the other three.
  const auto& tets = f.model.tets();
  for (size_t t = 0; t < tets.size(); t += 9) {
    const btVector3 a = f.body->m_nodes[tets[t][1]].m_x, b = f.body->m_nodes[tets[t][2]].m_x,
                    c = f.body->m_nodes[tets[t][3]].m_x;
    f.body->m_nodes[tets[t][0]].m_x = (a + b + c) / 3.0 + 1e-4 * (b - a).cross(c - a);
  }
  int flat = 0;
  for (size_t t = 0; t < tets.size(); ++t) {
    const btVector3 x0 = f.body->m_nodes[tets[t][0]].m_x;
    const btVector3 e1 = f.body->m_nodes[tets[t][1]].m_x - x0, e2 = f.body->m_nodes[tets[t][2]].m_x - x0,
                    e3 = f.body->m_nodes[tets[t][3]].m_x - x0;
    if (!(e1.dot(e2.cross(e3)) > 0.05 * 6.0 * f.model.tet_rest_volumes()[t])) ++flat;
  }
  ASSERT_GT(flat, 0);
  ASSERT_LT(flat, static_cast<int>(tets.size()));
  for (const Elasticity elasticity : {Elasticity::Tet, Elasticity::NodalBlend}) {
  SCOPED_TRACE(elasticity == Elasticity::Tet ? "per tet" : "nodal");
  NeoHookeanForce vector(f.model, 9000.0, 20000.0, 0.01, elasticity), portable(f.model, 9000.0, 20000.0, 0.01, elasticity);
  portable.set_simd(false);
  for (NeoHookeanForce* nh : {&vector, &portable}) {
    nh->addSoftBody(f.body.get());
    nh->assemble_damping();
  }
  ASSERT_EQ(vector.has_node_damping(), elasticity == Elasticity::NodalBlend);
  ASSERT_EQ(vector.damping_blocks().size(), portable.damping_blocks().size());
  for (size_t k = 0; k < vector.damping_blocks().size(); ++k)
    for (int q = 0; q < 12; ++q) ASSERT_EQ(vector.damping_blocks()[k][q], portable.damping_blocks()[k][q]) << k << " " << q;
  TV fv = f.zeros(), fp = f.zeros();
  vector.addScaledExplicitForce(0.7, fv);
  portable.addScaledExplicitForce(0.7, fp);
  for (int i = 0; i < f.n; ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(fv[i][c], fp[i][c]) << i << " " << c;
  EXPECT_GT(max_abs(fv), 0);
  TV v = f.zeros(), dv = f.zeros(), dp = f.zeros();
  for (int i = 0; i < f.n; ++i) v[i] = btVector3(std::sin(i), std::cos(3.0 * i), 0.1 * i);
  vector.addScaledDampingForceDifferential(0.3, v, dv);
  portable.addScaledDampingForceDifferential(0.3, v, dp);
  for (int i = 0; i < f.n; ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(dv[i][c], dp[i][c]) << i << " " << c;
  EXPECT_GT(max_abs(dv), 0);
  }
  if (!MassDampingProduct::simd_available()) GTEST_SKIP() << "no AVX on this CPU: only the portable path ran";
}

TEST(MassDampingProduct, VectorPathGivesTheSameBitsAsThePortableOne) {
  Fixture f;
  NeoHookeanForce nh(f.model, 9000.0, 20000.0, 0.01);
  nh.addSoftBody(f.body.get());
  nh.assemble_damping();
  MassDampingProduct product;
  product.update(nh.damping_rows());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> r(-1, 1);
  const double dt = 1.0 / 240;
  // Twice: the second time after moving the nodes and re-assembling, so a stale copy would show.
  for (int round = 0; round < 2; ++round) {
    if (round == 1) {
      for (int i = 0; i < f.n; ++i) f.body->m_nodes[i].m_x += btVector3(0.01 * r(rng), 0.01 * r(rng), 0.01 * r(rng));
      nh.assemble_damping();
      product.update(nh.damping_rows());
    }
    TV x = f.zeros(), portable = f.zeros(), vector = f.zeros();
    for (int i = 0; i < f.n; ++i) x[i] = btVector3(r(rng), 1e-3 * r(rng), 1e3 * r(rng));
    product.apply(f.model.node_masses().data(), dt, x, portable, false);
    product.apply(f.model.node_masses().data(), dt, x, vector, true);
    // Against the definition, and bit for bit between the paths (on a CPU without AVX both are the
    // portable path).
    TV expected = f.zeros();
    nh.addScaledDampingForceDifferential(-dt, x, expected);
    for (int i = 0; i < f.n; ++i) {
      const btVector3 want = f.model.node_masses()[i] * x[i] + expected[i];
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(portable[i][c], want[c], 1e-9 * (std::abs(want[c]) + 1)) << "round " << round;
        EXPECT_EQ(portable[i][c], vector[i][c]) << "round " << round << " node " << i << " component " << c;
      }
    }
  }
  if (!MassDampingProduct::simd_available()) GTEST_SKIP() << "no AVX on this CPU: only the portable path ran";
}

TEST(MuscleForce, EqualAndOppositeWithNoTorque) {
  Fixture f;
  MuscleForce muscles(f.model, 150.0, 0.3);
  muscles.addSoftBody(f.body.get());
  std::vector<char> active(f.model.muscles().size(), 1);
  active[2] = 0;
  muscles.set_active(active);
  TV force = f.zeros();
  muscles.addScaledExplicitForce(1.0, force);
  btVector3 net(0, 0, 0), torque(0, 0, 0);
  for (int i = 0; i < f.n; ++i) {
    net += force[i];
    torque += f.body->m_nodes[i].m_x.cross(force[i]);
  }
  EXPECT_LT(net.length(), 1e-10);
  EXPECT_LT(torque.length(), 1e-9);
  EXPECT_GT(max_abs(force), 1.0);
  // Each end's force sums to the muscle force.
  const MuscleEnd& end = f.model.muscles()[0].ends[0];
  muscles.set_active(std::vector<char>{1, 0, 0, 0, 0, 0, 0, 0});
  TV one = f.zeros();
  muscles.addScaledExplicitForce(1.0, one);
  btVector3 sum(0, 0, 0);
  for (int i : end.nodes) sum += one[i];
  EXPECT_NEAR(sum.length(), 150.0, 1e-9);
}

// A calibrated muscle pulls with the force times its strength scale at the material's Poisson
// ratio (the quadratic through the three calibrated values).
TEST(MuscleForce, ScaledByTheCalibrationAtThePoissonRatio) {
  Fixture f;
  std::vector<Muscle> calibrated = f.robot.muscles;
  calibrated[0].strength_scale = {0.5, 0.75, 2.0};
  const SoftBodyModel model(f.robot.mesh, calibrated);
  for (const double nu : {0.0, 0.25, 0.45, 0.1}) {
    MuscleForce muscles(model, 100.0, nu);
    muscles.addSoftBody(f.body.get());
    std::vector<char> active(model.muscles().size(), 0);
    active[0] = 1;
    muscles.set_active(active);
    TV one = f.zeros();
    muscles.addScaledExplicitForce(1.0, one);
    btVector3 sum(0, 0, 0);
    for (int i : model.muscles()[0].ends[0].nodes) sum += one[i];
    const double expected = nu == 0.0 ? 50.0 : nu == 0.25 ? 75.0 : nu == 0.45 ? 200.0 : 100.0 * strength_scale_at(calibrated[0].strength_scale, nu);
    EXPECT_NEAR(sum.length(), expected, 1e-9) << nu;
  }
  // The quadratic reproduces a scale linear in nu exactly.
  EXPECT_NEAR(strength_scale_at({1.0, 1.5, 1.9}, 0.1), 1.2, 1e-12);
  // Beyond 0.45 the value at 0.45; a quadratic that would go negative gives the smallest value.
  EXPECT_EQ(strength_scale_at({1.0, 1.5, 1.9}, 0.49), 1.9);
  EXPECT_NEAR(strength_scale_at({0.5, 0.75, 2.0}, 0.1), 0.425, 1e-12);  // the quadratic, below 0.5 there
  EXPECT_EQ(strength_scale_at({1.0, 0.01, 2.0}, 0.15), 0.01);           // the quadratic is -0.058 there
}
