#include "softgait/evolve/modes.h"

#include <Eigen/Dense>
#include <cmath>
#include <string>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include "bullet_forces.h"
#pragma GCC diagnostic pop
#include "softgait/error.h"
#include "softgait/neo_hookean.h"

namespace softgait::evolve {

std::vector<RestMode> rest_modes(const SoftBodyModel& model, const Material& material, Elasticity elasticity, int count) {
  const int nv = model.vertex_count(), n = 3 * nv;
  if (nv > kMaxModalVertices)
    throw Error("vibration modes: the mesh has " + std::to_string(nv) + " vertices (expected at most " +
                std::to_string(kMaxModalVertices) + ")");
  if (count < 1 || count > n - 6)
    throw Error("vibration modes: " + std::to_string(count) + " modes asked (expected 1 to " + std::to_string(n - 6) + ")");
  validate(material);

  // The body at rest, its elastic force and damping as the simulation makes them.
  btSoftBodyWorldInfo info;
  const std::unique_ptr<btSoftBody> body = detail::make_soft_body(model, &info);
  for (int i = 0; i < nv; ++i) body->m_nodes[i].index = i;
  const NeoHookeanModuli moduli = stable_neo_hookean_moduli(material.shear_modulus, lame_lambda(material));
  detail::NeoHookeanForce force(model, moduli.mu, moduli.lambda, material.damping, elasticity);
  force.addSoftBody(body.get());
  force.assemble_damping();

  // Column j of K (elastic force = -K dx) and of C (damping force = -C v), by unit moves.
  Eigen::MatrixXd k(n, n), c(n, n);
  btAlignedObjectArray<btVector3> unit, df;
  unit.resize(nv, btVector3(0, 0, 0));
  for (int j = 0; j < n; ++j) {
    unit[j / 3][j % 3] = 1.0;
    for (int pass = 0; pass < 2; ++pass) {
      df.resize(0);
      df.resize(nv, btVector3(0, 0, 0));
      if (pass == 0)
        force.addScaledElasticForceDifferential(1.0, unit, df);
      else
        force.addScaledDampingForceDifferential(1.0, unit, df);
      Eigen::MatrixXd& out = pass == 0 ? k : c;
      for (int i = 0; i < n; ++i) out(i, j) = -df[i / 3][i % 3];
    }
    unit[j / 3][j % 3] = 0.0;
  }
  // Symmetric form M^-1/2 K M^-1/2 (K is symmetric to rounding).
  Eigen::VectorXd mass(n), w(n);
  for (int i = 0; i < n; ++i) mass(i) = model.node_masses()[i / 3];
  w = mass.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd a = w.asDiagonal() * (0.5 * (k + k.transpose())) * w.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(a);
  if (eig.info() != Eigen::Success) throw Error("vibration modes: the eigenproblem did not converge");
  // The six lowest are the free body's rigid motions (zero to rounding).
  std::vector<RestMode> modes;
  for (int i = 6; i < 6 + count; ++i) {
    const double omega = std::sqrt(std::max(0.0, eig.eigenvalues()(i)));
    const Eigen::VectorXd phi = w.asDiagonal() * eig.eigenvectors().col(i);
    RestMode mode;
    mode.frequency_hz = omega / (2.0 * M_PI);
    mode.damping_ratio = phi.dot(c * phi) / (2.0 * omega * phi.dot(mass.asDiagonal() * phi));
    modes.push_back(mode);
  }
  return modes;
}

}  // namespace softgait::evolve
