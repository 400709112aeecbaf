#pragma once
// Helpers shared by the simulation tests: muscle lengths, best-fit rotations, result hashes, and the
// shipped robot (the bundle the CTest fixture builds, its models, a hand-written gait).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <utility>
#include <memory>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/problem.h"
#include "softgait/evolve/simulate.h"

namespace softgait::evolve::test {

/// Distance between muscle k's two weighted end centroids in `positions`.
inline double muscle_length(const SoftBodyModel& model, int k, const std::vector<Vec3>& positions) {
  Vec3 c[2];
  for (int e = 0; e < 2; ++e) {
    const MuscleEnd& end = model.muscles()[k].ends[e];
    for (size_t j = 0; j < end.nodes.size(); ++j) c[e] += positions[end.nodes[j]] * end.weights[j];
  }
  return norm(c[1] - c[0]);
}

/// Angle (degrees) of the mass-weighted best-fit rotation taking the rest shape to `positions`.
inline double rotation_angle_deg(const SoftBodyModel& model, const std::vector<Vec3>& positions) {
  const auto& rest = model.rest_positions();
  const auto& m = model.node_masses();
  Vec3 c0{}, c1{};
  for (int i = 0; i < model.vertex_count(); ++i) {
    c0 += rest[i] * m[i];
    c1 += positions[i] * m[i];
  }
  c0 = c0 / model.total_mass();
  c1 = c1 / model.total_mass();
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < model.vertex_count(); ++i) {
    const Vec3 a = rest[i] - c0, b = positions[i] - c1;
    h += m[i] * Eigen::Vector3d(b.x, b.y, b.z) * Eigen::Vector3d(a.x, a.y, a.z).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d r = svd.matrixU() * d * svd.matrixV().transpose();
  const double c = std::max(-1.0, std::min(1.0, (r.trace() - 1.0) / 2.0));
  return std::acos(c) * 180.0 / M_PI;
}

/// FNV-1a over the bytes of every double a result holds (positions, COMs, scalars).
inline std::uint64_t result_hash(const SimResult& r) {
  std::uint64_t h = 1469598103934665603ULL;
  auto add = [&](double v) {
    unsigned char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    for (unsigned char c : b) h = (h ^ c) * 1099511628211ULL;
  };
  for (const Vec3& p : r.final_positions) {
    add(p.x);
    add(p.y);
    add(p.z);
  }
  for (double v : {r.fitness, r.distance, r.heading, r.path_length, r.com_end.x, r.com_end.y, r.com_end.z,
                   r.cap_fraction, r.mean_iterations, double(r.steps_done), double(r.solves)})
    add(v);
  return h;
}

/// The random gait and material of `eval --seed seed` (a first-generation genome).
struct Genome0 {
  Gait gait;
  Material material;
};
inline Genome0 eval_seed_genome(const SoftBodyModel& model, std::uint64_t seed) {
  const Candidate c = eval_seed_candidate(seed, model.muscles().size());
  return {c.gait, c.properties};
}

/// Settings of the voxel test quadruped's checks: its legs (0.25 m cubes, 0.0625 m^2, two muscles
/// each) are 2.8x as thick as the shipped robot's, so its tests keep the muscle force they were
/// written for, A_ref 0.04 m^2 (200 N at E 50 kPa), instead of the default sized for the shipped robot.
inline SimSettings voxel_settings() {
  SimSettings s;
  s.muscles.reference_area = 0.04;
  return s;
}

/// The bundle at $SOFTGAIT_QUADRUPED_BUNDLE (set by CTest, built by the make_quadruped_bundle
/// fixture); read once.
inline const Bundle& quadruped_bundle() {
  static const std::unique_ptr<Bundle> bundle = [] {
    const char* dir = std::getenv("SOFTGAIT_QUADRUPED_BUNDLE");
    if (!dir) throw Error("SOFTGAIT_QUADRUPED_BUNDLE is not set (run the test through ctest)");
    return std::make_unique<Bundle>(read_bundle(dir));
  }();
  return *bundle;
}

/// The simulation model of one of the bundle's densities, built on first use.
/// The model of `density` in `bundle`, built once per bundle and density.
inline const SoftBodyModel& model_of(const Bundle& bundle, const std::string& density) {
  static std::map<std::pair<const Bundle*, std::string>, std::unique_ptr<SoftBodyModel>> models;
  auto& m = models[{&bundle, density}];
  if (!m) {
    const Density& d = bundle.density(density);
    m = std::make_unique<SoftBodyModel>(d.tet, d.muscles);
  }
  return *m;
}

inline const SoftBodyModel& quadruped_model(const std::string& density) { return model_of(quadruped_bundle(), density); }

/// The same robot meshed whole (not mirrored) with its muscles calibrated per tet
/// (quadruped-tet.bundle beside $SOFTGAIT_QUADRUPED_BUNDLE, made by the same fixture): for
/// simulations with Elasticity::Tet of the scenarios found on the former default meshes.
inline const SoftBodyModel& quadruped_tet_model(const std::string& density) {
  static const std::unique_ptr<Bundle> bundle = [] {
    const char* dir = std::getenv("SOFTGAIT_QUADRUPED_BUNDLE");
    if (!dir) throw Error("SOFTGAIT_QUADRUPED_BUNDLE is not set (run the test through ctest)");
    return std::make_unique<Bundle>(read_bundle((std::filesystem::path(dir).parent_path() / "quadruped-tet.bundle").string()));
  }();
  return model_of(*bundle, density);
}

/// Index of the muscle called `name`; throws Error if there is none.
inline int muscle_index(const SoftBodyModel& model, const std::string& name) {
  for (size_t k = 0; k < model.muscles().size(); ++k)
    if (model.muscles()[k].name == name) return static_cast<int>(k);
  throw Error("no muscle \"" + name + "\"");
}

/// The walking tests' leg-wave period (s): one that walks more than a body length on low, medlow
/// and med under the nodal damping (the sweep that chose it: docs/journal/2026-12-25-nodal-damping.md).
inline constexpr double kLegWavePeriod = 0.6;

/// A travelling wave over the shipped robot's legs (names as in assets/quadruped/quadruped.spec.json:
/// {fl,bl}_{front,back,out}_{l,r}, back_*, belly_*): the legs fire in the order hind right, hind
/// left, front right, front left, a quarter period apart; each leg's "front" and "out" muscles
/// together, its "back" muscle half a period later; duty 0.5. The back and belly muscles stay off.
/// The walking tests use kLegWavePeriod.
inline std::vector<MuscleWave> quadruped_leg_wave(const SoftBodyModel& model, double period) {
  std::vector<MuscleWave> waves(model.muscles().size(), MuscleWave{period, 0.0, 0.0});
  const struct {
    const char* leg;
    double phase;
  } legs[] = {{"bl_", 0.0}, {"bl_", 0.25}, {"fl_", 0.5}, {"fl_", 0.75}};
  const char sides[] = {'r', 'l', 'r', 'l'};
  const struct {
    const char* muscle;
    double delay;  // periods after the leg's phase
  } parts[] = {{"front_", 0.0}, {"out_", 0.0}, {"back_", 0.5}};
  for (int g = 0; g < 4; ++g)
    for (const auto& part : parts) {
      const std::string name = std::string(legs[g].leg) + part.muscle + sides[g];
      const double phase = legs[g].phase + part.delay;
      waves[muscle_index(model, name)] = {period, 0.5, period * (phase - std::floor(phase))};
    }
  return waves;
}

/// A walk's posture over a whole run, fed by simulate()'s step callback: the lowest centre-of-mass
/// height relative to the rest one, and the most tets inverted (signed volume <= 0) at any step, so
/// that a body that flattened or turned inside out cannot pass a walking test by sliding. Counts
/// the run that counts: a retry at more substeps (SimSettings::max_substeps) starts it again.
struct Posture {
  explicit Posture(const SoftBodyModel& model) : m_model(&model) {}
  void operator()(long step, const std::vector<Vec3>& x) {
    if (step == 1) *this = Posture(*m_model);  // a retry at more substeps starts over
    double y = 0;
    for (int i = 0; i < m_model->vertex_count(); ++i) y += m_model->node_masses()[i] * x[i].y;
    min_com_ratio = std::min(min_com_ratio, y / m_model->total_mass() / m_model->rest_com().y);
    int inverted = 0;
    for (const auto& t : m_model->tets()) {
      const Vec3 a = x[t[1]] - x[t[0]], b = x[t[2]] - x[t[0]], c = x[t[3]] - x[t[0]];
      inverted += a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x) + a.z * (b.x * c.y - b.y * c.x) <= 0;
    }
    max_inverted = std::max(max_inverted, inverted);
  }
  double min_com_ratio = 1e300;
  int max_inverted = 0;

 private:
  const SoftBodyModel* m_model;
};

}  // namespace softgait::evolve::test
