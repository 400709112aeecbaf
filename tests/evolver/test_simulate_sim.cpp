// issue #4's correctness checks of the evolver's simulation, on the voxel test quadruped.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include <unistd.h>

#include "sim_test_util.h"
#include "softgait/error.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

const SoftBodyModel& quadruped(int divisions) {
  static std::unique_ptr<SoftBodyModel> models[5];  // built on first use, before any thread starts
  if (!models[divisions]) {
    const VoxelRobot robot = voxel_quadruped(divisions);
    models[divisions] = std::make_unique<SoftBodyModel>(robot.mesh, robot.muscles);
  }
  return *models[divisions];
}

std::vector<MuscleWave> muscles_off(const SoftBodyModel& m) { return std::vector<MuscleWave>(m.muscles().size(), {1.0, 0.0, 0.0}); }

}  // namespace

TEST(Simulate, MuscleWaveIsASquareWave) {
  const MuscleWave w{2.0, 0.25, 0.5};
  EXPECT_FALSE(muscle_active(w, 0.49));
  EXPECT_TRUE(muscle_active(w, 0.5));
  EXPECT_TRUE(muscle_active(w, 0.99));
  EXPECT_FALSE(muscle_active(w, 1.0));
  EXPECT_TRUE(muscle_active(w, 2.6));
  EXPECT_TRUE(muscle_active(w, -1.4));
  EXPECT_FALSE(muscle_active({1.0, 0.0, 0.0}, 0.0));
  EXPECT_TRUE(muscle_active({1.0, 1.0, 0.0}, 0.7));
}

// Zero gravity, no ground, every muscle firing (the travelling wave): muscle forces and the
// current-frame damping are internal, so the centre of mass must stay and the body must not spin.
// Per tet: the softer nodal body turns further by changing shape, with no angular momentum
// (NodalElasticityIsStableAndConservesMomentum checks that).
TEST(Simulate, MomentumIsConservedUnderMuscles) {
  for (const LinearSolve linear : {LinearSolve::Direct, LinearSolve::Cg}) {
    const std::string name = linear == LinearSolve::Cg ? "cg" : "direct";
    SCOPED_TRACE(name);
    const SoftBodyModel& model = quadruped(1);
    SimSettings s = voxel_settings();
    s.gravity = false;
    s.ground = false;
    s.steps = 2400;
    s.solver.linear = linear;
    s.elasticity = Elasticity::Tet;
    double max_angle = 0;
    const SimResult r = simulate(model, Material{}, quadruped_travelling_wave(0.5), s, [&](long, const std::vector<Vec3>& x) {
      max_angle = std::max(max_angle, rotation_angle_deg(model, x));
    });
    ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
    const double drift = norm(r.com_end - r.com_start);
    RecordProperty(name + "_com_drift_m", std::to_string(drift));
    RecordProperty(name + "_max_rotation_deg", std::to_string(max_angle));
    EXPECT_LT(drift, 0.01);
    EXPECT_LT(max_angle, 3.0);
    EXPECT_EQ(r.cap_fraction, 0.0);
    // The muscles did deform the body (the check is not vacuous).
    double max_change = 0;
    for (int k = 0; k < 8; ++k) {
      const double change = muscle_length(model, k, r.final_positions) - model.muscles()[k].rest_length;
      max_change = std::max(max_change, std::abs(change));
    }
    EXPECT_GT(max_change, 0.005);
    EXPECT_EQ(r.direct, linear == LinearSolve::Direct);
  }
}

// Resting on the ground with muscles off for 8000 steps, the body must not creep.
TEST(Simulate, NoCreepAtRest) {
  const SoftBodyModel& model = quadruped(1);
  SimSettings s = voxel_settings();
  s.steps = 8000;
  const SimResult r = simulate(model, Material{}, muscles_off(model), s);
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  const Vec3 d = r.com_end - r.com_start;
  RecordProperty("horizontal_creep_m", std::to_string(std::hypot(d.x, d.z)));
  EXPECT_LT(std::hypot(d.x, d.z), 0.01);
  EXPECT_LT(r.distance, 0.01);
  EXPECT_LT(r.cap_fraction, 0.01);
  // It stands: its height changed by a few per cent at most (sag, and the contact margin).
  EXPECT_NEAR(r.com_end.y / r.com_start.y, 1.0, 0.05);
}

// The same material and muscles at three mesh densities (261, 712 and 1505 vertices): same
// settled height, same contraction. Two muscles on different legs fire together from t = 1.5 s.
TEST(Simulate, DensityInvariance) {
  const int kMuscles[2] = {1, 6};  // fl_back, hr_front
  std::vector<double> heights;
  std::vector<double> contractions[2];
  for (int d : {2, 3, 4}) {
    const SoftBodyModel& model = quadruped(d);
    std::vector<MuscleWave> waves = muscles_off(model);
    for (int k : kMuscles) waves[k] = {1000.0, 0.5, 1.5};
    SimSettings s = voxel_settings();
    s.steps = 180;
    double height = 0, before[2] = {0, 0};
    const SimResult r = simulate(model, Material{}, waves, s, [&](long step, const std::vector<Vec3>& x) {
      if (step == 90) {
        double y = 0;
        for (int i = 0; i < model.vertex_count(); ++i) y += model.node_masses()[i] * x[i].y;
        height = y / model.total_mass();
        for (int j = 0; j < 2; ++j) before[j] = muscle_length(model, kMuscles[j], x);
      }
    });
    ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
    heights.push_back(height);
    for (int j = 0; j < 2; ++j)
      contractions[j].push_back((before[j] - muscle_length(model, kMuscles[j], r.final_positions)) / before[j]);
  }
  auto mean = [](const std::vector<double>& v) { return (v[0] + v[1] + v[2]) / 3.0; };
  for (int i = 0; i < 3; ++i) {
    RecordProperty("height_" + std::to_string(i), std::to_string(heights[i]));
    EXPECT_NEAR(heights[i] / mean(heights), 1.0, 0.10) << "density " << i;
    for (int j = 0; j < 2; ++j) {
      RecordProperty("contraction_" + std::to_string(kMuscles[j]) + "_" + std::to_string(i), std::to_string(contractions[j][i]));
      EXPECT_NEAR(contractions[j][i] / mean(contractions[j]), 1.0, 0.15) << "muscle " << kMuscles[j] << " density " << i;
    }
  }
  for (int j = 0; j < 2; ++j) EXPECT_GT(mean(contractions[j]), 0.02);  // the muscles visibly contract
}

TEST(Simulate, DeterministicInOneProcessAndAcrossThreads) {
  for (const LinearSolve linear : {LinearSolve::Direct, LinearSolve::Cg}) {
    SCOPED_TRACE(linear == LinearSolve::Cg ? "cg" : "direct");
    const SoftBodyModel& model = quadruped(1);
    const auto gait = quadruped_travelling_wave(0.5);
    SimSettings s = voxel_settings();
    s.steps = 300;
    s.solver.linear = linear;
    const std::uint64_t first = result_hash(simulate(model, Material{}, gait, s));
    EXPECT_EQ(result_hash(simulate(model, Material{}, gait, s)), first);
    std::uint64_t hashes[2] = {0, 0};
    std::thread a([&] { hashes[0] = result_hash(simulate(model, Material{}, gait, s)); });
    std::thread b([&] { hashes[1] = result_hash(simulate(model, Material{}, gait, s)); });
    a.join();
    b.join();
    EXPECT_EQ(hashes[0], first);
    EXPECT_EQ(hashes[1], first);
    // A different input gives a different result (the hash sees the state).
    SimSettings nudged = s;
    nudged.start_offset = {1e-6, 0, 0};
    EXPECT_NE(result_hash(simulate(model, Material{}, gait, nudged)), first);
  }
}

namespace {
std::uint64_t reference_hash() {
  SimSettings s = voxel_settings();
  s.steps = 120;
  return result_hash(simulate(quadruped(1), Material{}, quadruped_travelling_wave(0.5), s));
}
}  // namespace

// Helper run by the next test in child processes: prints the reference hash.
TEST(Simulate, PrintHashForChildProcess) {
  if (!std::getenv("SOFTGAIT_SIM_PRINT_HASH")) GTEST_SKIP() << "run only as a child of DeterministicAcrossProcesses";
  std::printf("SIMHASH %llu\n", static_cast<unsigned long long>(reference_hash()));
}

TEST(Simulate, DeterministicAcrossProcesses) {
  const std::uint64_t here = reference_hash();
  char exe[4096];
  const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  ASSERT_GT(len, 0);
  exe[len] = 0;
  const std::string command =
      std::string("SOFTGAIT_SIM_PRINT_HASH=1 '") + exe + "' --gtest_filter=Simulate.PrintHashForChildProcess 2>&1";
  for (int run = 0; run < 2; ++run) {
    FILE* p = popen(command.c_str(), "r");
    ASSERT_NE(p, nullptr);
    char line[512];
    unsigned long long child = 0;
    bool found = false;
    while (std::fgets(line, sizeof line, p))
      if (std::sscanf(line, "SIMHASH %llu", &child) == 1) found = true;
    pclose(p);
    ASSERT_TRUE(found) << "child process printed no hash";
    EXPECT_EQ(child, here);
  }
}

// Absurd settings are data, not crashes: status diverged, the documented worst fitness.
TEST(Simulate, DivergenceIsData) {
  const SoftBodyModel& model = quadruped(1);
  const auto gait = quadruped_travelling_wave(0.5);
  {
    SimSettings s = voxel_settings();
    s.dt = 1.0;
    s.substeps = 1;
    s.steps = 50;
    const SimResult r = simulate(model, Material{}, gait, s);
    EXPECT_EQ(r.status, SimStatus::Diverged);
    EXPECT_EQ(r.fitness, kDivergedFitness);
    EXPECT_FALSE(r.diverged_reason.empty());
    EXPECT_LE(r.steps_done, 50);
  }
  {
    // Stiff and damped below half the substep (material.h): explicit elasticity blows up. Stiffness
    // alone does not: the default damping holds even 1e10 Pa at 2 substeps.
    Material stiff;
    stiff.shear_modulus = 1e6;
    stiff.damping = 0.0015;
    SimSettings s = voxel_settings();
    s.max_substeps = 0;
    s.steps = 100;
    const SimResult r = simulate(model, stiff, gait, s);
    EXPECT_EQ(r.status, SimStatus::Diverged) << "distance " << r.distance;
    EXPECT_EQ(r.fitness, kDivergedFitness);
  }
  {
    Material limp;
    limp.shear_modulus = 1.0;  // cannot carry its weight: collapses onto the ground
    SimSettings s = voxel_settings();
    s.steps = 600;
    const SimResult r = simulate(model, limp, muscles_off(model), s);
    EXPECT_EQ(r.status, SimStatus::Diverged);
  }
}

// The fall rule (DivergenceLimits::max_fall_g): a centre of mass below min_com_height_ratio x its
// rest height is the body giving way, which a shorter step would not change (not retried), unless
// it fell faster than max_fall_g in its last steps: the ground only pushes, so only a blow-up falls
// faster than gravity. A free fall through a raised threshold, at 1 g, shows both sides.
TEST(Simulate, ASinkingFasterThanTheFallLimitIsNumericalAndRetried) {
  const SoftBodyModel& model = quadruped(1);
  SimSettings s = voxel_settings();
  s.steps = 60;
  s.start_offset = Vec3{0, 1.0, 0};  // 1 m above the ground
  const double rest_com = model.rest_com().y - model.rest_box().lo.y;
  s.limits.min_com_height_ratio = (rest_com + 0.6) / rest_com;  // crossed 0.4 m into the fall, at 1 g
  s.limits.max_fall_g = 2.0;
  const SimResult giving_way = simulate(model, Material{}, muscles_off(model), s);
  ASSERT_EQ(giving_way.status, SimStatus::Diverged);
  EXPECT_NE(giving_way.diverged_reason.find("centre of mass"), std::string::npos) << giving_way.diverged_reason;
  EXPECT_EQ(giving_way.diverged_reason.find("numerical"), std::string::npos) << giving_way.diverged_reason;
  EXPECT_EQ(giving_way.substeps, s.substeps) << "a body giving way is not retried";
  s.limits.max_fall_g = 0.5;  // 1 g is now faster than the limit
  const SimResult blow_up = simulate(model, Material{}, muscles_off(model), s);
  ASSERT_EQ(blow_up.status, SimStatus::Diverged);
  EXPECT_NE(blow_up.diverged_reason.find("(faster than 0.5 g: numerical)"), std::string::npos) << blow_up.diverged_reason;
  EXPECT_EQ(blow_up.substeps, s.max_substeps) << "retried up to max_substeps";
  EXPECT_GT(blow_up.discarded_steps, 0);
}

// Elasticity nodal at the default 2 substeps: on the free body under every muscle it keeps the
// centre of mass and the angular momentum (the body, softer than with per-tet elasticity, turns
// further by changing shape, as a falling cat does: the best-fit rotation is no check here), and
// it rests on the ground without creeping, as the per-tet force does. Bullet's reference force has
// no nodal form: refused.
TEST(Simulate, NodalElasticityIsStableAndConservesMomentum) {
  const SoftBodyModel& model = quadruped(1);
  for (const Elasticity e : {Elasticity::Tet, Elasticity::NodalBlend}) {
    const std::string name = to_string(e);
    SCOPED_TRACE(name);
    SimSettings s = voxel_settings();
    s.elasticity = e;
    s.gravity = false;
    s.ground = false;
    s.steps = 2400;
    // |sum m r x v| / sum m |r| |v| from consecutive steps' positions: 0 for motion without net
    // angular momentum, 1 for a rigid spin.
    std::vector<Vec3> last;
    double max_spin = 0, max_angle = 0;
    const SimResult r = simulate(model, Material{}, quadruped_travelling_wave(0.5), s, [&](long, const std::vector<Vec3>& x) {
      max_angle = std::max(max_angle, rotation_angle_deg(model, x));
      if (!last.empty()) {
        Vec3 c{}, l{};
        for (int i = 0; i < model.vertex_count(); ++i) c += x[i] * model.node_masses()[i];
        c = c / model.total_mass();
        double scale = 0;
        for (int i = 0; i < model.vertex_count(); ++i) {
          const Vec3 v = (x[i] - last[i]) / s.dt, rel = x[i] - c;
          l += cross(rel, v) * model.node_masses()[i];
          scale += model.node_masses()[i] * norm(rel) * norm(v);
        }
        if (scale > 0) max_spin = std::max(max_spin, norm(l) / scale);
      }
      last = x;
    });
    ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
    RecordProperty(name + "_max_spin", std::to_string(max_spin));
    RecordProperty(name + "_max_rotation_deg", std::to_string(max_angle));
    std::printf("%s: max angular momentum / scale %.2e, best-fit rotation up to %.2f deg\n", name.c_str(), max_spin, max_angle);
    EXPECT_EQ(r.substeps, s.substeps);
    EXPECT_LT(norm(r.com_end - r.com_start), 0.01);
    EXPECT_LT(max_spin, 0.002);  // several times what either formulation gives (recorded above)
  }
  SimSettings g = voxel_settings();
  g.elasticity = Elasticity::NodalBlend;
  g.steps = 4000;
  const SimResult rest = simulate(model, Material{}, muscles_off(model), g);
  ASSERT_EQ(rest.status, SimStatus::Ok) << rest.diverged_reason;
  EXPECT_EQ(rest.substeps, g.substeps);
  EXPECT_LT(rest.distance, 0.01);
  EXPECT_NEAR(rest.com_end.y / rest.com_start.y, 1.0, 0.05);
  g.solver.kind = SolverKind::BulletReference;
  g.steps = 1;
  EXPECT_THROW(simulate(model, Material{}, muscles_off(model), g), Error);
}

TEST(Simulate, RejectsInvalidInput) {
  const SoftBodyModel& model = quadruped(1);
  SimSettings s = voxel_settings();
  s.steps = 1;
  EXPECT_THROW(simulate(model, Material{}, {}, s), Error);
  std::vector<MuscleWave> waves = quadruped_travelling_wave(0.5);
  waves[3].period = 0;
  EXPECT_THROW(simulate(model, Material{}, waves, s), Error);
  Material m;
  m.poisson_ratio = 0.49;
  EXPECT_THROW(simulate(model, m, quadruped_travelling_wave(0.5), s), Error);
  SimSettings bad = s;
  bad.dt = std::nan("");
  EXPECT_THROW(simulate(model, Material{}, quadruped_travelling_wave(0.5), bad), Error);
}

// A muscle fired alone on the free body (no gravity, no ground) until it settles: under the
// force model it pulls with the same newtons whatever the material, so a body twice as stiff gives
// about half the contraction; under the stiffness model the pull grows with E and the contraction
// stays about the same.
TEST(Simulate, MuscleModelsScaleThePullWithTheMaterialOrNot) {
  const SoftBodyModel& model = quadruped(1);
  const int k = 1;  // fl_back
  std::vector<MuscleWave> waves = muscles_off(model);
  waves[k] = {1000.0, 0.5, 0.0};
  auto contraction = [&](MuscleModel muscle_model, double shear_modulus) {
    SimSettings s = voxel_settings();
    s.gravity = false;
    s.ground = false;
    s.steps = 240;
    s.muscles.model = muscle_model;
    s.muscles.force = 20.0;
    Material m;
    m.shear_modulus = shear_modulus;
    m.damping = 0.05;
    const SimResult r = simulate(model, m, waves, s);
    EXPECT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
    const double rest = muscle_length(model, k, model.rest_positions());
    return (rest - muscle_length(model, k, r.final_positions)) / rest;
  };
  const double soft_f = contraction(MuscleModel::Force, 1.0e4), stiff_f = contraction(MuscleModel::Force, 2.0e4);
  const double soft_s = contraction(MuscleModel::Stiffness, 1.0e4), stiff_s = contraction(MuscleModel::Stiffness, 2.0e4);
  RecordProperty("force_model_ratio", std::to_string(soft_f / stiff_f));
  RecordProperty("stiffness_model_ratio", std::to_string(soft_s / stiff_s));
  EXPECT_GT(stiff_f, 0.005);
  EXPECT_NEAR(soft_f / stiff_f, 2.0, 0.3);
  EXPECT_NEAR(soft_s / stiff_s, 1.0, 0.1);
  // muscle_pull is the force the model names.
  MuscleSettings ms;
  ms.model = MuscleModel::Force;
  ms.force = 33.0;
  EXPECT_EQ(muscle_pull(ms, Material{}), 33.0);
  ms.model = MuscleModel::Stiffness;
  EXPECT_DOUBLE_EQ(muscle_pull(ms, Material{}), ms.strength * youngs_modulus(Material{}) * ms.reference_area);
}

// The thesis's axis lock keeps the walk on the x axis (without it this gait drifts sideways).
TEST(Simulate, AxisLockKeepsTheBodyOnItsAxis) {
  const SoftBodyModel& model = quadruped(1);
  SimSettings s = voxel_settings();
  s.steps = 1200;
  s.axis_lock = true;
  const SimResult locked = simulate(model, Material{}, quadruped_travelling_wave(0.5), s);
  ASSERT_EQ(locked.status, SimStatus::Ok) << locked.diverged_reason;
  s.axis_lock = false;
  const SimResult free = simulate(model, Material{}, quadruped_travelling_wave(0.5), s);
  ASSERT_EQ(free.status, SimStatus::Ok) << free.diverged_reason;
  EXPECT_LT(std::abs(locked.com_end.z), 0.02);
  EXPECT_GT(std::abs(free.com_end.z - free.com_start.z), 2 * std::abs(locked.com_end.z - locked.com_start.z));
}
