#pragma once
/// One evaluation: a soft body model with a material and muscle waves, simulated in a fresh Bullet
/// deformable world, scored by how far its centre of mass travelled over the ground.
/// Deterministic: the same inputs give bitwise the same SimResult, in any thread, in any process.
#include <functional>
#include <string>
#include <vector>

#include "softgait/elasticity.h"
#include "softgait/evolve/material.h"
#include "softgait/evolve/soft_body_model.h"
#include "softgait/geometry.h"

namespace softgait::evolve {

/// A muscle's square-wave activation: high while ((t - phase) / period) mod 1 < duty.
struct MuscleWave {
  double period = 1.0;  ///< s, > 0
  double duty = 0.5;    ///< fraction of the period the muscle pulls, in [0, 1]
  double phase = 0.0;   ///< s, delay of the wave's rising edge
};
/// True when `wave` is high at time t (s).
bool muscle_active(const MuscleWave& wave, double t);

/// How a muscle's pull is set.
enum class MuscleModel {
  /// F = strength * E * reference_area (E = Young's modulus of the material): a muscle strains the
  /// body the same whatever its stiffness, so a stiffer body also pulls harder.
  Stiffness,
  /// F = force newtons whatever the material, as in the thesis: the material decides how far the
  /// body gives under the same pull.
  Force,
};

/// Muscle strength, before the bundle's per-mesh calibration (Muscle::strength_scale). The default
/// A_ref is sized for the shipped quadruped, whose legs (0.16 x 0.14 m, 0.0224 m^2) each carry
/// three muscles: one muscle strains its leg by ~5% (F / (E A_leg)); at A_ref 0.04 m^2 (200 N at
/// E 50 kPa) all three together crushed the legs (centre of mass at half height within 2-12 s on
/// every random gait tried).
struct MuscleSettings {
  MuscleModel model = MuscleModel::Stiffness;
  double strength = kDefaultMuscleStrength;      ///< dimensionless c (Stiffness)
  double reference_area = kMuscleReferenceArea;  ///< m^2, A_ref (Stiffness)
  /// N (Force). The default is what Stiffness pulls with at the default material (E 50 kPa).
  double force = kDefaultMuscleStrength * 50.0e3 * kMuscleReferenceArea;
};
/// N, the pull of one muscle (before its strength scale) under `settings` on `material`.
double muscle_pull(const MuscleSettings& settings, const Material& material);
/// "stiffness" or "force": the experiment key muscle_model.
std::string to_string(MuscleModel model);

/// How the tuned solver's elastic energy is integrated over the linear tets (the same stable
/// Neo-Hookean material either way; SolverKind::Tuned only): softgait/elasticity.h.
using softgait::Elasticity;
using softgait::to_string;

/// Which elastic force and linear solver to use.
enum class SolverKind {
  Tuned,            ///< our Neo-Hookean force, current-frame damping, Jacobi + rigid-mode-deflated CG
  BulletReference,  ///< Bullet's btDeformableNeoHookeanForce and its own CG (benchmark baseline)
};

/// How the tuned solver solves each substep's damping system (M + dt C, contacts projected).
enum class LinearSolve {
  /// Direct where a factorisation costs less than the iterations (the mesh decides: `low`,
  /// `medlow` and `med` of the shipped robot), the CG elsewhere (`high`, `max`). The default.
  Auto,
  Cg,      ///< the deflated, Jacobi-preconditioned CG to `tolerance`: bounded memory on any mesh
  Direct,  ///< a block Cholesky factorisation of the projected system, every solve
};

struct SolverSettings {
  SolverKind kind = SolverKind::Tuned;
  /// Tuned: stop when |r| <= tolerance * max(|b|, |r0|). BulletReference: Bullet's own rule.
  double tolerance = 1e-6;
  int max_iterations = 400;  ///< per solve; a solve that reaches it counts as capped
  LinearSolve linear = LinearSolve::Auto;  ///< Tuned only
};

/// When a run counts as diverged (checked after every step).
struct DivergenceLimits {
  double max_extent_ratio = 4.0;     ///< bounding-box diagonal / rest diagonal
  double max_depth_ratio = 0.25;     ///< a node deeper than this x rest height below the ground
  double min_volume_ratio = 0.3;     ///< total signed volume / rest volume
  double max_inverted_fraction = 0.01;  ///< fraction of tets with non-positive volume, tolerated indefinitely
  /// Above max_inverted_fraction for more than this many consecutive steps is diverged: a coarse
  /// CGAL mesh's millimetre slivers can flip for a few steps under a foot and recover; a tangled or
  /// collapsed body stays inverted (and fails the volume and centre-of-mass checks besides).
  long max_inverted_steps = 30;
  double max_transient_inverted_fraction = 0.05;  ///< above this fraction, diverged at once
  double min_com_height_ratio = 0.5;    ///< COM height / rest COM height (with ground only)
  /// A centre of mass below min_com_height_ratio is the body giving way (not retried), unless it
  /// fell faster than this many g in its last 10 steps: the ground only pushes, so gravity bounds
  /// a real fall, and a faster one is a numerical blow-up (retried, see max_substeps). Judged
  /// only with gravity_accel > 0; 1e9 counts every sinking centre of mass a collapse. On the
  /// shipped robot bodies giving way on `low` fell at up to 0.9 g, a blow-up on `high` at 9.6 g.
  double max_fall_g = 2.0;
  double max_speed = 100.0;          ///< m/s, any node
};

/// Who holds the body on the ground.
enum class GroundContact {
  /// Ours (the tuned solver only; the default since commit b9ba38c): a Coulomb contact on
  /// the solved velocities, whose friction at a node is limited by mu times the ground's reaction
  /// there, so a body's grip is mu times its weight on any mesh (TunedSolver::coulomb_contact_solve).
  Coulomb,
  /// Bullet's node contacts (the default before, and the untuned benchmark world's): friction
  /// limited by each contact's own velocity change, which holds a body on a slope only up to
  /// 0.80-0.90 of tan = mu on the shipped robot. A node that sank into the ground is pushed back out
  /// within one substep (error reduction 1, no split impulse), and under the tuned solver contact is
  /// tested near where a node is and held where the damping solve drives a node into the ground
  /// (TunedSolver; docs/design.md, Ground contact).
  Bullet,
};
/// "coulomb" or "bullet": the experiment key ground_contact.
std::string to_string(GroundContact contact);


/// SimSettings::steps' bounds, the one rule for a steps setting: the experiment JSON's reader (and
/// through it the CLI's --steps and Python's steps=) and simulate() both refuse a count outside
/// them, with the same words. At least one step; the cap (19 simulated days at the default dt)
/// refuses a typo's run that would never end.
inline constexpr long kMinSteps = 1;
inline constexpr long kMaxSteps = 100000000;

/// Settings of one evaluation; the defaults are the evolver's.
struct SimSettings {
  double dt = 1.0 / 60.0;  ///< s per step (muscle and record resolution)
  int substeps = 2;        ///< Bullet steps per step (2 x 1/120 s by default)
  /// Numerical blow-ups: when a run diverges for a numerical reason (anything but the centre of
  /// mass sinking, which is a body collapsing, unless it fell faster than limits.max_fall_g), run
  /// it again from the start with twice the substeps, up to this many; the result says which
  /// substeps it used. 0 (or anything below 2 x substeps): no retry. A stiff material can need a
  /// shorter step on a fine mesh than on a coarse one, and a calibrated muscle pulls harder on a
  /// coarse mesh (Muscle::strength_scale).
  int max_substeps = 16;
  long steps = 8000;  ///< in [kMinSteps, kMaxSteps]
  bool gravity = true;
  double gravity_accel = 9.81;  ///< m/s^2, along -y
  /// degrees, in [-90, 90]: the ground rises along +x at this angle, simulated in the ground's
  /// frame by gravity tilted towards -x (g sin along -x, g cos along -y), so walking +x is uphill.
  /// A body at rest on it slides once tan(slope) exceeds its grip (the friction coefficient).
  double slope_deg = 0.0;
  /// s: the ground tilts from flat to `slope_deg` at a constant rate over this time from the start (a
  /// tilting table: a body at rest starts to slide at the angle whose tangent is its grip), then
  /// stays. 0: tilted from the start.
  double slope_ramp = 0.0;
  bool ground = true;           ///< a static box whose top face is y = 0
  /// The thesis's workaround: forces that keep the centre of mass on z = 0 and stop yaw rotation.
  bool axis_lock = false;
  double axis_lock_rate = 20.0;  ///< 1/s, how fast the axis lock pulls back (spring rate^2, damper 2 rate)
  double contact_margin = 0.01;  ///< m, collision margin of the soft body's nodes
  GroundContact ground_contact = GroundContact::Coulomb;
  double sdf_voxel = 0.05;       ///< m, voxel size of Bullet's signed-distance field of the ground
  Vec3 start_offset{};           ///< m, translation of the rest shape at t = 0 (for perturbed starts)
  Elasticity elasticity = kDefaultElasticity;  ///< the tuned solver's element formulation
  MuscleSettings muscles;
  SolverSettings solver;
  DivergenceLimits limits;
};

/// A part of the simulation whose results changed with no settings key to tell them apart. Records
/// of a run under a setting it applies to (run folders' config.json, transfer checkpoints) carry
/// its revision; a record without it or of another revision than this build's (which holds since
/// the commit `since`) cannot resume or replay as it ran, and is refused in one line naming that
/// commit.
struct ModelRevision {
  const char* key;       ///< the record's key, e.g. "coulomb_contact_revision"
  int revision;          ///< this build's
  int unrecorded;        ///< the revision of a record without the key
  const char* since;     ///< the commit since which records carry this build's revision (the refusal names it)
  const char* setting;   ///< the setting it applies to, as the refusal names it
  const char* changed;   ///< what moves differently in an older record
  bool (*applies)(const SimSettings&);
};
/// The revisions that apply to a run under `sim`:
///  - coulomb_contact_revision (ground_contact "coulomb"): 3 since commit fa8379c (the ADMM's rounds
///    converge: their inner solves tighten with the rounds; before, under the nodal damping, they
///    stalled at their cap), 2 from commit e7106ae (friction solved by ADMM), 1 from commit 208e535
///    (an active set that gripped too hard), recorded since b9ba38c;
///  - nodal_damping_revision (elasticity "nodal"): 1 since it was recorded, the damping integrated
///    as the elasticity is (per tet before: coarse meshes over-damped; docs/design.md);
///  - iterated_solve_revision (linear_solver "cg" under elasticity "nodal"): 1 since commit 337e484
///    (the CG's coarse correction takes the nodal damping's node part; before, it converged to
///    another answer and the body sank). `"auto"` iterates only on meshes too large to factor
///    (the shipped robot's `max`), which its settings cannot tell: not covered.
std::vector<ModelRevision> model_revisions(const SimSettings& sim);
/// All of them, whatever the settings: the keys a record may hold.
const std::vector<ModelRevision>& all_model_revisions();

enum class SimStatus { Ok, Diverged };
/// "ok" or "diverged", as eval, transfer tables and the Python module report it.
std::string to_string(SimStatus status);

/// Fitness of a diverged run: below any distance a run can travel.
inline constexpr double kDivergedFitness = -1.0e9;

struct SimResult {
  SimStatus status = SimStatus::Ok;
  std::string diverged_reason;  ///< empty when ok, else which check failed at which step
  double fitness = 0;           ///< distance when ok, kDivergedFitness when diverged
  double distance = 0;          ///< m, horizontal (xz) COM displacement, start to end
  double heading = 0;           ///< rad, direction of that displacement: atan2(dz, dx), 0 = +x
  double path_length = 0;       ///< m, sum of per-step horizontal COM moves
  Vec3 com_start{}, com_end{};  ///< m, mass-weighted centres of mass
  long steps_done = 0;
  int substeps = 0;             ///< substeps of the run this result is from (more than asked after a retry)
  long discarded_steps = 0;     ///< steps of the attempts that blew up and were started again (0 without a retry)
  long solves = 0;              ///< linear solves (one per Bullet step)
  bool direct = false;          ///< the solves were factored (LinearSolve), not iterated
  double cap_fraction = 0;      ///< fraction of solves that hit max_iterations
  double mean_iterations = 0;   ///< CG iterations per solve
  double contact_cap_fraction = 0;  ///< Coulomb contact: fraction of solves whose rounds reached their cap
  std::vector<Vec3> final_positions;  ///< #V x 3 node positions at the end
};

/// Called after every step with the step count so far and the #V x 3 node positions, except the step
/// a run diverged at (SimResult::final_positions holds that step's positions). A retry with more
/// substeps (SimSettings::max_substeps) starts again at step 1.
using StepCallback = std::function<void(long step, const std::vector<Vec3>& positions)>;

/// Simulate `model` with `material` and one wave per muscle (waves.size() == model muscle count).
/// Throws Error for invalid inputs (wrong wave count, non-finite or out-of-range settings); a run
/// that blows up is not an error but returns status Diverged.
SimResult simulate(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                   const SimSettings& settings = {}, const StepCallback& on_step = {});

/// The physics engine simulate() runs on, e.g. "Bullet 3.24, double precision" (for --version).
std::string physics_version();

/// Throws the Error simulate() would throw for settings that `model` cannot run whatever the
/// genome: so far `"linear_solver": "direct"` on a mesh too large to factor. Lets a run refuse
/// them before its first evaluation.
void check_solver_settings(const SoftBodyModel& model, const SimSettings& settings);

}  // namespace softgait::evolve
