#include "deformable_solvers.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>

#include "softgait/error.h"

namespace softgait::evolve::detail {
namespace {

// Deflating every iteration's direction (DEF1) as well as the start and end makes no measurable
// difference to iteration counts here (rigid modes are not the slow ones of M + dt C) and costs
// 12 vector passes per iteration: off.
constexpr bool kDeflateEachIteration = false;

// LinearSolve::Auto factors when one factorisation takes at most this many 3x3 block updates per
// block of the matrix: a CG iteration costs a product (a pass over the blocks, and under the nodal
// damping one over the node part), and a solve takes 35-100 of them. On the shipped robot that
// factors `low` (3.4 updates per block), `medlow` (6.1), `med` (38.6) and `high` (211): under the
// per-tet damping `high` iterated (factoring was slower and took 2.4x the memory), under the nodal
// damping its Jacobi CG takes more CPU than the factor. `max` (138 million updates, above
// kDirectMaxUpdates) iterates (docs/performance.md, Factored damping solves).
constexpr long kDirectMaxUpdatesPerBlock = 256;
// The stop rule of the CG that the factor preconditions under the nodal damping (direct_solve):
// |r| <= kFactoredCgTolerance * max(|b|, |r0|), tightened to kFactoredCgReduction * |r0| (but not
// below kFactoredCgFloor * max(|b|, |r0|)) when that is smaller. The factor is exact but for the
// damping's node part, so a few iterations reach it (each takes about a decade off the residual).
// One step of a random gait on low from rest lands 5.7e-4 of the move away from the converged
// CG's at 1e-4 (6.4e-3 at 1e-3, below 1e-4 at 1e-5). The reduction is for the Coulomb contact's
// rounds, each of which starts from the last one's solution with a slightly changed rhs: at a
// fixed 1e-4 of |b| the solves' error outweighed what a round changes and the rounds stalled at
// their cap (309 / 419 / 531 of 600 substeps of a random gait on low / medlow / med), and 300 steps
// on medlow ended 7% from the converged contact's distance; relative to |r0| each round reduces
// what is left of its own change, and the rounds converge as with exact solves (12.4 rounds per
// substep on low, with the reduction as at 1e-8; 0.15-0.6 cost alike, 0.6 lands 5e-4 of the
// distance from the converged one on low in 300 steps, 0.3 within 1e-5).
constexpr double kFactoredCgTolerance = 1e-4;
constexpr double kFactoredCgReduction = 0.3;
constexpr double kFactoredCgFloor = 1e-6;
// LinearSolve::Direct refuses a mesh whose factorisation takes more updates than this, and Auto
// iterates there: the plan keeps one int per update (80 MB here, per simulation running), and
// each factorisation would take seconds.
constexpr long kDirectMaxUpdates = 20000000;

// LinearSolve::Direct on a mesh whose factorisation takes `updates` block updates.
void require_factorable(const SoftBodyModel& model, long updates) {
  if (updates > kDirectMaxUpdates)
    throw Error("simulation settings: linear_solver \"direct\": factoring this " + std::to_string(model.vertex_count()) +
                "-vertex mesh takes " + std::to_string(updates) + " block updates, expected at most " +
                std::to_string(kDirectMaxUpdates) + " (use \"auto\" or \"cg\")");
}

double dot(const NodeVectors& a, const NodeVectors& b) {
  double s = 0;
  for (int i = 0; i < a.size(); ++i) s += a[i].dot(b[i]);
  return s;
}

/// Node i's own block C_ii of the damping matrix (each node is its own neighbour in the adjacency).
const PaddedBlock& own_damping(const SoftBodyModel& model, const NeoHookeanForce& elastic, int i) {
  const auto& off = model.adjacency_offsets();
  const auto& adj = model.adjacency();
  int k = off[i];
  while (adj[k] != i) ++k;
  return elastic.damping_blocks()[k];
}

}  // namespace

TunedSolver::TunedSolver(const SoftBodyModel& model, const NeoHookeanForce& elastic, double tolerance,
                         int max_iterations, LinearSolve linear, double contact_margin,
                         bool coulomb, bool ground, double friction)
    : m_model(model),
      m_elastic(elastic),
      m_tolerance(tolerance),
      m_max_iterations(max_iterations),
      m_contact_margin(contact_margin),
      m_coulomb(coulomb),
      m_ground(ground),
      m_friction(friction) {
  if (linear == LinearSolve::Cg) return;
  m_cholesky.analyze(model.vertex_count(), model.adjacency_offsets().data(), model.adjacency().data());
  const long updates = m_cholesky.factor_updates();
  if (linear == LinearSolve::Direct) require_factorable(model, updates);
  m_direct = linear == LinearSolve::Direct ||
             (updates <= kDirectMaxUpdates && updates <= kDirectMaxUpdatesPerBlock * static_cast<long>(model.adjacency().size()));
}

void TunedSolver::project(NodeVectors& y) const {
  if (m_coulomb) {
    coulomb_project(y);
    return;
  }
  m_objective->project(y);
  for (const auto& [i, n] : m_bound_normals) y[i] -= y[i].dot(n) * n;
}

void TunedSolver::apply_system(const NodeVectors& x, NodeVectors& y) {
  apply_unprojected(x, y);
  project(y);
}

void TunedSolver::apply_unprojected(const NodeVectors& x, NodeVectors& y) {
  m_product.apply(m_model.node_masses().data(), m_solve_dt, x, y);
  m_elastic.add_node_damping_product(m_solve_dt, x, y);
  if (m_coulomb) add_tangential_penalty(x, y);
}

void TunedSolver::add_tangential_penalty(const NodeVectors& x, NodeVectors& y) const {
  for (size_t i = 0; i < m_contact.size(); ++i)
    if (m_contact[i] == Contact::Held) {
      const int k = static_cast<int>(i);
      y[k] += m_penalty[i] * btVector3(x[k].getX(), 0, x[k].getZ());
    }
}

void TunedSolver::predictMotion(btScalar solverdt) {
  // Bullet's predictMotion for the explicit scheme (the only one configured), with two changes.
  // First, the explicit velocity v* is kept: predictDeformableMotion scales a node faster than the
  // body's size per substep back to that speed, but v* carries the explicit elastic impulse that
  // the damping solve takes back, and the clamp took momentum with it (a node above 163 m/s on
  // medlow at 2 substeps: 3.4 mm of zero-g drift in 300 steps; docs/journal/2026-12-24-performance-measurements.md).
  applyExplicitForce();
  btSoftBody* psb = m_softBodies[0];
  const int n = psb->m_nodes.size();
  m_explicit_v.resize(n);
  for (int i = 0; i < n; ++i) m_explicit_v[i] = psb->m_nodes[i].m_v;
  psb->m_nodeRigidContacts.resize(0);
  psb->m_faceRigidContacts.resize(0);
  psb->m_faceNodeContacts.resize(0);
  psb->m_faceNodeContactsCCD.resize(0);
  // Bullet refits the node tree's boxes to x .. x + dt v at the end of predictDeformableMotion;
  // the refit below recomputes every box from scratch, so that first one is skipped: with no root
  // updateNodeTree does nothing, and nothing else there reads the tree (its bounds come from the
  // nodes). The tree itself is untouched.
  btDbvtNode* const root = psb->m_ndbvt.m_root;
  psb->m_ndbvt.m_root = nullptr;
  predictDeformableMotion(psb, solverdt);
  psb->m_ndbvt.m_root = root;
  if (m_coulomb) {  // Bullet has no contacts to find: the ground is coulomb_contact_solve's
    for (int i = 0; i < n; ++i) psb->m_nodes[i].m_v = m_explicit_v[i];
    return;
  }
  // Second, the contact test. Bullet tests each node at x + dt v*, most of which the damping solve
  // takes back: a foot pressed into the ground was tested 4 cm above it, found free, and sank
  // (docs/design.md, Ground contact). Test instead at the current position, moved along the last
  // velocity when that approaches the ground (the only obstacle, normal +y), and a tenth of the
  // margin lower, so that a node resting on the margin does not flicker in and out of contact.
  // The node tree's boxes span x to x + dt v: for the update, v is the move to the test position.
  for (int i = 0; i < n; ++i) {
    btSoftBody::Node& node = psb->m_nodes[i];
    node.m_q = node.m_x;
    node.m_q.setY(node.m_x.getY() + std::min(node.m_vn.getY(), btScalar(0)) * solverdt - 0.1 * m_contact_margin);
    node.m_v = (node.m_q - node.m_x) / solverdt;
  }
  psb->updateNodeTree(true, true);
  for (int i = 0; i < n; ++i) psb->m_nodes[i].m_v = m_explicit_v[i];  // (drag is 0: simulate.cpp)
}

void TunedSolver::solveDeformableConstraints(btScalar solverdt) {
  // The explicit scheme with projection (the only one the simulation configures): the rhs is the
  // dt-scaled damping force at v*, plus dynamic friction; dv starts at the contact solve's values.
  m_solve_dt = solverdt;
  m_product.update(m_elastic.one_ring_damping_rows());
  m_factor_current = m_residual_kept = m_residual_given = false;
  m_objective->computeResidual(solverdt, m_residual);
  if (m_coulomb) {
    const int it = coulomb_contact_solve(solverdt);
    ++m_stats.solves;
    m_stats.iterations += it;
    if (!m_converged) ++m_stats.capped;
    updateVelocity();
    return;
  }
  m_objective->applyDynamicFriction(m_residual);
  m_bound_normals.clear();
  int it = solve_system(m_dv, m_residual);
  it += bind_penetrating_contacts(solverdt);
  ++m_stats.solves;
  m_stats.iterations += it;
  if (!m_converged) ++m_stats.capped;
  updateVelocity();
}

int TunedSolver::bind_penetrating_contacts(double dt) {
  // Bullet's contact solve runs before the damping solve and binds a contact only where the node's
  // velocity then (v*, with the explicit impulse) approaches the ground. The damping solve can still
  // drive an unbound contact node into it (a foot whose v* was 6 m/s up left at 2 m/s down). Bind
  // each such node's normal at the velocity Bullet's contact solve gives a bound contact and solve
  // again, until none is left. With the penetration p (the distance beyond the margin, negative
  // inside): the normal velocity -(max(p, 0) + (split impulse ? 0 : erp p)) / dt, i.e. a node
  // above the margin may close the gap, one inside is pushed out. Tangentially a node bound here
  // is free for this substep: Bullet's friction is decided in its contact solve.
  constexpr int kMaxRounds = 4;
  const auto& per_body = m_objective->m_projection.m_nodeRigidConstraints;
  if (per_body.size() == 0) return 0;
  const auto& contacts = per_body[0];
  const btSoftBody* psb = m_softBodies[0];
  m_bound.assign(m_model.vertex_count(), 0);
  int iterations = 0;
  for (int round = 0; round < kMaxRounds; ++round) {
    int added = 0;
    for (int j = 0; j < contacts.size(); ++j) {
      const btDeformableNodeRigidContactConstraint& c = contacts[j];
      const int i = static_cast<int>(c.m_node - &psb->m_nodes[0]);
      if (c.m_binding || m_bound[i]) continue;
      const btContactSolverInfo& info = *c.m_infoGlobal;
      const double p = c.m_penetration;
      const double target = -(std::max(p, 0.0) + (info.m_splitImpulse ? 0.0 : p * info.m_deformable_erp)) / dt;
      const btVector3& normal = c.m_normal;
      const double vn = (m_backupVelocity[i] + m_dv[i]).dot(normal);
      if (!(vn < target)) continue;
      m_bound[i] = 1;
      m_bound_normals.emplace_back(i, normal);
      m_dv[i] += (target - vn) * normal;
      ++added;
    }
    if (!added) break;
    iterations += solve_system(m_dv, m_residual);
  }
  return iterations;
}

void TunedSolver::coulomb_project(NodeVectors& y) const {
  for (size_t i = 0; i < m_contact.size(); ++i)
    if (m_contact[i] == Contact::Held) y[static_cast<int>(i)].setY(0);
}

int TunedSolver::coulomb_contact_solve(double dt) {
  // The ground y = 0 as a Coulomb contact on the solved velocities. A node is free or held. A held
  // node's normal velocity is fixed at the target that brings it to the margin by the end of the
  // substep (one inside it is pushed out as position only: the split velocity below), and the
  // ground gives it a tangential friction impulse f. Its normal impulse lambda_n is the residual
  // (M + dt C) dv - rhs: the ground's reaction to everything the substep applies (gravity,
  // elasticity, muscles, damping), so a body's grip is mu times its weight whatever the number of
  // its nodes on the ground.
  //
  // With the normals fixed, Coulomb's law is the minimum over the velocities of the substep's
  // quadratic (0.5 dv^T (M + dt C) dv - rhs^T dv) plus the friction's dissipation, the sum of
  // mu lambda_n |v_t| over the held nodes. It is solved by ADMM on the split v_t = u: a solve with
  // a tangential penalty rho on the held nodes (M + dt C + rho, factored once while no node is
  // held or freed), then u = the shrinkage of v_t + w by mu lambda_n / rho (0 for a node that
  // sticks), then w += v_t - u (both over-relaxed: kRelaxation); the friction impulse is f = -rho w.
  // With rho 0.3 of the node's own diagonal of M + dt C, a substep of a random gait takes 9-15
  // rounds on low to med (0.1 and 1.0 took 1.6-2.1x as many, 0.6 1.3-1.5x), where a projected
  // gradient on f took 50-200 solves (the damping couples the contact nodes stiffly). A free
  // node the solve drives below its target is held; a held node the ground would have to pull is
  // freed and not held again in this substep, so the rounds end. They stop when the split's gap |v_t - u| and the last change of u,
  // both times rho, are below kTolerance of every disc's radius mu lambda_n, or after kMaxRounds.
  // States, f and u are the next substep's first guess.
  //
  // The former active set (stick, slide, and a node stuck for the rest of the substep once its
  // slip reversed) let such a node take any tangential impulse: at mu 0.3 the shipped robot held
  // on slopes of 1.05 mu (low) to over 1.2 mu (med) (docs/journal/2026-12-24-coulomb-friction.md).
  // Tested: tilted slowly, the shipped robot holds at tan = 0.95 mu and at 1.05 mu slides as a
  // rigid block with a coefficient within 2% of mu, on every density, at mu 0.3 and 0.5
  // (QuadrupedSim.ABodyOnATilting...).
  constexpr int kMaxRounds = 64;
  constexpr double kTolerance = 1e-3;
  constexpr double kPenalty = 0.3;  // rho over the node's own diagonal (above)
  // Over-relaxation: the u and w updates take kRelaxation v_t + (1 - kRelaxation) u for v_t (Boyd
  // et al.'s ADMM, section 3.4.3), the same fixed point. 300 steps of a random gait at 1.5 took 0.69
  // / 0.71 / 0.81 of the rounds of 1.0 on low / medlow / med (1.8: 0.63 / 0.71 / 1.01).
  constexpr double kRelaxation = 1.5;
  constexpr char kReleased = 1;  // m_round_flags: freed in this substep
  const int n = m_model.vertex_count();
  const auto& mass = m_model.node_masses();
  const btSoftBody* psb = m_softBodies[0];
  if (!m_ground) m_contact.assign(n, Contact::Free);
  m_contact.resize(n, Contact::Free);
  m_round_flags.assign(n, 0);
  m_friction_impulse.resize(n, btVector3(0, 0, 0));
  m_slip.resize(n, btVector3(0, 0, 0));
  m_scaled_dual.resize(n);
  m_b = m_residual;
  m_reaction.resize(n, btVector3(0, 0, 0));
  m_penalty.resize(n);
  for (int i = 0; i < n; ++i) {
    const PaddedBlock& c = own_damping(m_model, m_elastic, i);
    m_penalty[i] = kPenalty * (mass[i] + dt * 0.5 * (c[at(0, 0)] + c[at(2, 2)]));
    m_scaled_dual[i] = m_friction_impulse[i] / -m_penalty[i];
  }
  m_factor_current = false;  // the penalty is this substep's
  auto target = [&](int i) { return -(psb->m_nodes[i].m_x.getY() - m_contact_margin) / dt; };
  int iterations = 0;
  bool pattern = true;  // the contact states changed since the last solve (the first: no last solve)
  for (int round = 0;; ++round) {
    // Where the states stand, only the held nodes' rhs changes (their dv_y is already at its
    // target, and the solve keeps it), and so does the kept residual b - A dv, by as much.
    m_residual_given = !pattern && m_residual_kept;
    for (int i = 0; i < n; ++i) {
      if (m_contact[i] != Contact::Held) {
        m_residual[i] = m_b[i];
        continue;
      }
      const btVector3 last = m_residual[i];
      const btVector3& vs = m_backupVelocity[i];
      m_dv[i].setY(target(i) - vs.getY());
      const btVector3 pull = m_slip[i] - m_scaled_dual[i] - btVector3(vs.getX(), 0, vs.getZ());
      m_residual[i] = m_b[i] + m_penalty[i] * btVector3(pull.getX(), 0, pull.getZ());
      if (m_residual_given) m_raw_residual[i] += m_residual[i] - last;
    }
    iterations += solve_system(m_dv, m_residual);
    if (!m_ground) break;
    if (round + 1 == kMaxRounds) {
      ++m_stats.contact_capped;
      break;
    }
    // The reaction (M + dt C) dv - rhs at every node (only the held ones' y is read below).
    if (m_residual_kept) {
      for (int i = 0; i < n; ++i) m_reaction[i] = -m_raw_residual[i];
    } else {
      m_product.apply(mass.data(), dt, m_dv, m_reaction);
      m_elastic.add_node_damping_product(dt, m_dv, m_reaction);
      for (int i = 0; i < n; ++i) m_reaction[i] -= m_residual[i];
    }
    pattern = false;
    bool moved = false;
    for (int i = 0; i < n; ++i) {
      Contact& c = m_contact[i];
      const btVector3 v = m_backupVelocity[i] + m_dv[i];
      if (c == Contact::Free) {
        if (!(m_round_flags[i] & kReleased) && v.getY() < target(i)) {
          c = Contact::Held;
          m_slip[i].setZero();
          m_scaled_dual[i].setZero();
          pattern = true;
        }
        continue;
      }
      const double normal = m_reaction[i].getY();
      if (!(normal > 0)) {
        c = Contact::Free;
        m_round_flags[i] |= kReleased;
        m_slip[i].setZero();
        m_scaled_dual[i].setZero();
        pattern = true;
        continue;
      }
      const double rho = m_penalty[i];
      const double limit = m_friction * normal;
      const btVector3 vt(v.getX(), 0, v.getZ());
      const btVector3 relaxed = kRelaxation * vt + (1.0 - kRelaxation) * m_slip[i];
      const btVector3 x = relaxed + m_scaled_dual[i];
      const double size = x.length();
      const btVector3 u = size > limit / rho ? x * (1.0 - limit / (rho * size)) : btVector3(0, 0, 0);
      const double gap = rho * (vt - u).length(), change = rho * (u - m_slip[i]).length();
      if (std::max(gap, change) > kTolerance * limit) moved = true;
      m_scaled_dual[i] += relaxed - u;
      m_slip[i] = u;
    }
    if (pattern)
      m_factor_current = false;
    else if (!moved)
      break;
  }
  for (int i = 0; i < n; ++i)
    m_friction_impulse[i] = m_contact[i] == Contact::Held ? -m_penalty[i] * m_scaled_dual[i] : btVector3(0, 0, 0);
  // A held node inside the margin is pushed out within the substep, but as position only
  // (Bullet's split velocity: x += dt (v + splitv), v = v* + dv - splitv), so that the push leaves
  // no upward velocity to bounce off the ground with.
  btSoftBody* body = m_softBodies[0];
  for (int i = 0; i < n; ++i) {
    const double push = m_contact[i] == Contact::Free ? 0.0 : std::max(0.0, target(i));
    body->m_nodes[i].m_splitv = btVector3(0, push, 0);
  }
  return iterations;
}

int TunedSolver::direct_solve(NodeVectors& x, const NodeVectors& b) {
  const int n = m_model.vertex_count();
  const auto& mass = m_model.node_masses();
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  const auto& blocks = m_elastic.damping_blocks();
  // The Coulomb contact solves the same matrix under the same projection again with another rhs:
  // the factor is kept (m_factor_current) until the substep or the projection changes.
  if (!m_factor_current) {
    // S_i: the projection applied to the unit vectors.
    m_projectors.resize(n);
    for (int c = 0; c < 3; ++c) {
      m_w.resize(n);
      for (int i = 0; i < n; ++i) {
        m_w[i].setZero();
        m_w[i][c] = 1.0;
      }
      project(m_w);
      for (int i = 0; i < n; ++i)
        for (int r = 0; r < 3; ++r) m_projectors[i][3 * r + c] = m_w[i][r];
    }
    m_free.resize(n);
    for (int i = 0; i < n; ++i) {
      const Block& si = m_projectors[i];
      m_free[i] = si[0] == 1 && si[4] == 1 && si[8] == 1 && si[1] == 0 && si[2] == 0 && si[3] == 0 && si[5] == 0 &&
                  si[6] == 0 && si[7] == 0;
    }
    const double dt = m_solve_dt;
    for (int i = 0; i < n; ++i) {
      const Block& si = m_projectors[i];
      for (int k = off[i]; k < off[i + 1]; ++k) {
        if (!m_cholesky.reads(k)) continue;  // the upper triangle in elimination order
        const int j = adj[k];
        const Block& sj = m_projectors[j];
        Block a;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) a[3 * r + c] = dt * blocks[k][at(r, c)];
        if (j == i) {
          a[0] += mass[i];
          a[4] += mass[i];
          a[8] += mass[i];
          if (m_coulomb && m_contact[i] == Contact::Held) {
            a[0] += m_penalty[i];
            a[8] += m_penalty[i];
          }
        }
        if (m_free[i] && m_free[j]) {
          m_cholesky.set_input(k, a);
          continue;
        }
        Block t{}, out{};
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) t[3 * r + c] = si[3 * r] * a[c] + si[3 * r + 1] * a[3 + c] + si[3 * r + 2] * a[6 + c];
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) out[3 * r + c] = t[3 * r] * sj[c] + t[3 * r + 1] * sj[3 + c] + t[3 * r + 2] * sj[6 + c];
        if (j == i)
          for (int q = 0; q < 9; ++q) out[q] += (q % 4 == 0 ? 1.0 : 0.0) - si[q];
        m_cholesky.set_input(k, out);
      }
    }
    if (!m_cholesky.factor_inputs()) {
      m_residual_kept = m_residual_given = false;
      return deflated_cg(x, b);
    }
    m_factor_current = m_coulomb;
  }
  // r = S (b - A x), delta = P^-1 r with P = S A_tet S + I - S the factored matrix (A_tet = M +
  // dt C_tet, the per-tet damping), x += S delta. Per tet A = A_tet and that is the solve. Under the
  // nodal damping A = M + dt C has a two-ring node part (NeoHookeanForce::damping_blocks) and
  // C <= C_tet: delta starts a CG on A preconditioned by P, which reaches kFactoredCgTolerance in a
  // few iterations.
  // Under the nodal damping the unprojected residual b - A x is kept beside r (m_raw_residual), or
  // given by the caller for this b and x.
  const bool nodal = m_elastic.has_node_damping();
  m_p = b;  // S b, in a buffer free here (no new allocation each solve)
  project(m_p);
  m_w_raw.resize(n);
  if (!m_residual_given) {
    apply_unprojected(x, m_w_raw);
    m_raw_residual.resize(n);
    for (int i = 0; i < n; ++i) m_raw_residual[i] = b[i] - m_w_raw[i];
  }
  m_residual_given = false;
  m_r = m_raw_residual;
  project(m_r);
  factored_preconditioner(m_r, m_delta);
  m_converged = true;
  m_residual_kept = nodal;
  if (!nodal) {
    for (int i = 0; i < n; ++i) x[i] += m_delta[i];
    return 0;
  }
  const double scale = std::max(std::sqrt(dot(m_p, m_p)), std::sqrt(dot(m_r, m_r)));
  if (!(scale > 0) || !std::isfinite(scale)) return 0;
  const double stop = std::min(kFactoredCgTolerance * scale,
                               std::max(kFactoredCgFloor * scale, kFactoredCgReduction * std::sqrt(dot(m_r, m_r))));
  if (std::sqrt(dot(m_r, m_r)) <= stop) return 0;
  m_p = m_delta;
  double rz = dot(m_r, m_delta);
  int it = 0;
  while (it < m_max_iterations) {
    apply_unprojected(m_p, m_w_raw);
    m_w = m_w_raw;
    project(m_w);
    const double pap = dot(m_p, m_w);
    if (!(pap > 0)) break;
    const double alpha = rz / pap;
    for (int i = 0; i < n; ++i) {
      x[i] += alpha * m_p[i];
      m_r[i] -= alpha * m_w[i];
      m_raw_residual[i] -= alpha * m_w_raw[i];
    }
    ++it;
    if (std::sqrt(dot(m_r, m_r)) <= stop) return it;
    factored_preconditioner(m_r, m_delta);
    const double rz_next = dot(m_r, m_delta);
    const double beta = rz_next / rz;
    rz = rz_next;
    for (int i = 0; i < n; ++i) m_p[i] = m_delta[i] + beta * m_p[i];
  }
  m_converged = it < m_max_iterations;
  return it;
}

void TunedSolver::factored_preconditioner(const NodeVectors& r, NodeVectors& z) {
  const int n = m_model.vertex_count();
  m_rhs.resize(3 * static_cast<size_t>(n));
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) m_rhs[3 * i + c] = r[i][c];
  m_cholesky.solve(m_rhs, m_sol);
  z.resize(n);
  for (int i = 0; i < n; ++i) z[i] = btVector3(m_sol[3 * i], m_sol[3 * i + 1], m_sol[3 * i + 2]);
  project(z);
}

int TunedSolver::deflated_cg(NodeVectors& x, const NodeVectors& b_in) {
  const int n = m_model.vertex_count();
  for (NodeVectors* v : {&m_r, &m_z, &m_p, &m_w, &m_delta, &m_removed}) v->resize(n, btVector3(0, 0, 0));
  build_jacobi_preconditioner();

  // The stop rule's scale: max(|b|, |r0|), the start being the contact solve's dv (b ~ 0 for a
  // resting body, so |b| alone could make the rule unreachable). No warm start from the previous
  // solve: it saves no iterations (the stiff modes that dominate dv flip sign between substeps).
  NodeVectors b = b_in;
  project(b);
  apply_system(x, m_w);
  for (int i = 0; i < n; ++i) m_r[i] = b_in[i] - m_w[i];
  project(m_r);
  const double scale = std::max(std::sqrt(dot(b, b)), std::sqrt(dot(m_r, m_r)));
  m_converged = true;
  if (!(scale > 0) || !std::isfinite(scale)) return 0;

  build_rigid_modes();
  for (int i = 0; i < n; ++i) m_delta[i].setZero();
  coarse_correction(m_r, m_delta);
  const int it = preconditioned_cg(m_tolerance * scale);
  // Final coarse correction: whatever the iteration count, W^T (b - A x) = 0, so the solve's
  // error carries no net force or torque.
  coarse_correction(m_r, m_delta);
  for (int i = 0; i < n; ++i) {
    x[i] += m_delta[i];
  }
  return it;
}

void TunedSolver::build_jacobi_preconditioner() {
  // Jacobi preconditioner of M + dt C. Not 3x3 block-Jacobi: that saves 2-3% of the iterations (at
  // 261 and 712 nodes) and costs 3x more per application.
  const int n = m_model.vertex_count();
  const auto& mass = m_model.node_masses();
  m_inv_diag.resize(n);
  for (int i = 0; i < n; ++i) {
    const PaddedBlock& c = own_damping(m_model, m_elastic, i);
    const double tr = c[at(0, 0)] + c[at(1, 1)] + c[at(2, 2)];
    m_inv_diag[i] = 1.0 / (mass[i] + m_solve_dt * tr / 3.0 +
                           (m_coulomb && m_contact[i] == Contact::Held ? 2.0 / 3.0 * m_penalty[i] : 0.0));
  }
}

void TunedSolver::build_rigid_modes() {
  // Rigid-body modes W (translations, rotations about the COM) at the positions the damping
  // matrix was assembled at, projected like every other vector; AW = S A W; E = W^T A W.
  const int n = m_model.vertex_count();
  const auto& mass = m_model.node_masses();
  const btSoftBody* psb = m_softBodies[0];
  btVector3 com(0, 0, 0);
  for (int i = 0; i < n; ++i) com += mass[i] * psb->m_nodes[i].m_x;
  com /= m_model.total_mass();
  // C annihilates unprojected rigid modes (C W = 0: the damping is frame-independent), so
  // A W_s = S (M W_s - dt C (W - W_s)), and W - W_s is non-zero only at contact nodes: a sparse
  // product for C's one-ring part instead of six full mat-vecs (symmetric: C_ij = C_ji^T), and
  // the node part's product (NeoHookeanForce::add_node_damping_product) on W - W_s. Both parts:
  // the coarse correction's residual update must be the operator's product, or the CG converges
  // its recurrence to another answer (QuadrupedSim.TheCgSettlesWhereTheFactorDoes).
  const auto& off = m_model.adjacency_offsets();
  const auto& adj = m_model.adjacency();
  const PaddedBlock* blocks = m_elastic.one_ring_damping_rows().blocks;
  for (int k = 0; k < 6; ++k) {
    m_basis[k].resize(n, btVector3(0, 0, 0));
    m_abasis[k].resize(n, btVector3(0, 0, 0));
    NodeVectors& w = m_basis[k];
    NodeVectors& aw = m_abasis[k];
    for (int i = 0; i < n; ++i) {
      btVector3 e(0, 0, 0);
      e[k % 3] = 1.0;
      w[i] = k < 3 ? e : e.cross(psb->m_nodes[i].m_x - com);
      aw[i] = w[i];  // unprojected copy, for W - W_s below
    }
    project(w);
    for (int i = 0; i < n; ++i) {
      const btVector3 d = aw[i] - w[i];
      aw[i] = mass[i] * w[i];
      m_removed[i] = d;
    }
    for (int j = 0; j < n; ++j) {
      const btVector3& d = m_removed[j];
      if (d.getX() == 0 && d.getY() == 0 && d.getZ() == 0) continue;
      for (int q = off[j]; q < off[j + 1]; ++q) {
        const auto& b = blocks[q];  // C_ji; row i of the product gets C_ji^T d
        const int i = adj[q];
        aw[i] -= m_solve_dt * btVector3(b[at(0, 0)] * d.getX() + b[at(1, 0)] * d.getY() + b[at(2, 0)] * d.getZ(),
                                        b[at(0, 1)] * d.getX() + b[at(1, 1)] * d.getY() + b[at(2, 1)] * d.getZ(),
                                        b[at(0, 2)] * d.getX() + b[at(1, 2)] * d.getY() + b[at(2, 2)] * d.getZ());
      }
    }
    m_elastic.add_node_damping_product(-m_solve_dt, m_removed, aw);
    if (m_coulomb) add_tangential_penalty(w, aw);
    project(aw);
  }
  // All 36 products W_k . AW_l in one pass over the nodes (each summed in node order, as dot()).
  double wa[6][6] = {};
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 6; ++k)
      for (int l = 0; l < 6; ++l) wa[k][l] += m_basis[k][i].dot(m_abasis[l][i]);
  Eigen::Matrix<double, 6, 6> e_mat;
  for (int k = 0; k < 6; ++k)
    for (int l = 0; l <= k; ++l) e_mat(k, l) = e_mat(l, k) = 0.5 * (wa[k][l] + wa[l][k]);
  // Pseudo-inverse: contacts can remove rigid modes entirely (their projected columns vanish).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(e_mat);
  m_e_pinv.setZero();
  const double emax = eig.eigenvalues().cwiseAbs().maxCoeff();
  for (int k = 0; k < 6; ++k) {
    const double lambda = eig.eigenvalues()(k);
    if (lambda > 1e-12 * emax) m_e_pinv += eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose() / lambda;
  }
}

// Deflation P y = y - AW E^+ W^T y keeps the iteration in the complement of the rigid modes.
void TunedSolver::deflate(NodeVectors& y) const {
  const int n = m_model.vertex_count();
  Eigen::Matrix<double, 6, 1> wy;
  for (int k = 0; k < 6; ++k) wy(k) = dot(m_basis[k], y);
  const Eigen::Matrix<double, 6, 1> c = m_e_pinv * wy;
  for (int k = 0; k < 6; ++k)
    if (c(k) != 0)
      for (int i = 0; i < n; ++i) y[i] -= c(k) * m_abasis[k][i];
}

// Coarse correction: delta += W E^+ W^T r removes the residual's rigid-mode part (r -= AW c).
void TunedSolver::coarse_correction(NodeVectors& r, NodeVectors& delta) const {
  const int n = m_model.vertex_count();
  double wr_sum[6] = {};
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 6; ++k) wr_sum[k] += m_basis[k][i].dot(r[i]);
  Eigen::Matrix<double, 6, 1> wr;
  for (int k = 0; k < 6; ++k) wr(k) = wr_sum[k];
  const Eigen::Matrix<double, 6, 1> c = m_e_pinv * wr;
  for (int k = 0; k < 6; ++k)
    if (c(k) != 0)
      for (int i = 0; i < n; ++i) {
        delta[i] += c(k) * m_basis[k][i];
        r[i] -= c(k) * m_abasis[k][i];
      }
}

// The Jacobi-preconditioned CG on the residual m_r, accumulating into m_delta, until |r| <= stop
// or m_max_iterations; returns the iterations and sets m_converged.
int TunedSolver::preconditioned_cg(double stop) {
  const int n = m_model.vertex_count();
  int it = 0;
  double rr = dot(m_r, m_r);
  if (!(rr > stop * stop)) return 0;
  m_converged = false;
  for (int i = 0; i < n; ++i) m_z[i] = m_inv_diag[i] * m_r[i];  // z = P r, P the Jacobi preconditioner
  m_p = m_z;
  double rz = dot(m_r, m_z);
  while (it < m_max_iterations) {
    ++it;
    apply_system(m_p, m_w);
    if (kDeflateEachIteration) deflate(m_w);
    const double pw = dot(m_p, m_w);
    if (!(pw > 0)) {  // no positive curvature left: round-off at convergence
      m_converged = true;
      break;
    }
    const double alpha = rz / pw;
    rr = 0;
    double rz_new = 0;
    // The update, the preconditioner and both sums in one pass (each sum in node order).
    for (int i = 0; i < n; ++i) {
      m_delta[i] += alpha * m_p[i];
      m_r[i] -= alpha * m_w[i];
      rr += m_r[i].length2();
      m_z[i] = m_inv_diag[i] * m_r[i];
      rz_new += m_r[i].dot(m_z[i]);
    }
    if (rr <= stop * stop) {
      m_converged = true;
      break;
    }
    const double beta = rz_new / rz;
    rz = rz_new;
    for (int i = 0; i < n; ++i) m_p[i] = m_z[i] + beta * m_p[i];
  }
  return it;
}

}  // namespace softgait::evolve::detail

namespace softgait::evolve {

void check_solver_settings(const SoftBodyModel& model, const SimSettings& settings) {
  if (settings.solver.kind != SolverKind::Tuned || settings.solver.linear != LinearSolve::Direct) return;
  detail::BlockCholesky cholesky;
  cholesky.analyze(model.vertex_count(), model.adjacency_offsets().data(), model.adjacency().data());
  detail::require_factorable(model, cholesky.factor_updates());
}

}  // namespace softgait::evolve
