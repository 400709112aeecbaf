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

/// Bounds of the evolved properties: a region the default time step simulates on the shipped
/// robot's meshes, retries included (the measurements: docs/evolution.md, Genome). Damping below
/// about half the substep is unstable with explicit elasticity (0.004 s at the default 1/120 s),
/// hence the lower bound. Poisson ratios near 0.5 make the volume term too stiff. Stiffer or less
/// damped bodies drive nodes through the ground contact at the default step; a study of them
/// raises `substeps` and edits these bounds. Finer meshes need shorter steps at the stiff, lightly
/// damped corner: SimSettings::max_substeps retries them.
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
