#pragma once
// Internal: the deformable world's momentum solvers. Not a public header: it includes Bullet.
#include <BulletSoftBody/btDeformableBodySolver.h>
#include <Eigen/Core>

#include <array>
#include <utility>
#include <vector>

#include "block_cholesky.h"
#include "block_matvec.h"
#include "bullet_forces.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/soft_body_model.h"

namespace softgait::evolve::detail {

using NodeVectors = btAlignedObjectArray<btVector3>;

/// Solve statistics common to both solvers.
struct SolveStats {
  long solves = 0;
  long capped = 0;      ///< solves that reached the iteration cap without converging
  long iterations = 0;  ///< total CG iterations (a solve's repeats after binding contacts included)
  long contact_capped = 0;  ///< Coulomb contact: substeps whose rounds reached their cap
};

/// Explicit-scheme, projection-contact solve of (M + dt C) dv = rhs, either factored (a block
/// Cholesky of S (M + dt C) S + I - S, S the contact projection: exact, so it needs no deflation) or
/// with our own preconditioned CG (SimSettings::solver.linear picks; `auto` by the mesh):
///  - C is NeoHookeanForce's assembled damping matrix (one fused block mat-vec per iteration),
///  - Jacobi preconditioner 1 / (m_i + dt tr(C_ii) / 3),
///  - deflation of the six rigid-body modes (translations and rotations about the COM): whatever
///    the iteration count, the residual has no net force or torque, so an early stop cannot push
///    or spin the body,
///  - stop when |r| <= tol * max(|b|, |r0|) (Bullet's rule, relative to |b| alone, is unreachable
///    when a body rests and b ~ 0),
///  - ground contacts judged on the solved velocity rather than on Bullet's explicit prediction
///    (predictMotion and bind_penetrating_contacts below).
///  - with `coulomb` (SimSettings::ground_contact Coulomb) the ground y = 0 is ours, not Bullet's
///    (Bullet then has no contacts): coulomb_contact_solve below.
class TunedSolver : public btDeformableBodySolver {
 public:
  /// `friction`: the Coulomb coefficient of the ground (Coulomb contact only); `ground`: whether
  /// there is one.
  TunedSolver(const SoftBodyModel& model, const NeoHookeanForce& elastic, double tolerance, int max_iterations,
              LinearSolve linear, double contact_margin, bool coulomb = false,
              bool ground = false, double friction = 0);
  /// True when the damping systems are factored rather than iterated (LinearSolve).
  bool direct() const { return m_direct; }
  void predictMotion(btScalar solverdt) override;
  void solveDeformableConstraints(btScalar solverdt) override;
  const SolveStats& stats() const { return m_stats; }

 private:
  void project(NodeVectors& y) const;  // Bullet's contact projection, then the normals bound here
  void apply_system(const NodeVectors& x, NodeVectors& y);  // y = S (M + dt C) x, S = project()
  void apply_unprojected(const NodeVectors& x, NodeVectors& y);  // y = (M + dt C) x (Coulomb: + rho x_t)
  void add_tangential_penalty(const NodeVectors& x, NodeVectors& y) const;  // y += rho x_t on held nodes (Coulomb)
  int deflated_cg(NodeVectors& x, const NodeVectors& b);
  // deflated_cg's parts: the Jacobi preconditioner of M + dt C; the rigid modes W, AW and the
  // pseudo-inverse of E = W^T A W; the coarse correction; and the preconditioned CG itself.
  void build_jacobi_preconditioner();
  void build_rigid_modes();
  void deflate(NodeVectors& y) const;
  void coarse_correction(NodeVectors& r, NodeVectors& delta) const;
  int preconditioned_cg(double stop);
  // The same system, factored (under the nodal damping, a CG preconditioned by the factor of the
  // per-tet one); returns the CG's iterations (0 per tet).
  int direct_solve(NodeVectors& x, const NodeVectors& b);
  void factored_preconditioner(const NodeVectors& r, NodeVectors& z);  // z = S P^-1 r
  int solve_system(NodeVectors& x, const NodeVectors& b) { return m_direct ? direct_solve(x, b) : deflated_cg(x, b); }
  int bind_penetrating_contacts(double dt);
  int coulomb_contact_solve(double dt);
  void coulomb_project(NodeVectors& y) const;

  const SoftBodyModel& m_model;
  const NeoHookeanForce& m_elastic;
  double m_tolerance;
  int m_max_iterations;
  double m_contact_margin;
  std::vector<char> m_bound;                       ///< per node: normal bound by bind_penetrating_contacts
  std::vector<std::pair<int, btVector3>> m_bound_normals;  ///< those nodes and their contact normals
  double m_solve_dt = 0;
  bool m_converged = true;
  SolveStats m_stats;
  MassDampingProduct m_product;
  std::vector<double> m_inv_diag;
  NodeVectors m_r, m_z, m_p, m_w, m_delta, m_removed, m_explicit_v;
  std::array<NodeVectors, 6> m_basis, m_abasis;
  Eigen::Matrix<double, 6, 6> m_e_pinv;  ///< E^+ of the rigid modes (build_rigid_modes)
  bool m_direct = false;
  BlockCholesky m_cholesky;
  std::vector<Block> m_projectors;    ///< per node S_i
  std::vector<char> m_free;           ///< per node: S_i = I
  std::vector<double> m_rhs, m_sol;
  // Coulomb contact (coulomb_contact_solve): per node its state and friction impulse, kept from
  // substep to substep as the next one's first guess.
  enum class Contact : char { Free, Held };
  bool m_coulomb = false, m_ground = false;
  double m_friction = 0;
  std::vector<Contact> m_contact;
  std::vector<char> m_round_flags;  ///< per node: freed in this substep (not undone in it)
  NodeVectors m_friction_impulse, m_slip, m_scaled_dual, m_b, m_reaction;
  std::vector<double> m_penalty;  ///< per node: the ADMM penalty rho of a held node
  bool m_factor_current = false;  ///< the factor holds this substep's matrix under this projection
  // Under the nodal damping, direct_solve keeps the unprojected residual b - A x of its b and x
  // (m_residual_kept): the Coulomb rounds read the ground's reaction from it, and where neither A
  // nor S changed they add the next round's change of b to it (m_residual_given) instead of a
  // product.
  NodeVectors m_raw_residual, m_w_raw;
  bool m_residual_kept = false, m_residual_given = false;
};

/// Bullet's own solve (its CG, its stop rule and cap), counting iterations: the benchmark baseline.
class ReferenceSolver : public btDeformableBodySolver {
 public:
  ReferenceSolver(double tolerance, int max_iterations);
  void solveDeformableConstraints(btScalar solverdt) override;
  const SolveStats& stats() const { return m_stats; }

 private:
  SolveStats m_stats;
};

}  // namespace softgait::evolve::detail
