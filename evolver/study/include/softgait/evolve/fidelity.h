#pragma once
/// How alike a bundle's densities behave: the measures of "one robot at every density"
/// (docs/evolution.md, "How alike are the densities"). Each density of the bundle is simulated with
/// the same material and the same muscles, and compared with a reference density.
#include <functional>
#include <string>
#include <vector>

#include "softgait/evolve/material.h"
#include "softgait/evolve/modes.h"
#include "softgait/evolve/simulate.h"

namespace softgait::evolve {

struct FidelityOptions {
  std::string bundle;                  ///< bundle folder
  std::vector<std::string> densities;  ///< densities to compare (empty: all of the bundle's)
  std::string reference;               ///< the density the others are compared with (empty: the last)
  Material material;                   ///< the one material every simulation uses
  SimSettings sim;                     ///< settings of every simulation (steps and world are set per measure)
  long settle_steps = 120;             ///< steps on the ground with muscles off before anything is read
  long fire_steps = 90;                ///< steps a muscle pulls alone (after settling, or from rest when free)
  int modes = 6;                       ///< lowest vibration modes of the free body per density (rest_modes; 0: none)
  std::function<void(const std::string&)> progress;  ///< one line per density measured (optional)
};

/// One density's measures.
struct DensityFidelity {
  std::string density;
  int vertices = 0, tets = 0;
  double volume = 0;           ///< m^3, the tet mesh's rest volume
  double settled_height = 0;   ///< m, centre-of-mass height after settle_steps with muscles off
  std::string settle_status;   ///< empty when the settling run ended ok, else its divergence reason
  int contact_nodes = 0;       ///< nodes within twice the contact margin of the ground once settled
  /// #M, relative shortening of each muscle's end centroids, fired alone after settling on the
  /// ground (from the settled length to the length fire_steps later) and on the free body (no
  /// gravity, no ground, from rest). NaN where that simulation diverged.
  std::vector<double> ground_contraction, free_contraction;
  /// The free body's lowest FidelityOptions::modes vibration modes at rest under the simulation's
  /// elasticity (softgait/evolve/modes.h); empty above kMaxModalVertices vertices.
  std::vector<RestMode> modes;
};

struct FidelityReport {
  std::string reference;
  std::vector<std::string> muscles;      ///< #M names, in the bundle's order
  std::vector<DensityFidelity> densities;
};

/// Simulate every measure on every density. Throws Error naming the bundle and listing its
/// densities for an unknown density, or when the densities' muscles differ.
FidelityReport measure_fidelity(const FidelityOptions& options);

/// A markdown report: per density its size, volume and settled height against the reference; per
/// muscle its contraction on the ground and on the free body against the densities' mean, with how
/// many muscles lie within +-15% on every density; and per density its vibration modes' frequencies
/// and damping ratios against the reference's, mode by mode in order of frequency.
std::string format_fidelity(const FidelityReport& report);
/// The same as JSON.
std::string format_fidelity_json(const FidelityReport& report);

}  // namespace softgait::evolve
