// Co-evolution schedule: phases alternate and hand over their best, baselines, the mesh schedule
// (switch, transfer ratio, rank correlation), determinism across seeds and back ends.
#include "softgait/evolve/coevolution.h"

#include <gtest/gtest.h>

#include <functional>

#include "softgait/error.h"
#include "softgait/json_reader.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/run_folder.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

// Two densities of the voxel quadruped (46 and 207 vertices), same muscle names.
const Bundle& voxel_bundle() {
  static const Bundle bundle = [] {
    Bundle b;
    for (auto [name, div] : {std::pair{"low", 1}, std::pair{"medlow", 2}}) {
      VoxelRobot r = voxel_quadruped(div);
      Density d;
      d.name = name;
      d.tet = r.mesh;
      d.surface = boundary_surface(r.mesh);
      d.muscles = r.muscles;
      DensityInfo info;
      info.name = name;
      b.manifest.densities.push_back(info);
      b.densities.push_back(d);
    }
    return b;
  }();
  return bundle;
}

SimSettings short_sim() {
  SimSettings s;
  s.steps = 30;
  return s;
}

const Problem& problem() {
  static const Problem p(voxel_bundle(), {"low", "medlow"}, short_sim());
  return p;
}

EvolutionSettings small(Mode mode = Mode::Coevolution) {
  EvolutionSettings s;
  s.mode = mode;
  s.seed = 17;
  s.ga.population = 4;
  s.generations = 6;
  s.generations_per_phase = 2;
  s.schedule = {{"low", 0, -1}};
  return s;
}

std::vector<GenerationRecord> run(const EvolutionSettings& settings, Evaluator& evaluator,
                                  EvolutionState* final_state = nullptr) {
  const Evolution evo(settings, problem(), evaluator);
  EvolutionState state = evo.initial_state();
  std::vector<GenerationRecord> out;
  while (!evo.done(state)) out.push_back(evo.step(state));
  if (final_state) *final_state = state;
  return out;
}

// A generation's events as the run folder's events.jsonl lines.
std::vector<std::string> event_lines(const GenerationRecord& r) {
  std::vector<std::string> out;
  for (const GenerationEvent& e : r.events) out.push_back(format_event(r.generation, e));
  return out;
}

json::Json find_event(const std::vector<GenerationRecord>& recs, const std::string& kind, long long generation) {
  for (const GenerationRecord& r : recs)
    for (const std::string& e : event_lines(r)) {
      const json::Json j = json::parse(e, "event");
      if (j["event"] == kind && j["generation"] == generation) return j;
    }
  return nullptr;
}

void expect_best_never_decreases_within_a_mesh(const std::vector<GenerationRecord>& recs) {
  for (size_t i = 1; i < recs.size(); ++i)
    if (recs[i].density == recs[i - 1].density) {
      EXPECT_GE(recs[i].best, recs[i - 1].best) << "generation " << recs[i].generation;
    }
}

}  // namespace

TEST(Coevolution, PhasesAlternateEveryNGenerationsAndHandOverTheirBest) {
  SerialEvaluator serial;
  EvolutionState state;
  const auto recs = run(small(), serial, &state);
  ASSERT_EQ(recs.size(), 6u);
  const Phase expected[] = {Phase::Gait, Phase::Gait, Phase::Properties, Phase::Properties, Phase::Gait, Phase::Gait};
  for (size_t g = 0; g < 6; ++g) EXPECT_EQ(recs[g].phase, expected[g]) << g;
  for (long long g : {2LL, 4LL}) {
    const json::Json e = find_event(recs, "phase", g);
    ASSERT_FALSE(e.is_null()) << g;
    EXPECT_EQ(e["to"], to_string(expected[g]));
  }
  EXPECT_TRUE(find_event(recs, "phase", 1).is_null());
  expect_best_never_decreases_within_a_mesh(recs);
  // The handed-over partner is the best genome: the run's best pairs the last gait with it.
  EXPECT_TRUE(state.best.valid);
  EXPECT_EQ(genome_key(state.best.gait, state.best.properties, "low"),
            genome_key(state.partner.gait, state.partner.properties, "low"));
  EXPECT_EQ(state.best.fitness, recs.back().best);
  // Properties phase kept the best-guess member, so the gait phase's best carried over.
  EXPECT_GE(recs[2].best, recs[1].best);
}

TEST(Coevolution, FirstPhaseCanBeProperties) {
  EvolutionSettings s = small();
  s.first_phase = Phase::Properties;
  s.generations = 3;
  SerialEvaluator serial;
  const auto recs = run(s, serial);
  EXPECT_EQ(recs[0].phase, Phase::Properties);
  EXPECT_EQ(recs[2].phase, Phase::Gait);
}

TEST(Coevolution, SameSeedSameRunAndThreadsDoNotMatter) {
  SerialEvaluator serial;
  ThreadEvaluator threads(2);
  const auto a = run(small(), serial);
  const auto b = run(small(), threads);
  EvolutionSettings other = small();
  other.seed = 18;
  const auto c = run(other, serial);
  ASSERT_EQ(a.size(), b.size());
  bool differs = false;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].best, b[i].best);
    EXPECT_EQ(a[i].mean, b[i].mean);
    EXPECT_EQ(a[i].evaluations, b[i].evaluations);
    EXPECT_EQ(event_lines(a[i]), event_lines(b[i]));
    differs |= a[i].best != c[i].best || a[i].mean != c[i].mean;
  }
  EXPECT_TRUE(differs) << "another seed gave the same run";
}

TEST(Coevolution, ElitesAreNotEvaluatedAgain) {
  SerialEvaluator serial;
  const auto recs = run(small(), serial);
  // Generation 0 simulates the whole gait population; later generations of a phase only the
  // culled half's replacements; the first properties generation also re-uses the best guess.
  EXPECT_EQ(recs[0].evaluations, 4);
  EXPECT_LE(recs[1].evaluations, 2);
  EXPECT_LE(recs[2].evaluations, 3);
  EXPECT_LE(recs[3].evaluations, 2);
}

// The experiment planner budgets with planned_simulations: it must count what step() runs. Every
// generation but a phase switch simulates exactly the planned count (children are never exact
// copies); at a phase switch a phase whose best did not change re-uses more of the cache.
TEST(Coevolution, PlannedSimulationsAreTheOnesStepRuns) {
  struct Case {
    const char* name;
    EvolutionSettings settings;
  };
  std::vector<Case> cases;
  EvolutionSettings s = small();
  s.generations = 7;
  s.schedule = {{"low", 0, -1}, {"medlow", 3, -1}};  // mesh switch inside a phase
  cases.push_back({"switch inside a phase", s});
  s.schedule = {{"low", 0, -1}, {"medlow", 4, -1}};  // mesh and phase switch together
  cases.push_back({"switch with a phase", s});
  s.first_phase = Phase::Properties;
  cases.push_back({"properties first", s});
  s = small(Mode::Joint);
  s.generations = 4;
  s.schedule = {{"low", 0, -1}, {"medlow", 2, -1}};
  cases.push_back({"joint", s});
  s.mode = Mode::PropertiesOnly;
  cases.push_back({"properties only", s});
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    SerialEvaluator serial;
    const auto recs = run(c.settings, serial);
    ASSERT_EQ(recs.size(), static_cast<size_t>(c.settings.generations));
    for (const GenerationRecord& r : recs) {
      SCOPED_TRACE(r.generation);
      long long planned = 0;
      const auto parts = planned_simulations(c.settings, r.generation);
      for (const auto& [density, count] : parts) planned += count;
      EXPECT_EQ(parts.back().first, r.density);
      const bool mesh_switch = r.generation > 0 && r.density != recs[r.generation - 1].density;
      EXPECT_EQ(parts.size(), mesh_switch ? 2u : 1u);
      const bool phase_switch = r.generation > 0 && r.phase != recs[r.generation - 1].phase;
      if (phase_switch) {
        EXPECT_LE(r.evaluations, planned);
      } else {
        EXPECT_EQ(r.evaluations, planned);
      }
    }
  }
  // The counts themselves (population 4, 2 survivors, phases of 2): 4 at generation 0, 2 children,
  // 3 at a phase switch (the partner pairing is cached), and 4 more on a new mesh.
  s = small();
  s.schedule = {{"low", 0, -1}, {"medlow", 3, -1}};
  using Parts = std::vector<std::pair<std::string, long long>>;
  EXPECT_EQ(planned_simulations(s, 0), (Parts{{"low", 4}}));
  EXPECT_EQ(planned_simulations(s, 1), (Parts{{"low", 2}}));
  EXPECT_EQ(planned_simulations(s, 2), (Parts{{"low", 3}}));
  EXPECT_EQ(planned_simulations(s, 3), (Parts{{"low", 2}, {"medlow", 4}}));
  EXPECT_EQ(planned_simulations(s, 4), (Parts{{"medlow", 3}}));
  s.first_phase = Phase::Properties;  // the first gait phase holds no member paired with the partner
  EXPECT_EQ(planned_simulations(s, 2), (Parts{{"low", 4}}));
  EXPECT_EQ(planned_simulations(s, 4), (Parts{{"medlow", 3}}));
}

TEST(Coevolution, Baselines) {
  SerialEvaluator serial;
  EvolutionState state;
  EvolutionSettings s = small(Mode::Joint);
  s.generations = 3;
  for (const auto& r : run(s, serial)) EXPECT_EQ(r.phase, Phase::Joint);

  s = small(Mode::GaitOnly);
  s.generations = 3;
  s.initial_properties.friction = 1.2;
  for (const auto& r : run(s, serial, &state)) EXPECT_EQ(r.phase, Phase::Gait);
  EXPECT_EQ(state.best.properties.friction, 1.2);  // properties never evolve
  EXPECT_TRUE(state.properties.members.empty());

  s = small(Mode::PropertiesOnly);
  s.generations = 3;
  const Gait fixed = Evolution(s, problem(), serial).initial_state().partner.gait;
  const auto recs = run(s, serial, &state);
  for (const auto& r : recs) EXPECT_EQ(r.phase, Phase::Properties);
  EXPECT_EQ(genome_key(state.best.gait, {}, "x"), genome_key(fixed, {}, "x"));  // gait never evolves
  expect_best_never_decreases_within_a_mesh(recs);
}

TEST(Coevolution, ScheduleSwitchesAtTheConfiguredGenerationAndLogsTheTransfer) {
  EvolutionSettings s = small();
  s.generations = 5;
  s.schedule = {{"low", 0, -1}, {"medlow", 3, -1}};
  SerialEvaluator serial;
  const auto recs = run(s, serial);
  ASSERT_EQ(recs.size(), 5u);
  for (size_t g = 0; g < 5; ++g) EXPECT_EQ(recs[g].density, g < 3 ? "low" : "medlow") << g;
  const json::Json e = find_event(recs, "mesh", 3);
  ASSERT_FALSE(e.is_null());
  EXPECT_EQ(e["from"], "low");
  EXPECT_EQ(e["to"], "medlow");
  EXPECT_EQ(e["best_after"].get<double>(), recs[3].best);  // the generation ranks on the new mesh
  EXPECT_GE(e["best_before"].get<double>(), recs[2].best);  // elites kept their fitness
  if (e["best_before"].get<double>() > 0) {
    EXPECT_DOUBLE_EQ(e["transfer_ratio"].get<double>(), e["best_after"].get<double>() / e["best_before"].get<double>());
  }
  const double rho = e["rank_correlation"].get<double>();
  EXPECT_GE(rho, -1.0);
  EXPECT_LE(rho, 1.0);
  // The whole population was simulated on the new mesh (4 members, plus children on the old one).
  EXPECT_GE(recs[3].evaluations, 4);
  EXPECT_EQ(find_event(recs, "mesh", 4).is_null(), true);
  expect_best_never_decreases_within_a_mesh(recs);
}

TEST(Coevolution, ScheduleByHourAndBudgets) {
  EvolutionSettings s = small();
  s.schedule = {{"low", 0, -1}, {"medlow", -1, 0.5}};
  s.hours = 1.0;
  SerialEvaluator serial;
  const Evolution evo(s, problem(), serial);
  EXPECT_EQ(evo.density_of(100, 0.49), "low");
  EXPECT_EQ(evo.density_of(0, 0.5), "medlow");
  EvolutionState state;
  state.generation = 5;
  EXPECT_FALSE(evo.done(state));
  state.generation = 6;
  EXPECT_TRUE(evo.done(state));
  state.generation = 1;
  state.elapsed_seconds = 3600;
  EXPECT_TRUE(evo.done(state));
}

TEST(Coevolution, SettingsErrors) {
  SerialEvaluator serial;
  EvolutionSettings s = small();
  s.schedule = {{"low", 0, -1}, {"huge", 2, -1}};
  try {
    Evolution evo(s, problem(), serial);
    FAIL() << "unknown density accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("density \"huge\""), std::string::npos) << e.what();
  }
  s = small();
  s.ga.population = 1;
  EXPECT_THROW(Evolution(s, problem(), serial), Error);
}
