// One evaluation in a fresh btDeformableMultiBodyDynamicsWorld. Everything Bullet-related lives in
// this file, bullet_forces.* and deformable_solvers.*; nothing here is global or shared between
// calls, so concurrent evaluations (one world per thread) are independent and bitwise repeatable.
#include "softgait/evolve/simulate.h"

// Bullet's headers instantiate btAlignedObjectArray copies that trip GCC 12's maybe-uninitialized.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletSoftBody/btDeformableBodySolver.h>
#include <BulletSoftBody/btDeformableGravityForce.h>
#include <BulletSoftBody/btDeformableMultiBodyConstraintSolver.h>
#include <BulletSoftBody/btDeformableMultiBodyDynamicsWorld.h>
#include <BulletSoftBody/btDeformableNeoHookeanForce.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#pragma GCC diagnostic pop

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <sstream>

#include "bullet_forces.h"
#include "deformable_solvers.h"
#include "softgait/error.h"
#include "softgait/neo_hookean.h"

namespace softgait::evolve {

double muscle_pull(const MuscleSettings& settings, const Material& material) {
  return settings.model == MuscleModel::Force ? settings.force
                                              : settings.strength * youngs_modulus(material) * settings.reference_area;
}

std::string to_string(GroundContact contact) { return contact == GroundContact::Coulomb ? "coulomb" : "bullet"; }

const std::vector<ModelRevision>& all_model_revisions() {
  static const std::vector<ModelRevision> revisions = {
      {"coulomb_contact_revision", 3, 1, "fa8379c", "ground_contact: \"coulomb\"", "Coulomb contact",
       [](const SimSettings& sim) { return sim.ground_contact == GroundContact::Coulomb; }},
      {"nodal_damping_revision", 1, 0, "3a1f1df", "elasticity: \"nodal\"", "damping",
       [](const SimSettings& sim) { return sim.elasticity == Elasticity::NodalBlend; }},
      {"iterated_solve_revision", 1, 0, "337e484", "linear_solver: \"cg\" under elasticity: \"nodal\"",
       "iterated damping solves",
       [](const SimSettings& sim) {
         return sim.solver.linear == LinearSolve::Cg && sim.elasticity == Elasticity::NodalBlend;
       }},
  };
  return revisions;
}

std::vector<ModelRevision> model_revisions(const SimSettings& sim) {
  std::vector<ModelRevision> applying;
  for (const ModelRevision& r : all_model_revisions())
    if (r.applies(sim)) applying.push_back(r);
  return applying;
}

std::string to_string(MuscleModel model) { return model == MuscleModel::Force ? "force" : "stiffness"; }

std::string physics_version() {
  const int v = btGetVersion();
  return "Bullet " + std::to_string(v / 100) + "." + std::to_string(v % 100) + ", " +
         (sizeof(btScalar) == sizeof(double) ? "double" : "single") + " precision";
}

std::string to_string(SimStatus status) { return status == SimStatus::Ok ? "ok" : "diverged"; }

bool muscle_active(const MuscleWave& wave, double t) {
  const double x = (t - wave.phase) / wave.period;
  return x - std::floor(x) < wave.duty;
}

namespace {

// Steps over which a sinking centre of mass's fall is judged (check_state): a blow-up's fall
// peaks in its last step or two, a body giving way sinks over tens of steps.
constexpr long kFallWindowSteps = 10;

void validate(const SimSettings& s, const std::vector<MuscleWave>& waves, const SoftBodyModel& model) {
  auto fail = [](const std::string& what) { throw Error("simulation settings: " + what); };
  auto positive = [&](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) fail(std::string(name) + " must be a positive number");
  };
  positive(s.dt, "dt");
  if (s.substeps < 1 || s.substeps > 1000) fail("substeps must be in 1..1000, got " + std::to_string(s.substeps));
  if (s.max_substeps < 0 || s.max_substeps > 1000)
    fail("max_substeps must be in 0..1000, got " + std::to_string(s.max_substeps));
  if (s.steps < kMinSteps || s.steps > kMaxSteps)  // the experiment reader's words (Object::integer)
    fail("steps: expected an integer in [" + std::to_string(kMinSteps) + ", " + std::to_string(kMaxSteps) +
         "], found " + std::to_string(s.steps));
  if (!(s.gravity_accel >= 0) || !std::isfinite(s.gravity_accel)) fail("gravity_accel must be a non-negative number");
  if (!(std::abs(s.slope_deg) <= 90.0)) fail("slope_deg must be in [-90, 90]");
  if (!(s.slope_ramp >= 0) || !std::isfinite(s.slope_ramp)) fail("slope_ramp must be a non-negative number");
  positive(s.contact_margin, "contact_margin");
  positive(s.sdf_voxel, "sdf_voxel");
  if (!(s.axis_lock_rate >= 0) || !std::isfinite(s.axis_lock_rate)) fail("axis_lock_rate must be a non-negative number");
  if (!is_finite(s.start_offset)) fail("start_offset must be finite");
  if (!(s.muscles.strength >= 0) || !std::isfinite(s.muscles.strength)) fail("muscles.strength must be a non-negative number");
  if (!(s.muscles.reference_area >= 0) || !std::isfinite(s.muscles.reference_area))
    fail("muscles.reference_area must be a non-negative number");
  if (!(s.muscles.force >= 0) || !std::isfinite(s.muscles.force)) fail("muscles.force must be a non-negative number");
  positive(s.solver.tolerance, "solver.tolerance");
  if (s.solver.max_iterations < 1) fail("solver.max_iterations must be >= 1");
  if (s.elasticity != Elasticity::Tet && s.solver.kind != SolverKind::Tuned)
    fail("elasticity \"" + to_string(s.elasticity) + "\" needs the tuned solver (Bullet's reference force is per tet)");
  if (s.limits.max_inverted_steps < 0) fail("limits.max_inverted_steps must be >= 0");
  if (!(s.limits.max_fall_g >= 0)) fail("limits.max_fall_g must be a non-negative number of g");
  if (waves.size() != model.muscles().size())
    fail("got " + std::to_string(waves.size()) + " muscle waves for a model with " +
         std::to_string(model.muscles().size()) + " muscles");
  for (size_t k = 0; k < waves.size(); ++k) {
    const MuscleWave& w = waves[k];
    const std::string name = "wave " + std::to_string(k) + " (muscle \"" + model.muscles()[k].name + "\"): ";
    if (!(w.period > 0) || !std::isfinite(w.period)) fail(name + "period must be a positive number of s");
    if (!(w.duty >= 0 && w.duty <= 1)) fail(name + "duty must be in [0, 1]");
    if (!std::isfinite(w.phase)) fail(name + "phase must be finite");
  }
}

// The Bullet objects of one evaluation, destroyed in reverse order of creation.
struct World {
  std::unique_ptr<btSoftBodyRigidBodyCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btDeformableBodySolver> solver;
  std::unique_ptr<btDeformableMultiBodyConstraintSolver> constraint_solver;
  std::unique_ptr<btDeformableMultiBodyDynamicsWorld> world;
  std::unique_ptr<btBoxShape> ground_shape;
  std::unique_ptr<btRigidBody> ground;
  std::unique_ptr<btSoftBody> body;
  std::vector<std::unique_ptr<btDeformableLagrangianForce>> forces;

  ~World() {
    if (world) {
      if (body) world->removeSoftBody(body.get());
      if (ground) world->removeRigidBody(ground.get());
    }
    world.reset();
  }
};

struct Checks {
  double rest_diagonal, rest_height, com_height_ref;
};

// Empty when the state is acceptable, else why not.
// `inverted_steps` counts the consecutive steps so far with more than max_inverted_fraction of the
// tets inverted (updated here).
// `collapsed` is set when the reason is the centre of mass sinking: the body giving way, which a
// shorter time step would not change (every other reason is a numerical blow-up). `fall_g` is the
// centre of mass's largest downward acceleration over the last kFallWindowSteps steps, in g: the
// ground only pushes, so a body that gives way falls no faster than gravity; a sinking centre of
// mass that fell faster than limits.max_fall_g is a numerical blow-up, not a collapse.
std::string check_state(const SoftBodyModel& model, const btSoftBody& body, const SimSettings& s, const Checks& c,
                        Vec3 com, double fall_g, long& inverted_steps, bool& collapsed) {
  collapsed = false;
  const int n = model.vertex_count();
  const DivergenceLimits& lim = s.limits;
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  double vmax2 = 0;
  for (int i = 0; i < n; ++i) {
    const btVector3& x = body.m_nodes[i].m_x;
    const btVector3& v = body.m_nodes[i].m_v;
    if (!std::isfinite(x.getX()) || !std::isfinite(x.getY()) || !std::isfinite(x.getZ()) || !std::isfinite(v.getX()) ||
        !std::isfinite(v.getY()) || !std::isfinite(v.getZ()))
      return "non-finite position or velocity at node " + std::to_string(i);
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], double(x[d]));
      hi[d] = std::max(hi[d], double(x[d]));
    }
    vmax2 = std::max(vmax2, double(v.length2()));
  }
  std::ostringstream why;
  if (std::sqrt(vmax2) > lim.max_speed) {
    why << "node speed " << std::sqrt(vmax2) << " m/s above " << lim.max_speed;
    return why.str();
  }
  const double diag = norm(hi - lo);
  if (diag > lim.max_extent_ratio * c.rest_diagonal) {
    why << "extent " << diag << " m above " << lim.max_extent_ratio << " x rest " << c.rest_diagonal;
    return why.str();
  }
  if (s.ground && lo.y < -lim.max_depth_ratio * c.rest_height) {
    why << "node " << -lo.y << " m below the ground";
    return why.str();
  }
  double volume = 0;
  long inverted = 0;
  for (const auto& t : model.tets()) {
    const btVector3& a = body.m_nodes[t[0]].m_x;
    const double v6 = (body.m_nodes[t[1]].m_x - a).dot((body.m_nodes[t[2]].m_x - a).cross(body.m_nodes[t[3]].m_x - a));
    volume += v6 / 6.0;
    if (!(v6 > 0)) ++inverted;
  }
  if (volume < lim.min_volume_ratio * model.rest_volume()) {
    why << "volume " << volume << " m^3 below " << lim.min_volume_ratio << " x rest " << model.rest_volume();
    return why.str();
  }
  inverted_steps = inverted > lim.max_inverted_fraction * model.tet_count() ? inverted_steps + 1 : 0;
  if (inverted > lim.max_transient_inverted_fraction * model.tet_count() || inverted_steps > lim.max_inverted_steps) {
    why << inverted << " of " << model.tet_count() << " tets inverted";
    if (inverted_steps > lim.max_inverted_steps) why << " (more than " << lim.max_inverted_fraction << " for " << inverted_steps << " steps)";
    return why.str();
  }
  if (s.ground && com.y < lim.min_com_height_ratio * c.com_height_ref) {
    why << "centre of mass at height " << com.y << " m, below " << lim.min_com_height_ratio << " x rest "
        << c.com_height_ref;
    why << ", falling at up to " << fall_g << " g";
    collapsed = !(fall_g > lim.max_fall_g);
    if (!collapsed) why << " (faster than " << lim.max_fall_g << " g: numerical)";
    return why.str();
  }
  return {};
}

Vec3 centre_of_mass(const SoftBodyModel& model, const btSoftBody& body) {
  return evolve::centre_of_mass(model, [&](int i) {
    const btVector3& p = body.m_nodes[i].m_x;
    return Vec3{p.getX(), p.getY(), p.getZ()};
  });
}

}  // namespace

namespace {

// Gravity in the ground's frame at slope angle a (SimSettings::slope_deg, slope_ramp).
btVector3 tilted_gravity(const SimSettings& s, double a) {
  const double g = s.gravity ? s.gravity_accel : 0.0;
  return btVector3(-g * std::sin(a), -g * std::cos(a), 0);
}

// Bullet's deformable world of one run: its solver (ours, with `elastic` as its elastic force,
// or Bullet's own) and the ground (a box, unless the Coulomb contact is the solver's), at the
// start's `gravity`.
void make_dynamics(World& w, const SoftBodyModel& model, const Material& material, const SimSettings& s,
                   detail::NeoHookeanForce* elastic, const btVector3& gravity) {
  const bool tuned = elastic != nullptr;
  const bool coulomb = tuned && s.ground_contact == GroundContact::Coulomb;
  w.config = std::make_unique<btSoftBodyRigidBodyCollisionConfiguration>();
  w.dispatcher = std::make_unique<btCollisionDispatcher>(w.config.get());
  w.broadphase = std::make_unique<btDbvtBroadphase>();
  if (tuned) {
    w.solver = std::make_unique<detail::TunedSolver>(model, *elastic, s.solver.tolerance, s.solver.max_iterations,
                                                     s.solver.linear, s.contact_margin,
                                                     coulomb, s.ground, material.friction);
  } else {
    w.solver = std::make_unique<detail::ReferenceSolver>(s.solver.tolerance, s.solver.max_iterations);
  }
  w.constraint_solver = std::make_unique<btDeformableMultiBodyConstraintSolver>();
  w.constraint_solver->setDeformableSolver(w.solver.get());
  w.world = std::make_unique<btDeformableMultiBodyDynamicsWorld>(w.dispatcher.get(), w.broadphase.get(),
                                                                 w.constraint_solver.get(), w.config.get(), w.solver.get());
  btDeformableMultiBodyDynamicsWorld& world = *w.world;
  world.setGravity(gravity);
  world.getWorldInfo().m_gravity = gravity;
  world.getWorldInfo().m_sparsesdf.setDefaultVoxelsz(s.sdf_voxel);
  world.getWorldInfo().m_sparsesdf.Reset();
  world.setImplicit(false);
  world.setLineSearch(false);
  world.setUseProjection(true);
  // A node that sank into the ground is pushed back out within one substep (Bullet's split impulse
  // pushed it at most 0.1 m/s, so feet that muscles push down sank up to 9.9 cm on `low`).
  world.getSolverInfo().m_splitImpulse = 0;
  world.getSolverInfo().m_deformable_erp = 1.0;

  if (s.ground && !coulomb) {  // the Coulomb contact is the solver's: Bullet sees no ground
    const double half = 50.0;
    w.ground_shape = std::make_unique<btBoxShape>(btVector3(half, 1.0, half));
    btTransform t;
    t.setIdentity();
    t.setOrigin(btVector3(0, -1.0, 0));  // top face at y = 0
    btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, w.ground_shape.get());
    info.m_startWorldTransform = t;
    info.m_friction = 1.0;  // the contact's coefficient is the soft body's kDF times this
    w.ground = std::make_unique<btRigidBody>(info);
    world.addRigidBody(w.ground.get());
  }
}

// The soft body of `model` in the world, with the collision settings of a node-against-ground
// contact and the material's friction.
void add_body(World& w, const SoftBodyModel& model, const Material& material, const SimSettings& s, bool tuned) {
  btDeformableMultiBodyDynamicsWorld& world = *w.world;
  const int n = model.vertex_count();
  w.body = detail::make_soft_body(model, &world.getWorldInfo(), s.start_offset);
  btSoftBody& body = *w.body;
  // Links are never used by the forces, but Bullet builds its node tree from them (bottom-up over
  // link neighbours; without any it never terminates). One link per unique tet edge.
  {
    const auto& off = model.adjacency_offsets();
    const auto& adj = model.adjacency();
    for (int i = 0; i < n; ++i)
      for (int k = off[i]; k < off[i + 1]; ++k)
        if (adj[k] > i) body.appendLink(i, adj[k], nullptr, false);
  }
  if (!tuned) {
    // Bullet's Neo-Hookean reads its rest data and deformation scratch from the soft body's tets.
    for (const auto& t : model.tets()) body.appendTetra(t[0], t[1], t[2], t[3]);
    body.initializeDmInverse();
    btSoftBody::TetraScratch rest;
    rest.m_F.setIdentity();
    rest.m_trace = 3;
    rest.m_J = 1;
    rest.m_cofF.setIdentity();
    rest.m_corotation.setIdentity();
    body.m_tetraScratches.resize(body.m_tetras.size(), rest);
    body.m_tetraScratchesTn.resize(body.m_tetras.size(), rest);
  }
  body.getCollisionShape()->setMargin(s.contact_margin);
  body.m_cfg.collisions = btSoftBody::fCollision::SDF_RD | btSoftBody::fCollision::SDF_RDN;  // nodes vs rigid only
  body.m_cfg.kDF = material.friction;
  body.m_cfg.drag = 0;
  body.setActivationState(DISABLE_DEACTIVATION);
  body.setSelfCollision(false);
  world.addSoftBody(w.body.get());
}

// The forces the run drives: gravity (none without it) and the muscles.
struct Drivers {
  btDeformableGravityForce* gravity = nullptr;
  detail::MuscleForce* muscles = nullptr;
};

// Gravity, the elastic force (ours, `own_elastic`, moved into the world, or Bullet's), the
// muscles and the axis lock on the world's body.
Drivers add_forces(World& w, const SoftBodyModel& model, const Material& material, const SimSettings& s,
                   std::unique_ptr<detail::NeoHookeanForce> own_elastic, const NeoHookeanModuli& nh,
                   const btVector3& gravity) {
  btDeformableMultiBodyDynamicsWorld& world = *w.world;
  btSoftBody& body = *w.body;
  const bool tuned = own_elastic != nullptr;
  btDeformableGravityForce* gravity_force = nullptr;
  if (s.gravity) {
    auto owner = std::make_unique<btDeformableGravityForce>(gravity);
    gravity_force = owner.get();
    w.forces.push_back(std::move(owner));
    world.addForce(&body, gravity_force);
  }
  if (tuned) {
    world.addForce(&body, own_elastic.get());
    w.forces.push_back(std::move(own_elastic));
  } else {
    w.forces.push_back(std::make_unique<btDeformableNeoHookeanForce>(nh.mu, nh.lambda, material.damping));
    world.addForce(&body, w.forces.back().get());
  }
  auto muscle_owner = std::make_unique<detail::MuscleForce>(model, muscle_pull(s.muscles, material), material.poisson_ratio);
  detail::MuscleForce* muscles = muscle_owner.get();
  w.forces.push_back(std::move(muscle_owner));
  world.addForce(&body, muscles);
  if (s.axis_lock) {
    w.forces.push_back(std::make_unique<detail::AxisLockForce>(model, model.rest_com().z + s.start_offset.z, s.axis_lock_rate));
    world.addForce(&body, w.forces.back().get());
  }
  return {gravity_force, muscles};
}

// The result's end state, the solver's statistics and the fitness, after the last step.
void finish_result(SimResult& result, const World& w, const SimSettings& s, bool tuned, const Vec3& com) {
  const btSoftBody& body = *w.body;
  const int n = body.m_nodes.size();
  result.com_end = com;
  result.final_positions.resize(n);
  for (int i = 0; i < n; ++i) {
    const btVector3& p = body.m_nodes[i].m_x;
    result.final_positions[i] = {p.getX(), p.getY(), p.getZ()};
  }
  const detail::SolveStats stats = tuned ? static_cast<detail::TunedSolver&>(*w.solver).stats()
                                         : static_cast<detail::ReferenceSolver&>(*w.solver).stats();
  result.solves = stats.solves;
  result.direct = tuned && static_cast<detail::TunedSolver&>(*w.solver).direct();
  result.cap_fraction = stats.solves ? double(stats.capped) / double(stats.solves) : 0.0;
  result.mean_iterations = stats.solves ? double(stats.iterations) / double(stats.solves) : 0.0;
  result.contact_cap_fraction = stats.solves ? double(stats.contact_capped) / double(stats.solves) : 0.0;
  const double dx = result.com_end.x - result.com_start.x, dz = result.com_end.z - result.com_start.z;
  result.distance = std::hypot(dx, dz);
  result.heading = std::atan2(dz, dx);
  result.fitness = result.status == SimStatus::Ok ? result.distance : kDivergedFitness;
  result.substeps = s.substeps;
}

// One run at s.substeps; `collapsed` as check_state's.
SimResult simulate_once(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                        const SimSettings& s, const StepCallback& on_step, bool& collapsed) {
  collapsed = false;
  const bool tuned = s.solver.kind == SolverKind::Tuned;
  const int n = model.vertex_count();
  const double h = s.dt / s.substeps;

  // Lame parameters, mapped to the stable Neo-Hookean's so that small strains match them.
  const NeoHookeanModuli nh = stable_neo_hookean_moduli(material.shear_modulus, lame_lambda(material));
  World w;
  std::unique_ptr<detail::NeoHookeanForce> own_elastic;
  if (tuned) own_elastic = std::make_unique<detail::NeoHookeanForce>(model, nh.mu, nh.lambda, material.damping, s.elasticity);
  const double slope = s.slope_deg * (3.14159265358979323846 / 180.0);
  const btVector3 start_gravity = tilted_gravity(s, s.slope_ramp > 0 ? 0.0 : slope);  // ramped from level
  make_dynamics(w, model, material, s, own_elastic.get(), start_gravity);
  add_body(w, model, material, s, tuned);
  const Drivers drivers = add_forces(w, model, material, s, std::move(own_elastic), nh, start_gravity);
  btDeformableMultiBodyDynamicsWorld& world = *w.world;
  btSoftBody& body = *w.body;
  btDeformableGravityForce* gravity_force = drivers.gravity;
  detail::MuscleForce* muscles = drivers.muscles;

  const Checks checks{model.rest_box().diagonal(), model.rest_box().size().y,
                      model.rest_com().y - model.rest_box().lo.y};
  SimResult result;
  result.com_start = centre_of_mass(model, body);
  Vec3 com = result.com_start;
  std::vector<char> active(waves.size(), 0);
  std::vector<Vec3> positions;
  long inverted_steps = 0;
  // The centre of mass's downward accelerations over the last kFallWindowSteps steps, in g (a ring).
  std::array<double, kFallWindowSteps> fall{};
  double y_before = com.y;  // the height one step before `com` (the body starts at rest)
  for (long step = 0; step < s.steps; ++step) {
    for (int sub = 0; sub < s.substeps; ++sub) {
      const double t = double(step * s.substeps + sub) * h;
      for (size_t k = 0; k < waves.size(); ++k) active[k] = muscle_active(waves[k], t) ? 1 : 0;
      muscles->set_active(active);
      if (gravity_force && s.slope_ramp > 0 && t <= s.slope_ramp + h) {
        gravity_force->m_gravity = tilted_gravity(s, slope * std::min(1.0, t / s.slope_ramp));
        world.setGravity(gravity_force->m_gravity);
        world.getWorldInfo().m_gravity = gravity_force->m_gravity;
      }
      world.stepSimulation(h, 0);
    }
    const Vec3 prev = com;
    com = centre_of_mass(model, body);
    result.steps_done = step + 1;
    if (s.gravity_accel > 0)
      fall[static_cast<size_t>(step % kFallWindowSteps)] =
          -(com.y - 2.0 * prev.y + y_before) / (s.dt * s.dt) / s.gravity_accel;
    y_before = prev.y;
    const double fall_g = std::max(0.0, *std::max_element(fall.begin(), fall.end()));
    const std::string why = check_state(model, body, s, checks, com, fall_g, inverted_steps, collapsed);
    if (!why.empty()) {
      result.status = SimStatus::Diverged;
      result.diverged_reason = "step " + std::to_string(step + 1) + ": " + why;
      break;
    }
    result.path_length += std::hypot(com.x - prev.x, com.z - prev.z);
    if (on_step) {
      positions.resize(n);
      for (int i = 0; i < n; ++i) {
        const btVector3& p = body.m_nodes[i].m_x;
        positions[i] = {p.getX(), p.getY(), p.getZ()};
      }
      on_step(step + 1, positions);
    }
  }

  finish_result(result, w, s, tuned, com);
  return result;
}

}  // namespace

SimResult simulate(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                   const SimSettings& settings, const StepCallback& on_step) {
  validate(material);
  validate(settings, waves, model);
  SimSettings s = settings;
  long discarded = 0;
  for (;;) {
    bool collapsed = false;
    SimResult r = simulate_once(model, material, waves, s, on_step, collapsed);
    if (r.status == SimStatus::Ok || collapsed || s.substeps * 2 > s.max_substeps) {
      r.discarded_steps = discarded;
      return r;
    }
    discarded += r.steps_done;
    s.substeps *= 2;
  }
}

}  // namespace softgait::evolve
