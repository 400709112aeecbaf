#pragma once
/// The thesis's genetic algorithm on one population: evaluate (through a fitness cache), sort by
/// fitness (ties by id), cull the weaker part, refill with mutated crossovers of two survivors.
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "softgait/evolve/problem.h"
#include "softgait/evolve/genome.h"

namespace softgait::evolve {

/// Which genes a population evolves; the others come from a partner at evaluation time.
enum class GeneSet { Gait, Properties, Both };
std::string to_string(GeneSet genes);

/// One member. Only the genes of its population's GeneSet are meaningful.
struct Individual {
  long long id = 0;  ///< unique within its population, increasing with birth
  Gait gait;
  Material properties;
  double fitness = 0;      ///< of the last evaluation
  bool evaluated = false;  ///< fitness is that of the current mesh and partner
  long long parent_a = -1, parent_b = -1;  ///< ids of the parents it was bred from; -1: drawn at random
};

/// A population and the ids it has used.
struct Population {
  GeneSet genes = GeneSet::Both;
  std::vector<Individual> members;
  long long next_id = 0;
  Individual best;  ///< best of its last evaluation (evaluated = false before the first)
};

/// GA parameters.
struct GaSettings {
  int population = 40;
  double cull_fraction = 0.5;  ///< fraction of the sorted population replaced each generation
  double mutation_scale = 0.2;  ///< sigma of a mutation step, as a fraction of the gene's range
};

/// Known evaluations by genome_key (gait + properties + density): the simulation is deterministic,
/// so an unchanged genome on an unchanged mesh and partner is never simulated twice.
using FitnessCache = std::map<std::string, Evaluation>;

/// The candidate an individual stands for: its own genes, the partner's for the rest.
Candidate candidate_of(const Individual& individual, GeneSet genes, const Candidate& partner);

/// Evaluate every member on `density` with `partner`, simulating only genomes missing from
/// `cache`. Returns the number of simulations run; `simulated` (optional) receives, in member
/// order, the id and the evaluation of each member whose genome was simulated now.
long evaluate(Population& population, const Candidate& partner, const std::string& density, const Problem& problem,
              Evaluator& evaluator, FitnessCache& cache,
              std::vector<std::pair<long long, Evaluation>>* simulated = nullptr);

/// Sort members by fitness, best first, ties by ascending id; sets population.best.
void sort_population(Population& population);

/// Number of survivors of a population of `size` (at least 2, at most size).
int survivor_count(int size, double cull_fraction);

/// Cull the sorted population to its survivors and refill it with children: two distinct
/// survivors, uniform crossover, one bounded mutation. Child `id` draws from
/// Rng(seed, generation, id ^ stream tag), so the result depends on nothing else.
void breed(Population& population, const GaSettings& settings, std::uint64_t seed, long long generation);

/// A new individual of `population` (next id) with the given genes.
Individual& add_member(Population& population, const Gait& gait, const Material& properties);

/// Spearman rank correlation of two equally long samples (average ranks for ties); 0 when either
/// is constant or n < 2.
double spearman(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace softgait::evolve
