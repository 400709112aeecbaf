#include "softgait/evolve/problem.h"

#include <chrono>
#include <string>

#include "softgait/error.h"
#include "softgait/evolve/rng.h"

namespace softgait::evolve {

Candidate eval_seed_candidate(std::uint64_t seed, std::size_t muscles) {
  Rng rng(seed, 0, 0, RngPurpose::EvalCommand);
  Candidate c;
  c.gait = random_gait(rng, muscles);
  c.properties = random_material(rng);
  return c;
}

void check_calibration(const Bundle& bundle, const SimSettings& sim) {
  // Muscle strength scales hold for the formulation they were computed in (calibration.h).
  if (bundle.manifest.calibration && bundle.manifest.calibration->elasticity != sim.elasticity)
    throw Error((bundle.manifest_path.empty() ? std::string("bundle.json") : bundle.manifest_path) +
                ": muscle_calibration.elasticity: the muscles are calibrated for \"" +
                to_string(bundle.manifest.calibration->elasticity) + "\", the experiment's elasticity is \"" +
                to_string(sim.elasticity) + "\" (expected the same: set the experiment's, or rebuild the bundle with " +
                "softgait-author build --elasticity " + to_string(sim.elasticity) +
                (bundle.manifest.calibration->elasticity == Elasticity::Tet && sim.elasticity == kDefaultElasticity
                     ? std::string("; bundles built before commit ") + kNodalDefaultCommit + " are calibrated per tet"
                     : std::string()) +
                ")");
}

std::shared_ptr<const SoftBodyModel> compile_density(const Bundle& bundle, const std::string& density) {
  const Density& d = bundle.density(density);
  try {
    return std::make_shared<const SoftBodyModel>(d.tet, d.muscles);
  } catch (const Error& e) {
    throw Error("density \"" + density + "\": " + e.what());
  }
}

Problem::Problem(const Bundle& bundle, const std::vector<std::string>& densities, const SimSettings& sim)
    : m_sim(sim) {
  check_calibration(bundle, sim);
  for (const std::string& name : densities)
    if (!m_models.count(name)) m_models[name] = compile_density(bundle, name);
}

Problem::Problem(const std::string& density, const TetMesh& mesh, const std::vector<Muscle>& muscles,
                 const SimSettings& sim)
    : m_sim(sim) {
  m_models[density] = std::make_shared<const SoftBodyModel>(mesh, muscles);
}

const SoftBodyModel& Problem::model(const std::string& density) const {
  auto it = m_models.find(density);
  if (it == m_models.end()) {
    std::string names;
    for (const auto& [name, model] : m_models) names += (names.empty() ? "" : ", ") + name;
    throw Error("density \"" + density + "\" is not part of the experiment, expected one of: " + names);
  }
  return *it->second;
}

std::vector<std::string> Problem::muscle_names(const std::string& density) const {
  std::vector<std::string> names;
  for (const MuscleNodes& m : model(density).muscles()) names.push_back(m.name);
  return names;
}

Evaluation Problem::evaluate(const std::string& density, const Candidate& candidate) const {
  const auto t0 = std::chrono::steady_clock::now();
  const SimResult r = simulate(model(density), candidate.properties, candidate.gait, m_sim);
  Evaluation e;
  e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  e.fitness = r.fitness;
  e.distance = r.distance;
  e.diverged = r.status == SimStatus::Diverged;
  e.reason = r.diverged_reason;
  e.substeps = r.substeps;
  e.discarded_steps = r.discarded_steps;
  return e;
}

std::vector<Evaluation> SerialEvaluator::evaluate(const Problem& problem, const std::string& density,
                                                  const std::vector<Candidate>& batch) {
  std::vector<Evaluation> out;
  out.reserve(batch.size());
  for (const Candidate& c : batch) out.push_back(problem.evaluate(density, c));
  return out;
}

}  // namespace softgait::evolve
