// The evolver's simulation on the shipped robot's CGAL meshes (assets/quadruped, built into a bundle
// by the make_quadruped_bundle CTest fixture): low, medlow and med density, default material.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <unistd.h>

#include "sim_test_util.h"
#include "softgait/author/calibration.h"
#include "softgait/error.h"
#include "softgait/evolve/fidelity.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/rng.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/simulate.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

std::vector<MuscleWave> muscles_off(const SoftBodyModel& m) { return std::vector<MuscleWave>(m.muscles().size(), {1.0, 0.0, 0.0}); }

// simulate(), also giving the lowest node height (m) seen after any step.
SimResult simulate_lowest(const SoftBodyModel& model, const Material& material, const std::vector<MuscleWave>& waves,
                          const SimSettings& s, double& lowest) {
  lowest = 1e300;
  return simulate(model, material, waves, s, [&](long, const std::vector<Vec3>& x) {
    for (const Vec3& p : x) lowest = std::min(lowest, p.y);
  });
}

// The shipped robot's name of a muscle's mirror image (fl_front_l <-> fl_front_r); itself if unpaired.
std::string mirror_name(std::string name) {
  if (name.size() > 2 && name[name.size() - 2] == '_' && (name.back() == 'l' || name.back() == 'r'))
    name.back() = name.back() == 'l' ? 'r' : 'l';
  return name;
}

// The gait with each muscle's wave given to its mirror image.
Gait mirrored_gait(const SoftBodyModel& model, const Gait& gait) {
  Gait out = gait;
  for (size_t i = 0; i < model.muscles().size(); ++i)
    out[i] = gait[static_cast<size_t>(muscle_index(model, mirror_name(model.muscles()[i].name)))];
  return out;
}

}  // namespace

// On a mesh that is its own mirror image, a muscle and its mirror image have the same strength
// scales, bit for bit (the author gives the mirror its original's).
TEST(QuadrupedSim, AMuscleAndItsMirrorImageHaveTheSameStrengthScales) {
  ASSERT_TRUE(quadruped_bundle().manifest.mirrored_mesh);
  for (const Density& d : quadruped_bundle().densities) {
    int pairs = 0;
    for (const Muscle& m : d.muscles) {
      const std::string other = mirror_name(m.name);
      if (other == m.name) continue;
      const auto it = std::find_if(d.muscles.begin(), d.muscles.end(), [&](const Muscle& x) { return x.name == other; });
      ASSERT_NE(it, d.muscles.end()) << d.name << ": " << m.name;
      EXPECT_EQ(it->strength_scale, m.strength_scale) << d.name << ": " << m.name;
      ++pairs;
    }
    EXPECT_EQ(pairs, 16) << d.name;
  }
}

// Every density is meshed as a half and its mirror image (softgait-author's mesh symmetry), so a
// gait and its left-right swap move the body alike: the same distance, the path mirrored, to the
// rounding that tells the two runs apart. Measured on gaits that are not chaotic at these lengths
// (a 1e-9 m shift of the start changes their end by under 1e-6 of the distance; checked first),
// where the two agree to about 1e-13. A chaotic gait cannot show it: seed 11's end moves by 6% on
// medlow under that shift, 16 such shifts spread its distance over 1.04-1.35 m, and its mirror
// image lands among them (1.07 m). A mesh made whole (mesh_symmetry "whole") has a handedness of
// its own, and the two can travel several times apart on it.
TEST(QuadrupedSim, AGaitAndItsMirrorImageMoveTheBodyAlikeOnEveryDensity) {
  ASSERT_TRUE(quadruped_bundle().manifest.mirrored_mesh);
  for (const char* density : {"low", "medlow", "med"}) {
    const SoftBodyModel& model = quadruped_model(density);
    SimSettings settings;
    settings.steps = std::string(density) == "low" ? 1500 : std::string(density) == "medlow" ? 1000 : 400;
    for (const std::uint64_t seed : {12u, 16u}) {
      SCOPED_TRACE(testing::Message() << density << " seed " << seed);
      const Genome0 g = eval_seed_genome(model, seed);
      const SimResult a = simulate(model, g.material, g.gait, settings);
      const SimResult b = simulate(model, g.material, mirrored_gait(model, g.gait), settings);
      SimSettings nudged = settings;
      nudged.start_offset = {1e-9, 0, 0};
      const SimResult c = simulate(model, g.material, g.gait, nudged);
      ASSERT_EQ(a.status, SimStatus::Ok);
      ASSERT_EQ(b.status, SimStatus::Ok);
      EXPECT_GT(a.distance, 0.01);
      // The paths' ends, the mirrored run's reflected back (z -> -z).
      const Vec3 path_a = a.com_end - a.com_start, path_c = c.com_end - c.com_start;
      const Vec3 path_b{b.com_end.x - b.com_start.x, b.com_end.y - b.com_start.y, -(b.com_end.z - b.com_start.z)};
      RecordProperty(std::string("mirror_change_") + density + "_" + std::to_string(seed),
                     std::to_string(norm(path_b - path_a) / a.distance));
      RecordProperty(std::string("nudge_change_") + density + "_" + std::to_string(seed),
                     std::to_string(norm(path_c - path_a) / a.distance));
      ASSERT_LE(norm(path_c - path_a), 1e-6 * a.distance) << "chaotic at this length: measure on another seed";
      EXPECT_NEAR(b.distance, a.distance, 1e-6 * a.distance);
      EXPECT_LE(norm(path_b - path_a), 1e-6 * a.distance);
    }
  }
}

// With muscles off the robot settles and stays where it is: no creep, no collapse.
TEST(QuadrupedSim, NoCreepAtRest) {
  const SoftBodyModel& model = quadruped_model("low");
  SimSettings s;
  s.steps = 2000;
  const SimResult r = simulate(model, Material{}, muscles_off(model), s);
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  EXPECT_LT(r.distance, 0.01);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_NEAR(r.com_end.y / r.com_start.y, 1.0, 0.1);
}

// The ground's grip is the body's, not its nodes': on a table tilted slowly from flat (4 s) to a
// slope whose tangent is 5% below the friction coefficient the body at rest holds, 5% above it
// slides, on every density up to med (Coulomb: it slides once the downhill pull m g sin exceeds
// mu m g cos), under the Coulomb ground contact. Muscles off, default material but for the
// friction. Measured over the last second (the body's shear settles within about half a second of
// the ramp's end). A contact that lets a held node take any tangential impulse holds past mu: the
// test is what catches it (deformable_solvers.cpp, the friction solve). Not at the default mu 0.8: on a slope of 37 degrees the body tumbles forward over its
// front feet on the meshes that bend as the finest do (max, and med and high under the nodal
// element; docs/journal/2026-12-24-coulomb-friction.md), a fall, not a slide.
namespace {

// How far a rigid block slides on that table between t0 and t1: it starts once tan(slope) exceeds
// mu, then accelerates at g (sin - mu cos) (slope linear in time up to the ramp's end).
double rigid_block_slide(double mu, double slope_deg, double ramp, double t0, double t1) {
  const double g = 9.81, h = 1e-4, final_slope = slope_deg * (3.14159265358979323846 / 180.0);
  double x = 0, v = 0, x0 = 0;
  for (double t = 0; t < t1; t += h) {
    if (t < t0) x0 = x;
    const double slope = final_slope * std::min(t / ramp, 1.0);
    const double a = g * (std::sin(slope) - mu * std::cos(slope));
    if (v > 0 || a > 0) {
      v = std::max(0.0, v + a * h);
      x += v * h;
    }
  }
  return x - x0;
}

void expect_grip_is_mu_m_g(double friction) {
  Material material;
  material.friction = friction;
  // Not on high here: its 720 steps cost about two minutes; it holds and slides within these bounds
  // at mu 0.3 and 0.5 (measured: docs/journal/2026-12-25-nodal-damping.md, The solver).
  for (const char* density : {"low", "medlow", "med"}) {
    const SoftBodyModel& model = quadruped_model(density);
    for (const double ratio : {0.95, 1.05}) {
      SimSettings s;
      s.ground_contact = GroundContact::Coulomb;
      s.slope_deg = std::atan(ratio * material.friction) * (180.0 / 3.14159265358979323846);
      s.slope_ramp = 4.0;
      s.steps = 360;
      const long from = 300;  // the last second, at the final slope
      double x0 = 0;
      const SimResult r = simulate(model, material, muscles_off(model), s, [&](long step, const std::vector<Vec3>& x) {
        if (step == from) {
          double sx = 0;
          for (int i = 0; i < model.vertex_count(); ++i) sx += model.node_masses()[i] * x[i].x;
          x0 = sx / model.total_mass();
        }
      });
      ASSERT_EQ(r.status, SimStatus::Ok) << density << " at " << ratio << ": " << r.diverged_reason;
      const double moved = x0 - r.com_end.x;  // downhill is -x
      ::testing::Test::RecordProperty(std::string(density) + (ratio < 1 ? "_hold_m" : "_slide_m"), std::to_string(moved));
      if (ratio < 1) {
        EXPECT_LT(std::abs(moved), 0.005) << density << " slid at tan(slope) = " << ratio << " mu, mu " << friction;
      } else {  // and slides as a rigid block with a friction coefficient within 2% of mu would
        double lo = 0.5 * friction, hi = ratio * friction;  // the block's slide falls as its mu rises
        for (int k = 0; k < 40; ++k) {
          const double mid = 0.5 * (lo + hi);
          (rigid_block_slide(mid, s.slope_deg, s.slope_ramp, from * s.dt, s.steps * s.dt) > moved ? lo : hi) = mid;
        }
        const double effective = 0.5 * (lo + hi);
        ::testing::Test::RecordProperty(std::string(density) + "_sliding_mu", std::to_string(effective));
        EXPECT_NEAR(effective / friction, 1.0, 0.02) << density << " at tan(slope) = " << ratio << " mu, mu " << friction;
      }
    }
  }
}

}  // namespace

TEST(QuadrupedSim, ABodyOnATiltingTableSlidesAtTheFrictionCoefficientOnEveryDensity) { expect_grip_is_mu_m_g(0.5); }

TEST(QuadrupedSim, ABodyOnATiltingTableSlidesAtALowFrictionCoefficientOnEveryDensity) { expect_grip_is_mu_m_g(0.3); }

// Random gaits (the evolver's first generation) with the default material mostly run without
// diverging, and they move the robot.
TEST(QuadrupedSim, RandomGaitsMostlyDoNotDiverge) {
  const SoftBodyModel& model = quadruped_model("low");
  SimSettings s;
  s.steps = 1500;
  int ok = 0;
  double moved = 0;
  const int kSeeds = 6;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const Gait gait = eval_seed_genome(model, seed).gait;
    const SimResult r = simulate(model, Material{}, gait, s);
    RecordProperty("seed_" + std::to_string(seed), r.status == SimStatus::Ok ? std::to_string(r.distance) : r.diverged_reason);
    if (r.status != SimStatus::Ok) continue;
    ++ok;
    moved += r.distance;
    EXPECT_GT(r.com_end.y, 0.7 * r.com_start.y) << "seed " << seed;  // standing, not lying flat
    EXPECT_LT(r.cap_fraction, 0.01) << "seed " << seed;
    // The Coulomb contact's rounds converge (their inner solves tighten with the rounds: at a
    // fixed tolerance they stalled at the cap in half the substeps).
    EXPECT_LT(r.contact_cap_fraction, 0.01) << "seed " << seed;
  }
  EXPECT_GE(ok, kSeeds - 1);
  EXPECT_GT(moved / std::max(ok, 1), 0.1);  // the muscles do move the robot
}

// Random genomes (gait and properties drawn uniformly within the evolution's bounds, as in a first
// generation) are simulable with the default settings: at most one in eight diverges on low and on
// medlow. Calibrated muscles pull up to 2.2x harder on coarse meshes; the default contact (judged on
// the solved velocity) holds them at 2 substeps, and max_substeps (16) retries a run that blows up
// anyway. Bullet's contact test needed those retries even at 4 substeps (commit 5cbe0cf).
TEST(QuadrupedSim, RandomGenomesWithinBoundsRarelyDiverge) {
  for (const char* density : {"low", "medlow"}) {
    const SoftBodyModel& model = quadruped_model(density);
    SimSettings s;
    s.steps = 600;
    int diverged = 0;
    for (int seed = 1; seed <= 8; ++seed) {
      const Genome0 g = eval_seed_genome(model, static_cast<std::uint64_t>(seed));
      const SimResult r = simulate(model, g.material, g.gait, s);
      RecordProperty(std::string(density) + "_seed_" + std::to_string(seed),
                     r.status == SimStatus::Ok ? std::to_string(r.distance) : r.diverged_reason);
      if (r.status != SimStatus::Ok) ++diverged;
    }
    EXPECT_LE(diverged, 1) << density;
  }
}

// The same material and muscles at three mesh densities. Two leg muscles on different legs fire
// from t = 1.5 s; returns per density the settled centre-of-mass height (before they fire) and
// each muscle's contraction (relative shortening of its end-centroid distance) 1.5 s later.
namespace {

struct DensityRun {
  double height;
  double contraction[2];
};
std::vector<DensityRun> density_runs(const char* const names[2]) {
  std::vector<DensityRun> out;
  for (const char* density : {"low", "medlow", "med"}) {
    const SoftBodyModel& model = quadruped_model(density);
    const int ks[2] = {muscle_index(model, names[0]), muscle_index(model, names[1])};
    std::vector<MuscleWave> waves = muscles_off(model);
    for (int k : ks) waves[k] = {1000.0, 0.5, 1.5};
    SimSettings s;
    s.steps = 180;
    DensityRun run{};
    double before[2] = {0, 0};
    const SimResult r = simulate(model, Material{}, waves, s, [&](long step, const std::vector<Vec3>& x) {
      if (step == 90) {
        double y = 0;
        for (int i = 0; i < model.vertex_count(); ++i) y += model.node_masses()[i] * x[i].y;
        run.height = y / model.total_mass();
        for (int j = 0; j < 2; ++j) before[j] = muscle_length(model, ks[j], x);
      }
    });
    EXPECT_EQ(r.status, SimStatus::Ok) << density << ": " << r.diverged_reason;
    for (int j = 0; j < 2; ++j) run.contraction[j] = (before[j] - muscle_length(model, ks[j], r.final_positions)) / before[j];
    out.push_back(run);
  }
  return out;
}

const char* const kDensityMuscles[2] = {"fl_back_l", "bl_front_r"};

}  // namespace

// Settled height within +-10% of the mean across densities; every muscle visibly contracts.
TEST(QuadrupedSim, DensityInvarianceOfHeight) {
  const std::vector<DensityRun> runs = density_runs(kDensityMuscles);
  ASSERT_EQ(runs.size(), 3u);
  const double mean = (runs[0].height + runs[1].height + runs[2].height) / 3.0;
  for (int i = 0; i < 3; ++i) {
    RecordProperty("height_" + std::to_string(i), std::to_string(runs[i].height));
    EXPECT_NEAR(runs[i].height / mean, 1.0, 0.10) << "density " << i;
    for (int j = 0; j < 2; ++j) {
      RecordProperty(std::string("contraction_") + kDensityMuscles[j] + "_" + std::to_string(i), std::to_string(runs[i].contraction[j]));
      EXPECT_GT(runs[i].contraction[j], 0.01) << kDensityMuscles[j] << " density " << i;  // visibly contracts
    }
  }
}

// Each muscle, fired alone for 1.5 s on the free body (no gravity, no ground, default material),
// contracts about the same on low, medlow and med: the bundle's strength calibration
// (softgait-author) makes a muscle strain each mesh as much as the densest one, and at the default
// strength matches the coarse meshes to med in the nonlinear material. Under the nodal element (the
// default; its calibration matches at strength 0.05, half the default strength, where every leg
// muscle has a static equilibrium) every muscle stays within +-10% of its mean, inside the issue's
// +-15%. The nonlinear calibration is what holds it: the linear one alone (the only one before commit
// ff0047b) leaves a coarse mesh too stiff at 20-27% strain.
// On the ground: the next test.
TEST(QuadrupedSim, EveryMuscleContractsTheSameAtEveryDensity) {
  const char* densities[] = {"low", "medlow", "med"};
  const size_t count = quadruped_model("low").muscles().size();
  ASSERT_EQ(count, 16u);
  std::vector<std::array<double, 3>> contraction(count);
  for (int d = 0; d < 3; ++d) {
    const SoftBodyModel& model = quadruped_model(densities[d]);
    ASSERT_EQ(model.muscles().size(), count);
    for (size_t k = 0; k < count; ++k) {
      std::vector<MuscleWave> waves = muscles_off(model);
      waves[k] = {1000.0, 0.5, 0.0};
      SimSettings s;
      s.steps = 90;
      s.gravity = false;
      s.ground = false;
      const SimResult r = simulate(model, Material{}, waves, s);
      ASSERT_EQ(r.status, SimStatus::Ok) << densities[d] << " " << model.muscles()[k].name << ": " << r.diverged_reason;
      const double rest = muscle_length(model, static_cast<int>(k), model.rest_positions());
      contraction[k][d] = (rest - muscle_length(model, static_cast<int>(k), r.final_positions)) / rest;
    }
  }
  int within = 0;
  for (size_t k = 0; k < count; ++k) {
    const std::string name = quadruped_model("low").muscles()[k].name;
    const double mean = (contraction[k][0] + contraction[k][1] + contraction[k][2]) / 3.0;
    EXPECT_GT(mean, 0.01) << name;
    bool in = true;
    for (int d = 0; d < 3; ++d) {
      RecordProperty(name + "_" + densities[d], std::to_string(contraction[k][d]));
      in = in && std::abs(contraction[k][d] / mean - 1.0) <= 0.15;
      // The issue's bound is +-15%; the calibration holds +-8.4%, so a regression shows before.
      EXPECT_NEAR(contraction[k][d] / mean, 1.0, 0.1) << name << " on " << densities[d] << ": " << contraction[k][0] << " / "
                                                       << contraction[k][1] << " / " << contraction[k][2];
    }
    within += in;
  }
  RecordProperty("within_15_percent", within);
  EXPECT_EQ(within, static_cast<int>(count));
}

// On the ground too (softgait-evolve fidelity's measure: settled with muscles off, then each muscle
// fired alone, default material, friction 0.8), every muscle contracts within +-15% of its mean
// across low, medlow and med, and a muscle and its mirror image contract alike (to 0.1%: the meshes
// are mirrored, see AGaitAndItsMirrorImage...). Each contraction is recorded (RecordProperty).
TEST(QuadrupedSim, EveryMuscleContractsTheSameOnTheGroundAtEveryDensity) {
  const char* bundle = std::getenv("SOFTGAIT_QUADRUPED_BUNDLE");
  ASSERT_NE(bundle, nullptr) << "SOFTGAIT_QUADRUPED_BUNDLE is not set (run the test through ctest)";
  FidelityOptions o;
  o.bundle = bundle;
  o.densities = {"low", "medlow", "med"};
  const FidelityReport report = measure_fidelity(o);
  ASSERT_EQ(report.densities.size(), 3u);
  const size_t count = report.muscles.size();
  ASSERT_EQ(count, 16u);
  int within = 0;
  for (size_t k = 0; k < count; ++k) {
    const std::string& name = report.muscles[k];
    double mean = 0;
    for (const DensityFidelity& d : report.densities) mean += d.ground_contraction[k] / 3.0;
    ASSERT_GT(mean, 0.01) << name;
    bool in = true;
    for (const DensityFidelity& d : report.densities) {
      RecordProperty(name + "_" + d.density, std::to_string(d.ground_contraction[k]));
      in = in && std::abs(d.ground_contraction[k] / mean - 1.0) <= 0.15;
      EXPECT_NEAR(d.ground_contraction[k] / mean, 1.0, 0.15) << name << " on " << d.density;
    }
    within += in;
    if (mirror_name(name) != name) {
      const auto mirror = std::find(report.muscles.begin(), report.muscles.end(), mirror_name(name));
      ASSERT_NE(mirror, report.muscles.end()) << name;
      const size_t m = static_cast<size_t>(mirror - report.muscles.begin());
      for (const DensityFidelity& d : report.densities)
        EXPECT_NEAR(d.ground_contraction[m], d.ground_contraction[k], 1e-3 * d.ground_contraction[k]) << name << " on " << d.density;
    }
  }
  RecordProperty("within_15_percent", within);
}

// The author's nonlinear calibration rests on its static solve giving the contraction the
// simulation settles to: each of the two muscles fired alone on the free body (default material) on
// low and med at the strength the calibration matches at, static against 90 simulated steps, under
// either elastic formulation: they agree to 0.2% (both recorded).
TEST(QuadrupedSim, CalibrationStaticSolveGivesTheSimulatedContraction) {
  const Material material;
  for (const Elasticity elasticity : {Elasticity::Tet, Elasticity::NodalBlend})
  for (const char* density : {"low", "med"}) {
    const SoftBodyModel& model = quadruped_model(density);
    const Density& d = quadruped_bundle().density(density);
    for (const char* name : kDensityMuscles) {
      const int k = muscle_index(model, name);
      std::vector<MuscleWave> waves = muscles_off(model);
      waves[static_cast<size_t>(k)] = {1000.0, 0.5, 0.0};
      SimSettings s;
      s.steps = 90;
      s.gravity = false;
      s.ground = false;
      s.elasticity = elasticity;
      s.muscles.strength = author::default_match_strength(elasticity);  // where the calibration solves
      const SimResult r = simulate(model, material, waves, s);
      ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
      const double rest = muscle_length(model, k, model.rest_positions());
      const double simulated = (rest - muscle_length(model, k, r.final_positions)) / rest;
      const Muscle& m = d.muscles[static_cast<size_t>(k)];
      const double load = s.muscles.strength * s.muscles.reference_area * strength_scale_at(m.strength_scale, material.poisson_ratio);
      const double statics = author::muscle_contraction(d.tet, {m}, material.poisson_ratio, {load}, elasticity)[0];
      const std::string what = to_string(elasticity) + " " + density + " " + name;
      RecordProperty(to_string(elasticity) + "_" + density + "_" + name, std::to_string(statics) + " static, " + std::to_string(simulated) + " simulated");
      EXPECT_GT(statics, 0.05) << what;
      EXPECT_NEAR(statics / simulated, 1.0, 2e-3) << what << ": " << statics << " static, " << simulated << " simulated";
    }
  }
}

// A hand-written gait walks at least half a body length in 8000 steps on the coarse mesh, upright
// (the distance is recorded, distance_m).
TEST(QuadrupedSim, LegWaveWalksHalfABodyLengthOnLow) {
  const SoftBodyModel& model = quadruped_model("low");
  SimSettings s;
  s.steps = 8000;
  Posture posture(model);
  const SimResult r = simulate(model, Material{}, quadruped_leg_wave(model, kLegWavePeriod), s, std::ref(posture));
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  RecordProperty("distance_m", std::to_string(r.distance));
  RecordProperty("min_com_ratio", std::to_string(posture.min_com_ratio));
  // Upright all the way (Posture, its lowest centre of mass recorded as min_com_ratio): a flattened
  // body cannot pass by sliding. 0.6 of the rest height stays clear of a collapse (0.5).
  EXPECT_GT(posture.min_com_ratio, 0.6);
  EXPECT_LE(posture.max_inverted, model.tet_count() / 200);
  EXPECT_GE(r.distance, 0.5 * model.rest_box().size().x);
  EXPECT_GT(r.com_end.y, 0.7 * r.com_start.y);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_EQ(r.steps_done, 8000);
}

// A material unstable at the default step blows up; with max_substeps the run starts over with
// twice the substeps until it holds, and the result is bitwise a plain run at those substeps.
TEST(QuadrupedSim, NumericalBlowUpIsRetriedWithMoreSubsteps) {
  const SoftBodyModel& model = quadruped_model("low");
  // Damping below half the 1/120 s substep (material.h) on a stiff body under muscle pulls, without
  // gravity or ground so that only the time step is at fault: unstable at 2 and 4 substeps, stable
  // at 8 (measured on low, 200 steps; per tet the damping held it at 4).
  Material stiff;
  stiff.shear_modulus = 1.0e5;
  stiff.damping = 0.0015;
  SimSettings s;
  s.steps = 200;
  s.substeps = 2;
  s.gravity = false;
  s.ground = false;
  s.max_substeps = 0;
  const Gait gait = eval_seed_genome(model, 5).gait;
  const SimResult plain = simulate(model, stiff, gait, s);
  ASSERT_EQ(plain.status, SimStatus::Diverged);
  EXPECT_EQ(plain.diverged_reason.find("centre of mass"), std::string::npos) << plain.diverged_reason;
  EXPECT_EQ(plain.substeps, 2);
  s.max_substeps = 16;
  long restarts = 0;
  const SimResult retried = simulate(model, stiff, gait, s, [&](long step, const std::vector<Vec3>&) { restarts += step == 1; });
  ASSERT_EQ(retried.status, SimStatus::Ok) << retried.diverged_reason;
  EXPECT_EQ(retried.substeps, 8);
  // The failed attempts' steps are reported as discarded.
  SimSettings four = s;
  four.substeps = 4;
  four.max_substeps = 0;
  const SimResult at_four = simulate(model, stiff, gait, four);
  ASSERT_EQ(at_four.status, SimStatus::Diverged);
  EXPECT_EQ(plain.discarded_steps, 0);
  EXPECT_EQ(retried.discarded_steps, plain.steps_done + at_four.steps_done);
  // The observer sees every attempt from step 1 on; a check fails before the step is observed.
  EXPECT_EQ(restarts, 1 + (plain.steps_done > 1 ? 1 : 0) + (at_four.steps_done > 1 ? 1 : 0));
  SimSettings direct = s;
  direct.substeps = retried.substeps;
  direct.max_substeps = 0;
  const SimResult same = simulate(model, stiff, gait, direct);
  EXPECT_EQ(same.fitness, retried.fitness);
  ASSERT_EQ(same.final_positions.size(), retried.final_positions.size());
  for (size_t i = 0; i < same.final_positions.size(); ++i) EXPECT_EQ(same.final_positions[i].y, retried.final_positions[i].y);
  // A body that gives way (its centre of mass sinks) is not a numerical blow-up: no retry.
  Material soft;
  soft.shear_modulus = 100.0;
  SimSettings ground;
  ground.steps = 200;
  const SimResult sinks = simulate(model, soft, muscles_off(model), ground);
  ASSERT_EQ(sinks.status, SimStatus::Diverged);
  EXPECT_NE(sinks.diverged_reason.find("centre of mass"), std::string::npos) << sinks.diverged_reason;
  EXPECT_EQ(sinks.substeps, ground.substeps);
}

// Bullet's contact pushes a node that sank into the ground back out within a substep and judges
// contact on the solved velocity (the split impulse and Bullet's own contact test, retired after
// commit 7eb9000, let feet sink 4.4 cm here and drove a foot through the ground in the stiff gait
// below). This random gait on `low` (default material) keeps every node within 5 mm of the ground
// in 60 steps at 4 substeps; at rest the body settles on its 1 cm contact margin.
TEST(QuadrupedSim, BulletsContactKeepsFeetOutOfTheGround) {
  const SoftBodyModel& model = quadruped_tet_model("low");
  const Gait gait = eval_seed_genome(model, 5).gait;
  double settled = 0;  // the lowest node at the end of the last run
  auto lowest = [&](const std::vector<MuscleWave>& waves) {
    SimSettings s;
    s.elasticity = Elasticity::Tet;  // the per-tet body these measurements were made on
    s.steps = 60;
    s.substeps = 4;
    s.ground_contact = GroundContact::Bullet;
    double y = 0;
    const SimResult r = simulate_lowest(model, Material{}, waves, s, y);
    EXPECT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
    settled = 1e300;
    for (const Vec3& p : r.final_positions) settled = std::min(settled, p.y);
    return y;
  };
  const double pushed = lowest(gait);
  RecordProperty("lowest_m", std::to_string(pushed));
  EXPECT_GT(pushed, -0.005);
  EXPECT_GT(lowest(muscles_off(model)), 0.008);
  EXPECT_NEAR(settled, SimSettings{}.contact_margin, 0.002);
}

// This first-generation genome (eval --seed 24) on `low` at the default 2 substeps drove a foot
// into the ground under Bullet's contact test; judged on the solved velocity, it walks.
TEST(QuadrupedSim, BulletsContactHoldsStiffFeet) {
  const SoftBodyModel& model = quadruped_tet_model("low");
  const Genome0 g = eval_seed_genome(model, 24);
  SimSettings s;
  s.elasticity = Elasticity::Tet;  // the per-tet body these measurements were made on
  s.ground_contact = GroundContact::Bullet;
  s.steps = 600;
  s.max_substeps = 0;
  double lowest = 0;
  const SimResult solved = simulate_lowest(model, g.material, g.gait, s, lowest);
  ASSERT_EQ(solved.status, SimStatus::Ok) << solved.diverged_reason;
  RecordProperty("lowest_m", std::to_string(lowest));
  EXPECT_GT(lowest, -0.005);
  EXPECT_GT(solved.distance, 0.1);  // it moved, so the contact was exercised
}

// Bullet scales a node faster than the body's size per substep back to that speed before its
// contact test, though that velocity still carries the explicit impulse the damping solve takes
// back: the clamp removed momentum (this random gait, eval --seed 1's, on med at 2 substeps and
// tolerance 1e-4 drifted 0.76 mm in zero gravity in 300 steps under Bullet's prediction, retired
// after commit 7eb9000). The tuned solver keeps the explicit velocity: it drifts nothing.
TEST(QuadrupedSim, BulletsVelocityClampNoLongerLeaksMomentum) {
  const SoftBodyModel& model = quadruped_tet_model("med");
  const Gait gait = eval_seed_genome(model, 1).gait;
  SimSettings s;
  s.elasticity = Elasticity::Tet;  // the per-tet body these measurements were made on
  s.steps = 300;
  s.substeps = 2;
  s.max_substeps = 0;
  s.gravity = false;
  s.ground = false;
  s.solver.tolerance = 1e-4;
  s.solver.linear = LinearSolve::Cg;  // the CG's early stop is what let the clamp's loss through
  const SimResult r = simulate(model, Material{}, gait, s);
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  RecordProperty("drift_m", std::to_string(norm(r.com_end - r.com_start)));
  EXPECT_LT(norm(r.com_end - r.com_start), 1e-9);
  double moved = 0;  // the muscles did deform the body, so the check means something
  for (int i = 0; i < model.vertex_count(); ++i)
    moved = std::max(moved, norm(r.final_positions[i] - model.rest_positions()[i]));
  EXPECT_GT(moved, 0.01);
}

// A run that asks to factor a scheduled mesh too large for it stops before its first evaluation,
// with an error naming the experiment file and the density, and leaves no run folder.
TEST(QuadrupedSim, RunRefusesToFactorATooLargeMeshBeforeEvaluating) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("softgait-direct-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string config = (dir / "experiment.json").string();
  std::ofstream(config) << R"({"population": 4, "generations": 2, "steps": 10, "linear_solver": "direct",
    "schedule": [{"density": "low", "start_generation": 0}, {"density": "max", "start_generation": 1}]})";
  RunOptions o;
  o.bundle = std::getenv("SOFTGAIT_QUADRUPED_BUNDLE");
  o.config = config;
  o.out = (dir / "run").string();
  o.threads = 1;
  std::string message;
  try {
    start_run(o);
  } catch (const Error& e) {
    message = e.what();
  }
  EXPECT_NE(message.find(config), std::string::npos) << message;
  EXPECT_NE(message.find("density \"max\""), std::string::npos) << message;
  EXPECT_NE(message.find("linear_solver \"direct\""), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / "run"));
  fs::remove_all(dir);
}

// The iterated and the factored solve settle the body at the same height. A CG whose coarse
// correction leaves the nodal damping's node part out of the rigid modes' products converges to
// another answer: `med` settles 5.6% lower (0.2647 against 0.2804 m; both 0.2804 with it).
// Muscles off, 120 steps (2 s), the default material.
TEST(QuadrupedSim, TheCgSettlesWhereTheFactorDoes) {
  const SoftBodyModel& model = quadruped_model("med");
  SimSettings s;
  s.steps = 120;
  s.solver.linear = LinearSolve::Direct;
  const SimResult direct = simulate(model, Material{}, muscles_off(model), s);
  s.solver.linear = LinearSolve::Cg;
  const SimResult cg = simulate(model, Material{}, muscles_off(model), s);
  ASSERT_EQ(direct.status, SimStatus::Ok) << direct.diverged_reason;
  ASSERT_EQ(cg.status, SimStatus::Ok) << cg.diverged_reason;
  EXPECT_FALSE(cg.direct);
  EXPECT_EQ(cg.cap_fraction, 0.0);
  RecordProperty("direct_height_m", std::to_string(direct.com_end.y));
  RecordProperty("cg_height_m", std::to_string(cg.com_end.y));
  EXPECT_NEAR(cg.com_end.y / direct.com_end.y, 1.0, 0.002);
}

// The damping systems are factored where that is cheaper (`low` to `high`) and iterated on `max`.
// Per tet the factored solve is the CG's answer: on `low` a random gait run with the CG to 1e-12
// and factored ends at the same positions (measured: 4.5e-11 m apart after 300 steps). Under the
// nodal damping the factor preconditions a CG to 1e-4 (its two-ring node part is not factored): one
// step lands within 1e-3 of the move of the converged CG's (measured: 5.7e-4).
TEST(QuadrupedSim, FactoredSolvesAgreeWithTheConvergedCg) {
  for (const char* density : {"low", "medlow", "med", "high"}) {
    const SoftBodyModel& model = quadruped_model(density);
    SimSettings s;
    s.steps = 1;
    const SimResult r = simulate(model, Material{}, muscles_off(model), s);
    EXPECT_TRUE(r.direct) << density;
    EXPECT_GT(r.mean_iterations, 0) << density;  // the node part's CG
  }
  // Asked to factor the densest mesh (138 million block updates), the simulation refuses.
  {
    const SoftBodyModel& max = quadruped_model("max");
    SimSettings s;
    s.steps = 1;
    s.solver.linear = LinearSolve::Direct;
    try {
      simulate(max, Material{}, muscles_off(max), s);
      ADD_FAILURE() << "expected an error";
    } catch (const softgait::Error& e) {
      EXPECT_NE(std::string(e.what()).find("linear_solver \"direct\""), std::string::npos) << e.what();
    }
  }
  for (const Elasticity elasticity : {Elasticity::Tet, Elasticity::NodalBlend}) {
    const bool tet = elasticity == Elasticity::Tet;
    const SoftBodyModel& model = tet ? quadruped_tet_model("low") : quadruped_model("low");
    const Genome0 g = eval_seed_genome(model, 1);
    SimSettings s;
    s.elasticity = elasticity;
    s.steps = tet ? 300 : 1;
    s.max_substeps = 0;
    s.solver.linear = LinearSolve::Direct;
    const SimResult direct = simulate(model, g.material, g.gait, s);
    s.solver.linear = LinearSolve::Cg;
    s.solver.tolerance = 1e-12;
    s.solver.max_iterations = 5000;
    const SimResult cg = simulate(model, g.material, g.gait, s);
    ASSERT_EQ(direct.status, SimStatus::Ok) << direct.diverged_reason;
    ASSERT_EQ(cg.status, SimStatus::Ok) << cg.diverged_reason;
    EXPECT_TRUE(direct.direct);
    EXPECT_FALSE(cg.direct);
    double worst = 0, moved = 0;
    for (int i = 0; i < model.vertex_count(); ++i) {
      worst = std::max(worst, norm(direct.final_positions[i] - cg.final_positions[i]));
      moved = std::max(moved, norm(cg.final_positions[i] - model.rest_positions()[i]));
    }
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", worst / moved);
    RecordProperty(to_string(elasticity) + "_relative_difference", text);
    if (tet) {
      EXPECT_LT(worst, 1e-8);
      EXPECT_GT(moved, 0.01);  // the gait moved the body
    } else {
      EXPECT_LT(worst, 1e-3 * moved);
      EXPECT_GT(moved, 1e-4);
    }
  }
}
