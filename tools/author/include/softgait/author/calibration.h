#pragma once
/// Muscle strength calibration across densities: a coarse mesh of linear tets is stiffer than a
/// fine one and loses thin parts of the body, so the same force strains it less (or, where a leg is
/// thinner, more). Each muscle's force on each density is scaled so that its static strain on the
/// free body equals the one on the bundle's densest mesh: linear-elastic, and (by default) at the
/// default muscle strength in the evolver's nonlinear material, where a coarse mesh also stiffens
/// more under large strain.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/elasticity.h"

namespace softgait::author {

/// The largest mesh calibrated. Its sparse factorisation grows about as vertices^2.2, and under
/// Elasticity::NodalBlend each node couples to its neighbours' neighbours, so the factor holds about
/// 3 times the entries it has per tet (performance.md has what a build costs).
inline constexpr int kMaxCalibrationVertices = 60000;

/// The largest mesh calibrated in the nonlinear material: a Newton solve per muscle and Poisson
/// ratio, each iteration a sparse factorisation, costs far more than the linear solve.
inline constexpr int kMaxNonlinearCalibrationVertices = 1500;

/// The muscle strength at which the nonlinear calibration matches coarse meshes under `elasticity`
/// by default: the evolver's default strength per tet; half of it under Elasticity::NodalBlend,
/// where at the default several of the shipped robot's leg muscles have no static equilibrium at
/// Poisson ratio 0 and 0.25 (the softer body folds: a limit point near 0.35 contraction).
inline double default_match_strength(Elasticity elasticity) {
  return elasticity == Elasticity::NodalBlend ? 0.5 * kDefaultMuscleStrength : kDefaultMuscleStrength;
}

enum class CalibrationMethod {
  Linear,     ///< linear-elastic static strain, densest mesh / this mesh
  Nonlinear,  ///< Linear, then coarse meshes matched in the nonlinear material (see calibrate_muscles)
};

/// The method named `name` ("nonlinear" or "linear"), or none for any other name.
std::optional<CalibrationMethod> calibration_method(const std::string& name);

/// Static strain of each muscle per unit force on the free body (no gravity, no ground, rest
/// shape), linear elasticity at Young's modulus 1 and Poisson ratio `nu`, integrated over the mesh as
/// `elasticity` says (as the evolver will simulate it): the relative shortening
/// of the distance between its two end centroids (ends as muscle_ends at kMuscleRadius) when
/// equal and opposite unit forces pull them together, spread over each end's nodes by mass.
/// Throws Error if the mesh is larger than kMaxCalibrationVertices, is not one connected piece, or
/// its stiffness matrix cannot be factored. With `mirror`, a mesh that is its own mirror image
/// across that plane (mirror_map) is solved as its symmetric and antisymmetric halves, about half
/// the work; the strains agree with the whole mesh's to rounding.
std::vector<double> muscle_compliance(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu,
                                      Elasticity elasticity = kDefaultElasticity,
                                      const std::optional<Plane>& mirror = std::nullopt);

/// Static contraction of each muscle on the free body when it alone pulls with `load[k]` (N at
/// Young's modulus 1): the relative shortening of the distance between its end centroids at the
/// equilibrium of the evolver's material (stable Neo-Hookean, small-strain Young's modulus 1 and
/// Poisson ratio nu, integrated as `elasticity` says), found by Newton's method from the rest
/// shape. At small loads it is muscle_compliance times the load. Throws Error if a solve does not converge.
std::vector<double> muscle_contraction(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu,
                                       const std::vector<double>& load, Elasticity elasticity = kDefaultElasticity);

/// Sets every muscle's strength_scale on every density, at each of kCalibrationPoissonRatios.
/// Linear: the compliance on the density with the most vertices over the compliance on that
/// density. Nonlinear: the same on the match mesh (the density with the most vertices up to
/// kMaxNonlinearCalibrationVertices) and every denser one; on each coarser density, the scale at
/// which the muscle's muscle_contraction at `match_strength` (times kMuscleReferenceArea; none:
/// default_match_strength) equals the match mesh's at its scale. All densities must hold the same
/// muscles in the same order. Runs the solves on up to `threads` threads (0: every usable CPU); the result
/// does not depend on the number. Returns what was done, for the bundle's manifest (none when the
/// densities have no muscles); `match` stays empty when no density is coarser than the match mesh.
/// With `mirror`, on each density that is its own mirror image across it (mirror_map) the linear
/// solves split into the symmetric and antisymmetric halves (muscle_compliance), and a muscle
/// whose ends are the mirror images of an earlier muscle's ends is not solved: it takes that
/// muscle's scales, so that mirrored muscles pull alike to the last bit.
std::optional<MuscleCalibration> calibrate_muscles(std::vector<Density>& densities, int threads = 0,
                                                  CalibrationMethod method = CalibrationMethod::Nonlinear,
                                                  Elasticity elasticity = kDefaultElasticity,
                                                  std::optional<double> match_strength = std::nullopt,
                                                  const std::optional<Plane>& mirror = std::nullopt);

}  // namespace softgait::author
