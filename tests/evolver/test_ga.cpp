// GA on one population: cache (elites are not simulated again), sorting, culling, bounds,
// back-end independence, Spearman.
#include "softgait/evolve/ga.h"

#include <gtest/gtest.h>

#include <cmath>

#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

SimSettings short_sim() {
  SimSettings s;
  s.steps = 40;
  return s;
}

const Problem& voxel_problem() {
  static const VoxelRobot robot = voxel_quadruped(1);
  static const Problem problem("low", robot.mesh, robot.muscles, short_sim());
  return problem;
}

// Counts the candidates that reach the simulation.
class CountingEvaluator : public Evaluator {
 public:
  explicit CountingEvaluator(Evaluator& inner) : m_inner(inner) {}
  std::vector<Evaluation> evaluate(const Problem& p, const std::string& d, const std::vector<Candidate>& b) override {
    m_count += static_cast<long>(b.size());
    return m_inner.evaluate(p, d, b);
  }
  int workers() const override { return m_inner.workers(); }
  long count() const { return m_count; }

 private:
  Evaluator& m_inner;
  long m_count = 0;
};

Population random_gaits(int n, std::uint64_t seed) {
  Population p;
  p.genes = GeneSet::Gait;
  for (int i = 0; i < n; ++i) {
    Rng rng(seed, 0, static_cast<std::uint64_t>(i), RngPurpose::Initial);
    add_member(p, random_gait(rng, 8), Material{});
  }
  return p;
}

Candidate partner() { return Candidate{Gait{}, Material{}}; }

}  // namespace

TEST(Ga, SurvivorCount) {
  EXPECT_EQ(survivor_count(40, 0.5), 20);
  EXPECT_EQ(survivor_count(40, 0.25), 30);
  EXPECT_EQ(survivor_count(10, 0.95), 2);  // two parents at least
  EXPECT_EQ(survivor_count(5, 0.5), 3);    // ceil: cull at most the fraction
  EXPECT_EQ(survivor_count(6, 0.0), 6);
}

TEST(Ga, SortsByFitnessThenId) {
  Population p;
  p.genes = GeneSet::Gait;
  for (double f : {1.0, 3.0, 1.0, 3.0, -2.0}) add_member(p, {}, {}).fitness = f;
  sort_population(p);
  const std::vector<long long> ids = {1, 3, 0, 2, 4};
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(p.members[i].id, ids[i]);
  EXPECT_EQ(p.best.id, 1);
}

TEST(Ga, ElitesAreNotEvaluatedAgainAndBestNeverDecreases) {
  SerialEvaluator serial;
  CountingEvaluator counter(serial);
  FitnessCache cache;
  GaSettings ga;
  ga.population = 8;
  Population p = random_gaits(ga.population, 11);
  double best = kDivergedFitness;
  long expected = 0;
  for (int g = 0; g < 4; ++g) {
    long fresh = 0;
    for (const Individual& ind : p.members) fresh += !ind.evaluated;
    const long ran = evaluate(p, partner(), "low", voxel_problem(), counter, cache);
    expected += fresh;
    EXPECT_EQ(ran, fresh) << "generation " << g;
    EXPECT_EQ(counter.count(), expected);
    sort_population(p);
    EXPECT_GE(p.best.fitness, best) << "generation " << g;
    best = p.best.fitness;
    const std::vector<Individual> before = p.members;
    breed(p, ga, 11, g);
    ASSERT_EQ(p.members.size(), 8u);
    // Survivors are the best half, unchanged, still evaluated; children are new ids.
    for (int i = 0; i < 4; ++i) {
      EXPECT_EQ(p.members[i].id, before[i].id);
      EXPECT_TRUE(p.members[i].evaluated);
    }
    for (int i = 4; i < 8; ++i) {
      EXPECT_FALSE(p.members[i].evaluated);
      EXPECT_GE(p.members[i].id, 8 + 4 * g);
    }
  }
  // Evaluating the same population again runs nothing.
  for (Individual& ind : p.members) ind.evaluated = false;
  evaluate(p, partner(), "low", voxel_problem(), counter, cache);
  const long before = counter.count();
  for (Individual& ind : p.members) ind.evaluated = false;
  EXPECT_EQ(evaluate(p, partner(), "low", voxel_problem(), counter, cache), 0);
  EXPECT_EQ(counter.count(), before);
}

TEST(Ga, BreedingIsDeterministicAndStaysInBounds) {
  GaSettings ga;
  ga.population = 12;
  ga.mutation_scale = 1.0;
  Population a = random_gaits(12, 3);
  a.genes = GeneSet::Both;
  for (size_t i = 0; i < a.members.size(); ++i) a.members[i].fitness = static_cast<double>(i % 5);
  Population b = a;
  for (int g = 0; g < 30; ++g) {
    sort_population(a);
    sort_population(b);
    breed(a, ga, 5, g);
    breed(b, ga, 5, g);
    for (Individual& ind : a.members) ind.fitness = ind.gait[0].period;
    for (Individual& ind : b.members) ind.fitness = ind.gait[0].period;
  }
  ASSERT_EQ(a.members.size(), b.members.size());
  for (size_t i = 0; i < a.members.size(); ++i) {
    EXPECT_EQ(genome_key(a.members[i].gait, a.members[i].properties, "x"),
              genome_key(b.members[i].gait, b.members[i].properties, "x"));
    check_bounds(a.members[i].gait, a.members[i].properties, {}, "child");  // throws if out of bounds
  }
  // Another seed breeds other children.
  Population c = random_gaits(12, 3);
  c.genes = GeneSet::Both;
  sort_population(c);
  Population d = c;
  breed(c, ga, 5, 0);
  breed(d, ga, 6, 0);
  EXPECT_NE(genome_key(c.members.back().gait, c.members.back().properties, "x"),
            genome_key(d.members.back().gait, d.members.back().properties, "x"));
}

TEST(Ga, PropertiesPopulationBreedsOnlyProperties) {
  GaSettings ga;
  ga.population = 6;
  Population p;
  p.genes = GeneSet::Properties;
  for (int i = 0; i < 6; ++i) {
    Rng rng(1, 0, static_cast<std::uint64_t>(i), RngPurpose::Initial);
    add_member(p, {}, random_material(rng)).fitness = i;
  }
  sort_population(p);
  breed(p, ga, 1, 0);
  for (const Individual& ind : p.members) {
    EXPECT_TRUE(ind.gait.empty());
    check_bounds({}, ind.properties, {}, "child");
  }
}

TEST(Ga, SerialAndThreadedEvaluationGiveIdenticalResults) {
  Population a = random_gaits(6, 21), b = a;
  FitnessCache ca, cb;
  SerialEvaluator serial;
  ThreadEvaluator threads(2);
  EXPECT_EQ(threads.workers(), 2);
  evaluate(a, partner(), "low", voxel_problem(), serial, ca);
  evaluate(b, partner(), "low", voxel_problem(), threads, cb);
  for (size_t i = 0; i < a.members.size(); ++i) EXPECT_EQ(a.members[i].fitness, b.members[i].fitness);
  // The fitness is a real simulation result: not all equal.
  bool differ = false;
  for (const Individual& ind : a.members) differ |= ind.fitness != a.members[0].fitness;
  EXPECT_TRUE(differ);
}

TEST(Ga, SpearmanKnownAnswers) {
  EXPECT_DOUBLE_EQ(spearman({1, 2, 3, 4}, {10, 20, 30, 40}), 1.0);
  EXPECT_DOUBLE_EQ(spearman({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0);
  // Ties get average ranks: ranks (1, 2, 3.5, 5, 3.5), r = 8 / sqrt(10 x 9.5).
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {5, 6, 7, 8, 7}), 8.0 / std::sqrt(95.0), 1e-15);
  EXPECT_EQ(spearman({1, 1, 1}, {1, 2, 3}), 0.0);
}
