#include "softgait/evolve/coevolution.h"

#include <algorithm>
#include <cmath>

#include "softgait/error.h"

namespace softgait::evolve {

std::string to_string(Mode mode) {
  switch (mode) {
    case Mode::Coevolution: return "coevolution";
    case Mode::Joint: return "joint";
    case Mode::GaitOnly: return "gait-only";
    default: return "properties-only";
  }
}

std::string to_string(Phase phase) {
  switch (phase) {
    case Phase::Gait: return "gait";
    case Phase::Properties: return "properties";
    default: return "joint";
  }
}

Evolution::Evolution(EvolutionSettings settings, const Problem& problem, Evaluator& evaluator)
    : m_settings(std::move(settings)), m_problem(problem), m_evaluator(evaluator) {
  const EvolutionSettings& s = m_settings;
  if (s.schedule.empty()) throw Error("experiment: schedule: expected at least one density");
  if (s.ga.population < 2) throw Error("experiment: population: expected at least 2");
  if (s.generations_per_phase < 1) throw Error("experiment: generations_per_phase: expected at least 1");
  if (s.mode == Mode::Coevolution && s.first_phase == Phase::Joint)
    throw Error("experiment: first_phase: expected \"gait\" or \"properties\"");
  m_muscles = problem.muscle_names(s.schedule.front().density);
  for (const ScheduleEntry& e : s.schedule) {
    if (problem.muscle_names(e.density) != m_muscles)
      throw Error("experiment: schedule: density \"" + e.density + "\" has other muscles than \"" +
                  s.schedule.front().density + "\", expected the same names in the same order");
  }
}

Phase phase_of(const EvolutionSettings& s, long long generation) {
  switch (s.mode) {
    case Mode::Joint: return Phase::Joint;
    case Mode::GaitOnly: return Phase::Gait;
    case Mode::PropertiesOnly: return Phase::Properties;
    default: break;
  }
  const bool first = (generation / s.generations_per_phase) % 2 == 0;
  const Phase other = s.first_phase == Phase::Gait ? Phase::Properties : Phase::Gait;
  return first ? s.first_phase : other;
}

std::string density_of(const EvolutionSettings& s, long long generation, double elapsed_hours) {
  std::string density = s.schedule.front().density;
  for (size_t i = 1; i < s.schedule.size(); ++i) {
    const ScheduleEntry& e = s.schedule[i];
    const bool started = e.start_hour >= 0 ? elapsed_hours >= e.start_hour : generation >= e.start_generation;
    if (started) density = e.density;
  }
  return density;
}

std::vector<std::pair<std::string, long long>> planned_simulations(const EvolutionSettings& s, long long g) {
  const long long population = s.ga.population;
  const std::string density = density_of(s, g, 0);
  if (g == 0) return {{density, population}};
  const std::string previous = density_of(s, g - 1, 0);
  const Phase phase = phase_of(s, g);
  long long count = population - survivor_count(s.ga.population, s.ga.cull_fraction);
  if (phase != phase_of(s, g - 1)) {
    // The partner pairing is cached, except on the first gait phase after a first properties
    // phase: the gait population's random members do not hold the fixed partner gait.
    const bool first_gait_after_properties = phase == Phase::Gait && g / s.generations_per_phase == 1;
    count = first_gait_after_properties ? population : population - 1;
  }
  if (density == previous) return {{density, count}};
  return {{previous, count}, {density, population}};
}

Phase Evolution::phase_of(long long generation) const { return evolve::phase_of(m_settings, generation); }

std::string Evolution::density_of(long long generation, double elapsed_hours) const {
  return evolve::density_of(m_settings, generation, elapsed_hours);
}

bool Evolution::done(const EvolutionState& state) const {
  if (state.generation >= m_settings.generations) return true;
  return m_settings.hours > 0 && state.elapsed_seconds >= m_settings.hours * 3600.0;
}

EvolutionState Evolution::initial_state() const {
  const EvolutionSettings& s = m_settings;
  EvolutionState state;
  state.gaits.genes = GeneSet::Gait;
  state.properties.genes = GeneSet::Properties;
  state.joint.genes = GeneSet::Both;
  const size_t m = m_muscles.size();
  auto rng_for = [&](const Population& p, long long id) {
    const std::uint64_t tag = static_cast<std::uint64_t>(p.genes) << 56;
    return Rng(s.seed, 0, static_cast<std::uint64_t>(id) ^ tag, RngPurpose::Initial);
  };
  const bool gaits = s.mode == Mode::Coevolution || s.mode == Mode::GaitOnly;
  const bool properties = s.mode == Mode::Coevolution || s.mode == Mode::PropertiesOnly;
  for (int i = 0; i < s.ga.population; ++i) {
    if (gaits) {
      Rng rng = rng_for(state.gaits, state.gaits.next_id);
      add_member(state.gaits, random_gait(rng, m), Material{});
    }
    if (properties) {
      // Member 0 is the best guess, so the first properties phase starts from the gait phase's partner.
      Rng rng = rng_for(state.properties, state.properties.next_id);
      add_member(state.properties, Gait{}, i == 0 ? s.initial_properties : random_material(rng));
    }
    if (s.mode == Mode::Joint) {
      Rng rng = rng_for(state.joint, state.joint.next_id);
      Gait g = random_gait(rng, m);
      add_member(state.joint, g, i == 0 ? s.initial_properties : random_material(rng));
    }
  }
  Rng fixed(s.seed, 0, 0, RngPurpose::FixedGait);
  state.partner.gait = random_gait(fixed, m);
  state.partner.properties = s.initial_properties;
  return state;
}

namespace {

using Runs = std::vector<std::pair<long long, Evaluation>>;  // (individual id, its simulation)

// The simulations of a generation (a mesh switch's included), each list with its density, that blew
// up numerically at the configured substeps and ran again with more: what they ran at, the steps lost.
RetriedEvent retried_runs(GeneSet genes, int configured_substeps, const std::vector<std::pair<const Runs*, std::string>>& lists) {
  RetriedEvent e;
  e.population = genes;
  for (const auto& [list, density] : lists)
    for (const auto& [id, r] : *list) {
      if (r.substeps <= configured_substeps) continue;
      e.ids.push_back(id);
      e.densities.push_back(density);
      e.substeps.push_back(r.substeps);
      e.discarded_steps.push_back(static_cast<long long>(r.discarded_steps));
    }
  return e;
}

// The active population's best becomes the partner's genes of its kind, and the run's best when it
// beats it.
void hand_over_best(const Population& pop, const std::string& density, long long generation, EvolutionState& state) {
  const Candidate best = candidate_of(pop.best, pop.genes, state.partner);
  if (pop.genes != GeneSet::Properties) state.partner.gait = best.gait;
  if (pop.genes != GeneSet::Gait) state.partner.properties = best.properties;
  if (!state.best.valid || pop.best.fitness > state.best.fitness) {
    state.best.valid = true;
    state.best.gait = best.gait;
    state.best.properties = best.properties;
    state.best.fitness = pop.best.fitness;
    state.best.density = density;
    state.best.generation = generation;
  }
}

// The members of `pop` as evaluated on `density` with `partner`: the simulation of `runs` when they
// ran in it, else the cached result.
void record_individuals(const Population& pop, const Candidate& partner, const std::string& density, const Runs& runs,
                        const FitnessCache& cache, std::vector<IndividualRecord>& out) {
  for (const Individual& ind : pop.members) {
    IndividualRecord r;
    r.id = ind.id;
    r.parent_a = ind.parent_a;
    r.parent_b = ind.parent_b;
    r.density = density;
    r.genome = candidate_of(ind, pop.genes, partner);
    const auto run = std::find_if(runs.begin(), runs.end(), [&](const auto& p) { return p.first == ind.id; });
    r.simulated = run != runs.end();
    if (r.simulated) {
      r.evaluation = run->second;
    } else {
      r.evaluation = cache.at(genome_key(r.genome.gait, r.genome.properties, density));
      r.evaluation.substeps = 0;
      r.evaluation.discarded_steps = 0;
      r.evaluation.seconds = 0;
    }
    out.push_back(std::move(r));
  }
}

}  // namespace

Population& Evolution::active(EvolutionState& state, Phase phase) const {
  switch (phase) {
    case Phase::Gait: return state.gaits;
    case Phase::Properties: return state.properties;
    default: return state.joint;
  }
}

GenerationRecord Evolution::step(EvolutionState& state) const {
  const long long g = state.generation;
  GenerationRecord rec;
  rec.generation = g;
  rec.phase = phase_of(g);
  rec.density = density_of(g, state.elapsed_seconds / 3600.0);
  Population& pop = active(state, rec.phase);
  if (g > 0 && m_settings.mode == Mode::Coevolution && rec.phase != phase_of(g - 1)) {
    PhaseSwitchEvent e;
    e.from = phase_of(g - 1);
    e.to = rec.phase;
    if (state.best.valid) e.best_so_far = state.best.fitness;
    rec.events.push_back(e);
  }

  // The generation's simulations: on the old mesh at a mesh switch, then on this generation's.
  Runs old_mesh_runs, new_mesh_runs;
  if (!state.density.empty() && rec.density != state.density) {
    // Re-evaluate the population on both meshes: the transfer ratio compares the bests, the rank
    // correlation says whether the old mesh ranked the population as the new one does.
    Population before = pop;
    const long on_old_mesh = evaluate(before, state.partner, state.density, m_problem, m_evaluator, state.cache, &old_mesh_runs);
    rec.evaluations += on_old_mesh;
    record_individuals(before, state.partner, state.density, old_mesh_runs, state.cache, rec.individuals);
    rec.evaluations += evaluate(pop, state.partner, rec.density, m_problem, m_evaluator, state.cache, &new_mesh_runs);
    std::vector<double> fa, fb;
    for (size_t i = 0; i < pop.members.size(); ++i) {
      fa.push_back(before.members[i].fitness);
      fb.push_back(pop.members[i].fitness);
    }
    const double best_before = *std::max_element(fa.begin(), fa.end());
    const double best_after = *std::max_element(fb.begin(), fb.end());
    MeshSwitchEvent e;
    e.from = state.density;
    e.to = rec.density;
    e.population = pop.genes;
    e.best_before = best_before;
    e.best_after = best_after;
    e.transfer_ratio = best_before > 0 ? best_after / best_before : std::nan("");
    e.rank_correlation = spearman(fa, fb);
    e.simulations_from = static_cast<long long>(on_old_mesh);
    rec.events.push_back(e);
    state.best = BestGenome{};  // fitness on different meshes is not comparable
  }

  Runs runs;
  rec.evaluations += evaluate(pop, state.partner, rec.density, m_problem, m_evaluator, state.cache, &runs);
  std::vector<std::pair<long long, std::string>> diverged;
  for (const auto& [id, e] : runs)
    if (e.diverged) diverged.emplace_back(id, e.reason);
  sort_population(pop);
  Runs simulated = new_mesh_runs;
  simulated.insert(simulated.end(), runs.begin(), runs.end());
  record_individuals(pop, state.partner, rec.density, simulated, state.cache, rec.individuals);
  rec.best = pop.members.front().fitness;
  double sum = 0;
  int ok = 0;
  for (const Individual& ind : pop.members) {
    if (ind.fitness <= kDivergedFitness) {
      ++rec.diverged;
    } else {
      sum += ind.fitness;
      ++ok;
    }
  }
  rec.mean = ok > 0 ? sum / ok : kDivergedFitness;
  if (!diverged.empty()) {
    // count: simulations of this generation that diverged (listed by id); population_diverged:
    // members with a diverged fitness, cached ones included (log.csv's diverged column).
    DivergedEvent e;
    e.population = pop.genes;
    e.population_diverged = rec.diverged;
    for (const auto& [id, reason] : diverged) {
      e.ids.push_back(id);
      e.reasons.push_back(reason);
    }
    rec.events.push_back(e);
  }
  const RetriedEvent retried = retried_runs(pop.genes, m_problem.sim().substeps,
                                            {{&old_mesh_runs, state.density}, {&new_mesh_runs, rec.density}, {&runs, rec.density}});
  if (!retried.ids.empty()) rec.events.push_back(retried);

  hand_over_best(pop, rec.density, g, state);

  breed(pop, m_settings.ga, m_settings.seed, g);
  state.density = rec.density;
  state.generation = g + 1;
  state.simulations += rec.evaluations;
  return rec;
}

}  // namespace softgait::evolve
