#pragma once
/// A genome: the gait (one square wave per muscle) and the material properties, with the bounds
/// the evolution keeps them in, random draws, one-gene mutation, crossover and the JSON genome file
/// (docs/evolution.md).
#include <string>
#include <vector>

#include "softgait/evolve/material.h"
#include "softgait/evolve/rng.h"
#include "softgait/evolve/simulate.h"

namespace softgait::evolve {

/// Gait bounds: period in s, duty as a fraction; a phase lies in [0, period).
inline constexpr Range kPeriodRange{0.25, 4.0};
inline constexpr Range kDutyRange{0.05, 0.95};

/// #M muscle waves, in the order of the density's muscles.
using Gait = std::vector<MuscleWave>;

/// Gait and properties, with the muscle names the gait was made for.
struct Genome {
  std::vector<std::string> muscles;  ///< #M names, same order as gait
  Gait gait;                         ///< #M waves
  Material properties;
};

/// A random gait of `muscle_count` waves, uniform within the bounds.
Gait random_gait(Rng& rng, size_t muscle_count);
/// Random properties, uniform within the four k...Range bounds.
Material random_material(Rng& rng);
/// Change one gene, chosen uniformly among the 3 #M gait genes (`gait` true) and the 4 property
/// genes (`properties` true), by a normal step of sigma = scale x its range, reflected into bounds.
void mutate(Rng& rng, Gait* gait, Material* properties, double scale);
/// Uniform crossover: each muscle's wave and each property from either parent.
Gait crossover(Rng& rng, const Gait& a, const Gait& b);
Material crossover(Rng& rng, const Material& a, const Material& b);

/// Throw Error (`file: element: what, expected what`) if a wave or property is outside its bounds.
void check_bounds(const Gait& gait, const Material& properties, const std::vector<std::string>& muscles,
                  const std::string& file);

/// Throw Error (`file: element: what, expected what`) unless `genome` has one wave per muscle name,
/// every gene within its bounds and, when `expected` is non-empty, exactly those muscle names in
/// that order: the checks a genome file gets (parse_genome), for genomes made in memory.
void check_genome(const Genome& genome, const std::vector<std::string>& expected, const std::string& file);

/// Genome file text. `extra` (a JSON object's text, may be empty) adds "fitness", "density", ...
std::string format_genome(const Genome& genome, const std::string& extra_json = {});
/// Parse a genome file; checks bounds, and, when `expected_muscles` is non-empty, that the muscle
/// names match them in number and order. `file` names it in errors.
Genome parse_genome(const std::string& text, const std::string& file,
                    const std::vector<std::string>& expected_muscles = {});
/// read_file + parse_genome.
Genome read_genome(const std::string& path, const std::vector<std::string>& expected_muscles = {});

/// How a genome is laid out as one flat vector, for optimisers that want an array: 3 #M + 4 genes,
/// per muscle in gait order its period, duty and phase, then the kMaterialProperties in order.
enum class GeneScale {
  /// Every gene mapped linearly onto [0, 1]: period, duty and the properties from their bounds, the
  /// phase as a fraction of its period (1 is the same wave as 0).
  Unit,
  /// Physical units (s, a fraction, Pa, ...). A phase may take any value in [0, kPeriodRange.hi]
  /// and is read modulo its period (the same wave).
  Physical,
};
/// One gene of the flat layout: "MUSCLE.period", "MUSCLE.duty", "MUSCLE.phase" or a property name.
struct GeneInfo {
  std::string name;
  std::string unit;  ///< "" for a dimensionless gene; "" for every gene under GeneScale::Unit
  double lo = 0, hi = 1;  ///< the bounds a vector's value must lie in
};
/// The 3 #M + 4 genes of a genome for `muscles` under `scale`.
std::vector<GeneInfo> gene_layout(const std::vector<std::string>& muscles, GeneScale scale);
/// The genes of `genome` as a flat vector under `scale` (gene_layout's order).
std::vector<double> to_vector(const Genome& genome, GeneScale scale);
/// The genome a flat vector encodes for `muscles`. Throws Error naming the first gene out of its
/// gene_layout bounds (or not finite) and a length other than 3 #M + 4.
Genome from_vector(const std::vector<double>& genes, const std::vector<std::string>& muscles, GeneScale scale);

/// Exact identity of a (gait, properties) pair on a density: a hash of the doubles' bits.
std::string genome_key(const Gait& gait, const Material& properties, const std::string& density);
/// Identity of a (gait, properties) pair on no particular density: 32 hex digits (individuals.csv's
/// and genomes.jsonl's `genome`).
std::string genome_hash(const Gait& gait, const Material& properties);

}  // namespace softgait::evolve
