#include "softgait/evolve/ga.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "softgait/error.h"

namespace softgait::evolve {

std::string to_string(GeneSet genes) {
  switch (genes) {
    case GeneSet::Gait: return "gait";
    case GeneSet::Properties: return "properties";
    default: return "joint";
  }
}

Candidate candidate_of(const Individual& individual, GeneSet genes, const Candidate& partner) {
  Candidate c;
  c.gait = genes == GeneSet::Properties ? partner.gait : individual.gait;
  c.properties = genes == GeneSet::Gait ? partner.properties : individual.properties;
  return c;
}

long evaluate(Population& population, const Candidate& partner, const std::string& density, const Problem& problem,
              Evaluator& evaluator, FitnessCache& cache,
              std::vector<std::pair<long long, Evaluation>>* simulated) {
  std::vector<Candidate> batch;
  std::vector<std::string> keys;
  std::vector<size_t> owner;  // first member index of each batch entry
  std::vector<std::string> member_keys(population.members.size());
  for (size_t i = 0; i < population.members.size(); ++i) {
    Candidate c = candidate_of(population.members[i], population.genes, partner);
    member_keys[i] = genome_key(c.gait, c.properties, density);
    if (cache.count(member_keys[i])) continue;
    if (std::find(keys.begin(), keys.end(), member_keys[i]) != keys.end()) continue;  // duplicate child
    keys.push_back(member_keys[i]);
    owner.push_back(i);
    batch.push_back(std::move(c));
  }
  if (!batch.empty()) {
    const std::vector<Evaluation> results = evaluator.evaluate(problem, density, batch);
    if (results.size() != batch.size()) throw Error("evaluator returned the wrong number of results");
    for (size_t j = 0; j < batch.size(); ++j) {
      cache[keys[j]] = results[j];
      if (simulated) simulated->emplace_back(population.members[owner[j]].id, results[j]);
    }
  }
  for (size_t i = 0; i < population.members.size(); ++i) {
    population.members[i].fitness = cache.at(member_keys[i]).fitness;
    population.members[i].evaluated = true;
  }
  return static_cast<long>(batch.size());
}

void sort_population(Population& population) {
  std::stable_sort(population.members.begin(), population.members.end(),
                   [](const Individual& a, const Individual& b) {
                     if (a.fitness != b.fitness) return a.fitness > b.fitness;
                     return a.id < b.id;
                   });
  if (!population.members.empty()) population.best = population.members.front();
}

int survivor_count(int size, double cull_fraction) {
  int keep = static_cast<int>(std::ceil(size * (1.0 - cull_fraction) - 1e-9));
  return std::max(std::min(keep, size), std::min(2, size));
}

Individual& add_member(Population& population, const Gait& gait, const Material& properties) {
  Individual ind;
  ind.id = population.next_id++;
  ind.gait = gait;
  ind.properties = properties;
  population.members.push_back(std::move(ind));
  return population.members.back();
}

void breed(Population& population, const GaSettings& settings, std::uint64_t seed, long long generation) {
  const int size = settings.population;
  const int keep = survivor_count(static_cast<int>(population.members.size()), settings.cull_fraction);
  population.members.resize(static_cast<size_t>(keep));
  const std::uint64_t tag = static_cast<std::uint64_t>(population.genes) << 56;
  while (static_cast<int>(population.members.size()) < size) {
    const long long id = population.next_id;
    Rng rng(seed, static_cast<std::uint64_t>(generation), static_cast<std::uint64_t>(id) ^ tag, RngPurpose::Breed);
    const size_t a = rng.index(static_cast<std::uint64_t>(keep));
    size_t b = keep > 1 ? rng.index(static_cast<std::uint64_t>(keep - 1)) : a;
    if (keep > 1 && b >= a) ++b;
    const Individual& pa = population.members[a];
    const Individual& pb = population.members[b];
    Gait gait;
    Material properties;
    if (population.genes != GeneSet::Properties) gait = crossover(rng, pa.gait, pb.gait);
    if (population.genes != GeneSet::Gait) properties = crossover(rng, pa.properties, pb.properties);
    mutate(rng, population.genes != GeneSet::Properties ? &gait : nullptr,
           population.genes != GeneSet::Gait ? &properties : nullptr, settings.mutation_scale);
    const long long parent_a = pa.id, parent_b = pb.id;  // add_member may move the members
    Individual& child = add_member(population, gait, properties);
    child.evaluated = false;
    child.parent_a = parent_a;
    child.parent_b = parent_b;
  }
}

namespace {
std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<size_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    const double avg = 0.5 * static_cast<double>(i + j) + 1.0;
    for (size_t k = i; k <= j; ++k) r[order[k]] = avg;
    i = j + 1;
  }
  return r;
}
}  // namespace

double spearman(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size() || a.size() < 2) return 0;
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n;
  const double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  if (saa <= 0 || sbb <= 0) return 0;
  return sab / std::sqrt(saa * sbb);
}

}  // namespace softgait::evolve
