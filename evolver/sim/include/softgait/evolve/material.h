#pragma once
/// The four evolved material properties, in physical units, with the bounds a genome may take.
/// The same Material gives the same continuum material at every mesh density.
namespace softgait::evolve {

/// An isotropic, viscous, Neo-Hookean solid on a Coulomb-friction ground.
struct Material {
  double shear_modulus = 17857.142857142857;  ///< Pa, stretching stiffness (default: E 50 kPa at nu 0.4)
  double poisson_ratio = 0.4;                 ///< volume stiffness, dimensionless, below 0.49
  double damping = 0.01;                      ///< s, viscosity / stiffness (strain-rate damping time)
  double friction = 0.8;                      ///< Coulomb coefficient against the ground
};

/// Closed interval [lo, hi] of one property.
struct Range {
  double lo, hi;
};

/// Bounds of the evolved properties: the region the 1/240 s substep (the default until 2026-12-17,
/// under Bullet's contact test) simulates on the shipped robot's low to med meshes. Damping below
/// ~dt/2 of the substep is unstable with explicit elasticity (0.002 s at 1/240 s, 0.004 s at the
/// default 1/120 s), hence the lower bound (2.4x that limit at 1/240 s, now 1.2x). At 1/120 s the
/// corners of the bounds run with retries (none of 64 simulations at the damping floor ended
/// diverged), but evolution drives genomes to the stiff, lightly damped corner, where a third of
/// them blow up at 2 substeps and are retried at 4 (docs/evolution.md, docs/results.md).
/// Poisson ratios near 0.5 make the explicit volume term too stiff. Above ~3e4 Pa shear modulus or
/// ~0.05 s damping, muscle pulls drive nodes through the ground contact (Bullet's projection
/// contact under a stiff implicit solve): at 1e5 Pa every random gait tried diverged within 2-200 steps, at 5e4 one in five (docs/evolution.md). Studies of
/// stiffer bodies raise `substeps` (16 substeps simulate 1e5 Pa) and edit these bounds. Finer meshes
/// need shorter steps at the stiff, lightly damped corner of these bounds (genomes evolved there
/// blow up on med at 4 substeps and hold at 8): SimSettings::max_substeps retries them.
inline constexpr Range kShearModulusRange{5.0e3, 3.0e4};
inline constexpr Range kPoissonRatioRange{0.0, 0.45};
inline constexpr Range kDampingRange{0.005, 0.05};
inline constexpr Range kFrictionRange{0.05, 1.5};

/// One evolved property: its key in genome files, configs, checkpoints and reports, its unit, its
/// evolution bounds, its Material member (whose initialiser is its default) and what it is.
struct MaterialProperty {
  const char* name;
  const char* unit;  ///< "" for a dimensionless property
  Range bounds;
  double Material::*member;
  const char* description;
};
/// The evolved properties, in genome order: the one list the genome reader and writer, the
/// mutation, the config, the checkpoint and the CLI go through.
inline constexpr MaterialProperty kMaterialProperties[4] = {
    {"shear_modulus", "Pa", kShearModulusRange, &Material::shear_modulus, "stretching stiffness"},
    {"poisson_ratio", "", kPoissonRatioRange, &Material::poisson_ratio, "volume stiffness (Poisson's ratio)"},
    {"damping", "s", kDampingRange, &Material::damping, "viscosity over stiffness (strain-rate damping time)"},
    {"friction", "", kFrictionRange, &Material::friction, "Coulomb coefficient against the ground"},
};

/// Young's modulus E = 2 mu (1 + nu), in Pa.
inline double youngs_modulus(const Material& m) { return 2.0 * m.shear_modulus * (1.0 + m.poisson_ratio); }
/// Lame's first parameter lambda = 2 mu nu / (1 - 2 nu), in Pa.
inline double lame_lambda(const Material& m) {
  return 2.0 * m.shear_modulus * m.poisson_ratio / (1.0 - 2.0 * m.poisson_ratio);
}

/// Throws Error naming the first property that is non-finite or physically meaningless
/// (mu <= 0, nu outside [0, 0.49), damping < 0, friction < 0). The evolution bounds above are
/// not enforced here, so studies may step outside them.
void validate(const Material& material);

}  // namespace softgait::evolve
