#pragma once
/// How the stable Neo-Hookean energy is integrated over a mesh of linear tets: the evolver's
/// simulation and the author's muscle calibration (which must integrate it as the simulation will)
/// share the choice, and a bundle records the one its muscles were calibrated for.
#include <optional>
#include <string>

namespace softgait {

enum class Elasticity {
  /// Per tet, the standard linear tet: too stiff in bending on coarse meshes (locking), the more so
  /// the closer Poisson's ratio is to 0.5.
  Tet,
  /// The volumetric energy and half of the deviatoric energy at the nodes, on each node's
  /// volume-averaged deformation gradient, the other half of the deviatoric energy per tet (an
  /// alpha-FEM / averaged-nodal-pressure blend): a coarse mesh bends nearly as a fine one does.
  NodalBlend,
};

/// The evolver's default (SimSettings::elasticity) and the author's (the spec's muscles.elasticity).
/// NodalBlend since commit b9ba38c: coarse meshes bend and muscles contract them as the
/// fine ones do (docs/design.md, One robot at every density); Tet before.
inline constexpr Elasticity kDefaultElasticity = Elasticity::NodalBlend;
/// The commit that made NodalBlend the default, named where a bundle of before is refused.
inline constexpr const char* kNodalDefaultCommit = "b9ba38c";

/// The deviatoric energy's share at the nodes under Elasticity::NodalBlend (alpha-FEM's 1/2).
inline constexpr double kNodalDeviatoricFraction = 0.5;

/// "tet" or "nodal": the experiment key `elasticity` and the bundle's calibration field.
inline std::string to_string(Elasticity elasticity) { return elasticity == Elasticity::NodalBlend ? "nodal" : "tet"; }

/// The formulation named `name` ("tet" or "nodal"), or none for any other name.
inline std::optional<Elasticity> elasticity_named(const std::string& name) {
  if (name == "tet") return Elasticity::Tet;
  if (name == "nodal") return Elasticity::NodalBlend;
  return std::nullopt;
}

}  // namespace softgait
