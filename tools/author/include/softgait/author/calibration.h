#pragma once
/// Muscle strength calibration across densities: a coarse mesh of linear tets is stiffer than a
/// fine one and loses thin parts of the body, so the same force strains it less (or, where a leg is
/// thinner, more). Each muscle's force on each density is scaled so that its linear-elastic static
/// strain on the free body equals the one on the bundle's densest mesh.
#include <array>
#include <vector>

#include "softgait/bundle.h"

namespace softgait::author {

/// The largest mesh calibrated (its sparse factorization grows about as vertices^2.2; at 10 000
/// vertices one takes about 4 s).
inline constexpr int kMaxCalibrationVertices = 60000;

/// Static strain of each muscle per unit force on the free body (no gravity, no ground, rest
/// shape), linear elasticity at Young's modulus 1 and Poisson ratio `nu`: the relative shortening
/// of the distance between its two end centroids (ends as muscle_ends at kMuscleRadius) when
/// equal and opposite unit forces pull them together, spread over each end's nodes by mass.
/// Throws Error if the mesh is larger than kMaxCalibrationVertices, is not one connected piece, or
/// its stiffness matrix cannot be factored.
std::vector<double> muscle_compliance(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu);

/// Sets every muscle's strength_scale on every density to the compliance on the density with the
/// most vertices over the compliance on that density, at each of kCalibrationPoissonRatios. All
/// densities must hold the same muscles in the same order. Runs the solves on up to `threads`
/// threads (0: all cores); the result does not depend on the number.
void calibrate_muscles(std::vector<Density>& densities, int threads = 0);

}  // namespace softgait::author
