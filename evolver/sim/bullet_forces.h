#pragma once
// Internal (Bullet-facing) forces of the evolver's simulation. Not a public header: it includes
// Bullet. Every force acts on exactly one soft body whose node i is the model's vertex i.
#include <BulletSoftBody/btDeformableLagrangianForce.h>

#include <array>
#include <memory>
#include <utility>
#include <vector>

#include "block_matvec.h"
#include "softgait/neo_hookean.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/soft_body_model.h"

namespace softgait::evolve::detail {

// Force type ids outside Bullet's enum: the world merges forces that report the same type.
inline constexpr int kNeoHookeanForceType = 100;
inline constexpr int kMuscleForceType = 101;
inline constexpr int kAxisLockForceType = 102;

/// Per tet and local node pair (0,0) (0,1) .. (3,3): the damping block a pair is added to
/// (-1 - slot when added transposed). NeoHookeanForce's assembly layout.
struct DampingPairSlots {
  std::array<int, 10> slot;
};

/// A viscous stress mu (L + L^T) + lambda tr(L) I of a velocity gradient L.
struct ViscousModuli {
  double mu = 0, lambda = 0;
};

/// A soft body whose node i is the model's vertex i, at its rest position plus `offset`, with the
/// model's lumped mass.
std::unique_ptr<btSoftBody> make_soft_body(const SoftBodyModel& model, btSoftBodyWorldInfo* info, Vec3 offset = {});

/// Stable Neo-Hookean elasticity (Smith et al. 2018, Bullet's energy) on the model's rest data,
/// plus a viscous damping stress 2 mu_d sym(L) + lambda_d tr(L) I of the velocity gradient L taken
/// in the current frame: it vanishes for any rigid motion, so it creates no net force or torque.
/// The damping is integrated as the elasticity is (damping_blocks below) and assembled once per
/// Bullet step (reinitialize); elasticity is explicit (the deformable world's explicit scheme).
///
/// The material is softgait/neo_hookean.h's (also the author's muscle calibration's), integrated
/// as `elasticity` says: Elasticity::Tet, NeoHookeanTerm::whole per tet; Elasticity::NodalBlend,
///   E = sum_t V_t blend_per_tet(F_t) + sum_n V_n blend_per_node(F_n),
/// V_n = sum_{t ∋ n} V_t / 4, F_n = sum_{t ∋ n} V_t F_t / (4 V_n), a = kNodalDeviatoricFraction
/// (softgait/elasticity.h); forces and differentials are its exact derivatives (portable code only).
/// totalElasticEnergy is E, zero at rest.
class NeoHookeanForce : public btDeformableLagrangianForce {
 public:
  /// mu, lambda: Pa (Bullet's stable-Neo-Hookean parameters); damping: s (mu_d = damping mu, ...).
  NeoHookeanForce(const SoftBodyModel& model, double mu, double lambda, double damping,
                  Elasticity elasticity = Elasticity::Tet);

  void addScaledForces(btScalar scale, TVStack& force) override;
  void addScaledExplicitForce(btScalar scale, TVStack& force) override;
  void addScaledDampingForce(btScalar scale, TVStack& force) override;
  void addScaledDampingForceDifferential(btScalar scale, const TVStack& dv, TVStack& df) override;
  void buildDampingForceDifferentialDiagonal(btScalar scale, TVStack& diagA) override;
  void addScaledElasticForceDifferential(btScalar scale, const TVStack& dx, TVStack& df) override;
  void reinitialize(bool nodeUpdated) override;
  btDeformableLagrangianForceType getForceType() override {
    return static_cast<btDeformableLagrangianForceType>(kNeoHookeanForceType);
  }
  double totalElasticEnergy(btScalar dt) override;

  /// The damping matrix C (damping force -C v), assembled at the nodes' current positions. Under
  /// Elasticity::Tet it is integrated per tet, C_tet. Under NodalBlend it is integrated as the
  /// elasticity is: C = C_part + N, C_part the per-tet share (1 - a of the deviatoric viscous
  /// stress) on the model adjacency, N the rest on each node's volume-averaged velocity gradient, a
  /// two-ring matrix applied by add_node_damping_product. C <= C_tet (node averaging only lowers
  /// a convex dissipation), and C_tet is the one-ring matrix a solver factors.
  ///
  /// C_tet as #adjacency padded blocks (model adjacency).
  const std::vector<PaddedBlock>& damping_blocks() const { return m_damp; }
  /// C_tet's rows, the rows MassDampingProduct and subtract_scaled_product read.
  BlockRows damping_rows() const {
    return {m_model.adjacency_offsets().data(), m_model.adjacency().data(), m_damp.data(), m_model.vertex_count()};
  }
  /// C's one-ring part: C_part's rows under NodalBlend, C_tet's under Tet.
  BlockRows one_ring_damping_rows() const {
    return {m_model.adjacency_offsets().data(), m_model.adjacency().data(),
            has_node_damping() ? m_damp_tet_part.data() : m_damp.data(), m_model.vertex_count()};
  }
  /// Whether C has a node part N (NodalBlend with a nonzero damping).
  bool has_node_damping() const {
    return m_elasticity == Elasticity::NodalBlend && (m_mu_damp != 0 || m_lambda_damp != 0);
  }
  /// y += scale N x (nothing without a node part).
  void add_node_damping_product(double scale, const TVStack& x, TVStack& y) const;
  /// Assemble C at the nodes' current positions m_x.
  void assemble_damping();
  /// Whether the assembly and the elastic force take their AVX path where the CPU has it (default;
  /// the same bits as the portable path, which tests compare it with).
  void set_simd(bool allow) { m_simd = allow; }

 private:
  void add_elastic(double scale, TVStack& force) const;
  // Elasticity::NodalBlend: every tet's F (m_tet_f) and every node's F_n (m_node_f) at the current
  // positions; then the nodes' stresses (m_node_p) and per tet the first Piola stress that acts on
  // its nodes (m_tet_p: its own term's plus a quarter of each of its nodes').
  void nodal_deformation() const;
  void nodal_stresses() const;
  void add_elastic_nodal(double scale, TVStack& force) const;
  double nodal_energy() const;
  void add_nodal_differential(double scale, const TVStack& dx, TVStack& df) const;
  void assemble_node_damping();
  ViscousModuli tet_viscous_part() const;
  const SoftBodyModel& m_model;
  double m_mu_damp, m_lambda_damp;
  std::vector<PaddedBlock> m_damp_tet_part;  ///< C_part (NodalBlend), else empty
  std::vector<Vec3Of<double>> m_node_gradient;  ///< per adjacency entry k of node n: h_k (assemble_node_damping)
  std::vector<double> m_node_damp_volume;  ///< per node W_n, its tets' damping-frame volumes / 4
  Elasticity m_elasticity;
  NeoHookeanTerm m_whole, m_per_tet, m_per_node;  ///< Elasticity::Tet's term; NodalBlend's two
  std::vector<double> m_node_volume;  ///< #V, V_n (NodalBlend)
  mutable std::vector<std::array<double, 9>> m_tet_f, m_node_f, m_node_p, m_tet_p;  ///< column-major 3x3 (NodalBlend)
  std::vector<PaddedBlock> m_damp;
  std::vector<DampingPairSlots> m_pair_slots;
  std::vector<double> m_rest_lanes;  ///< per group of 4 tets: Dm^-1 entries and rest volume by lane
  bool m_simd = true;
  std::vector<std::pair<int, int>> m_mirror;  ///< (block below the diagonal, its transpose above)
};

/// Muscles: while active, a muscle pulls its two ends together with equal and opposite forces of
/// magnitude `force` times the muscle's strength scale at Poisson ratio `poisson_ratio` along the
/// line between the ends' weighted centroids, each end's force spread over its nodes by weight.
/// Net force and torque are zero by construction. Explicit.
class MuscleForce : public btDeformableLagrangianForce {
 public:
  MuscleForce(const SoftBodyModel& model, double force, double poisson_ratio);
  /// One flag per muscle: which muscles pull during the next step.
  void set_active(const std::vector<char>& active) { m_active = active; }

  void addScaledForces(btScalar scale, TVStack& force) override { add(scale, force); }
  void addScaledExplicitForce(btScalar scale, TVStack& force) override { add(scale, force); }
  // A muscle has no damping, so its damping terms are zero.
  void addScaledDampingForce(btScalar, TVStack&) override {}
  void addScaledDampingForceDifferential(btScalar, const TVStack&, TVStack&) override {}
  void buildDampingForceDifferentialDiagonal(btScalar, TVStack&) override {}
  // Only the implicit scheme asks for position differentials; the simulation runs explicit.
  void addScaledElasticForceDifferential(btScalar, const TVStack&, TVStack&) override {}
  btDeformableLagrangianForceType getForceType() override {
    return static_cast<btDeformableLagrangianForceType>(kMuscleForceType);
  }

 private:
  void add(double scale, TVStack& force) const;
  const SoftBodyModel& m_model;
  std::vector<double> m_force;  ///< N, per muscle
  std::vector<char> m_active;
};

/// The thesis's axis lock: a mass-proportional spring-damper that pulls the centre of mass back to
/// z = z0, and a mass-proportional damper on the yaw rate (rotation about +y through the COM).
class AxisLockForce : public btDeformableLagrangianForce {
 public:
  AxisLockForce(const SoftBodyModel& model, double z0, double rate);
  void addScaledForces(btScalar scale, TVStack& force) override { add(scale, force); }
  void addScaledExplicitForce(btScalar scale, TVStack& force) override { add(scale, force); }
  // Applied explicitly from the step's velocities; nothing enters the implicit damping solve.
  void addScaledDampingForce(btScalar, TVStack&) override {}
  void addScaledDampingForceDifferential(btScalar, const TVStack&, TVStack&) override {}
  void buildDampingForceDifferentialDiagonal(btScalar, TVStack&) override {}
  void addScaledElasticForceDifferential(btScalar, const TVStack&, TVStack&) override {}
  btDeformableLagrangianForceType getForceType() override {
    return static_cast<btDeformableLagrangianForceType>(kAxisLockForceType);
  }

 private:
  void add(double scale, TVStack& force) const;
  const SoftBodyModel& m_model;
  double m_z0, m_rate;
};

}  // namespace softgait::evolve::detail
