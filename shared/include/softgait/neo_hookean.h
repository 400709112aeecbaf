#pragma once
/// The stable Neo-Hookean material (Smith et al. 2018) of the evolver's simulation and of the
/// author's muscle calibration, which must strain a mesh as the simulation will: one element's
/// energy, first Piola stress and the stress's differential, from the element's deformation
/// gradient F given by its columns.
///
/// Written once for a scalar (T = double) and for the simulation's SIMD lanes (T a GCC vector of
/// doubles): the same operations in the same order, so every lane rounds as the scalar does (the
/// simulation compiles its callers with -ffp-contract=off).
#include <cmath>

#if defined(__GNUC__)
#define SOFTGAIT_NH_INLINE __attribute__((always_inline)) inline
#else
#define SOFTGAIT_NH_INLINE inline
#endif

namespace softgait {

/// A column of F (or of a stress): three scalars or three lanes of scalars.
template <class T>
struct Vec3Of {
  T x, y, z;
};

/// The stable Neo-Hookean moduli mu', lambda' whose small strains have shear modulus `shear` and
/// Lame parameter `lame_lambda` (Smith et al. 2018: mu' = 4/3 mu, lambda' = lambda + 5/6 mu).
struct NeoHookeanModuli {
  double mu = 0, lambda = 0;
};
inline NeoHookeanModuli stable_neo_hookean_moduli(double shear, double lame_lambda) {
  return {4.0 / 3.0 * shear, lame_lambda + 5.0 / 6.0 * shear};
}

/// One term of an element's energy density, s (Psi(F) - Psi(I)) + v kappa/2 (J - 1)^2, with Psi the
/// stable Neo-Hookean energy of moduli mu, lambda and kappa = lambda - mu/8, the small-strain bulk
/// modulus (so that Psi - kappa/2 (J - 1)^2 is deviatoric at small strain). v = 0: no volumetric term.
struct NeoHookeanTerm {
  double mu = 0, lambda = 0, kappa = 0, s = 1, v = 0;

  /// The whole energy, per tet (Elasticity::Tet).
  static NeoHookeanTerm whole(NeoHookeanModuli m) { return {m.mu, m.lambda, m.lambda - m.mu / 8.0, 1.0, 0.0}; }
  /// Elasticity::NodalBlend with a the deviatoric fraction at the nodes: per tet (1 - a) of the
  /// deviatoric energy; per node, on its volume-averaged F, a of it and all of the volumetric energy.
  static NeoHookeanTerm blend_per_tet(NeoHookeanModuli m, double a) {
    return {m.mu, m.lambda, m.lambda - m.mu / 8.0, 1.0 - a, -(1.0 - a)};
  }
  static NeoHookeanTerm blend_per_node(NeoHookeanModuli m, double a) {
    return {m.mu, m.lambda, m.lambda - m.mu / 8.0, a, 1.0 - a};
  }
};

namespace neo_hookean_detail {
template <class T>
SOFTGAIT_NH_INLINE T dot(const Vec3Of<T>& a, const Vec3Of<T>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class T>
SOFTGAIT_NH_INLINE Vec3Of<T> cross(const Vec3Of<T>& a, const Vec3Of<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T>
SOFTGAIT_NH_INLINE T frobenius2(const Vec3Of<T> f[3]) {
  return (dot(f[0], f[0]) + dot(f[1], f[1])) + dot(f[2], f[2]);
}
}  // namespace neo_hookean_detail

/// The term's energy density at F (zero at rest; J <= 0 is the caller's to refuse: the energy
/// stays finite there).
inline double neo_hookean_energy(const NeoHookeanTerm& m, const Vec3Of<double> f[3]) {
  using namespace neo_hookean_detail;
  const double J = dot(f[0], cross(f[1], f[2]));
  const double ic = frobenius2(f);
  const double alpha = 1.0 + 0.75 * m.mu / m.lambda;
  // Psi(F) - Psi(I), Psi(I) = lambda/2 (1 - alpha)^2 + mu/2 log 4
  const double psi = 0.5 * m.mu * (ic - 3.0) + 0.5 * m.lambda * (J - 1.0) * (J + 1.0 - 2.0 * alpha) -
                     0.5 * m.mu * std::log((ic + 1.0) / 4.0);
  double e = m.s * psi;
  if (m.v != 0) e = e + m.v * 0.5 * m.kappa * (J - 1.0) * (J - 1.0);
  return e;
}

/// The first Piola stress dE/dF, by columns.
template <class T>
SOFTGAIT_NH_INLINE void neo_hookean_stress(const NeoHookeanTerm& m, const Vec3Of<T> f[3], Vec3Of<T> p[3]) {
  using namespace neo_hookean_detail;
  const Vec3Of<T> c[3] = {cross(f[1], f[2]), cross(f[2], f[0]), cross(f[0], f[1])};  // dJ/dF
  const T J = dot(f[0], c[0]);
  const T ic = frobenius2(f);
  const T c1 = m.s * m.mu * (1.0 - 1.0 / (ic + 1.0));
  T c2 = m.s * (m.lambda * (J - 1.0) - 0.75 * m.mu);
  if (m.v != 0) c2 = c2 + m.v * m.kappa * (J - 1.0);
  for (int j = 0; j < 3; ++j)
    p[j] = {c1 * f[j].x + c2 * c[j].x, c1 * f[j].y + c2 * c[j].y, c1 * f[j].z + c2 * c[j].z};
}

/// The stress's differential dP along dF, by columns (the Hessian of the energy applied to dF).
template <class T>
SOFTGAIT_NH_INLINE void neo_hookean_stress_differential(const NeoHookeanTerm& m, const Vec3Of<T> f[3],
                                                        const Vec3Of<T> df[3], Vec3Of<T> dp[3]) {
  using namespace neo_hookean_detail;
  auto add = [](const Vec3Of<T>& a, const Vec3Of<T>& b) { return Vec3Of<T>{a.x + b.x, a.y + b.y, a.z + b.z}; };
  const Vec3Of<T> c[3] = {cross(f[1], f[2]), cross(f[2], f[0]), cross(f[0], f[1])};
  const Vec3Of<T> dc[3] = {add(cross(df[1], f[2]), cross(f[1], df[2])), add(cross(df[2], f[0]), cross(f[2], df[0])),
                           add(cross(df[0], f[1]), cross(f[0], df[1]))};
  const T J = dot(f[0], c[0]);
  const T ic = frobenius2(f);
  const T fdf = (dot(f[0], df[0]) + dot(f[1], df[1])) + dot(f[2], df[2]);
  const T cdf = (dot(c[0], df[0]) + dot(c[1], df[1])) + dot(c[2], df[2]);
  const T k1 = m.s * m.mu * (1.0 - 1.0 / (ic + 1.0));
  const T k2 = m.s * 2.0 * m.mu * fdf / ((ic + 1.0) * (ic + 1.0));
  double volumetric = m.s * m.lambda;
  if (m.v != 0) volumetric = volumetric + m.v * m.kappa;
  const T k3 = volumetric * cdf;
  T k4 = m.s * (m.lambda * (J - 1.0) - 0.75 * m.mu);
  if (m.v != 0) k4 = k4 + m.v * m.kappa * (J - 1.0);
  for (int j = 0; j < 3; ++j)
    dp[j] = {((k1 * df[j].x + k2 * f[j].x) + k3 * c[j].x) + k4 * dc[j].x,
             ((k1 * df[j].y + k2 * f[j].y) + k3 * c[j].y) + k4 * dc[j].y,
             ((k1 * df[j].z + k2 * f[j].z) + k3 * c[j].z) + k4 * dc[j].z};
}

}  // namespace softgait
