// The stable Neo-Hookean material that the simulation and the author's calibration share: its
// stress is the energy's derivative and its differential the stress's (central differences), it is
// at rest and unstressed at F = I and frame-invariant, its small strains have the Lame parameters it
// was made for, and the nodal blend's two terms add up to the whole energy.
#include "softgait/neo_hookean.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <vector>

using namespace softgait;

namespace {

using Columns = std::array<Vec3Of<double>, 3>;

double& at(Columns& f, int i, int j) { return i == 0 ? f[j].x : (i == 1 ? f[j].y : f[j].z); }
double at(const Columns& f, int i, int j) { return i == 0 ? f[j].x : (i == 1 ? f[j].y : f[j].z); }

Columns identity() { return {Vec3Of<double>{1, 0, 0}, Vec3Of<double>{0, 1, 0}, Vec3Of<double>{0, 0, 1}}; }

// I + `size` times a random matrix: large strains (J well away from 1) at size 0.3.
Columns random_deformation(std::mt19937& rng, double size) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Columns f = identity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) at(f, i, j) += size * u(rng);
  return f;
}

double energy(const NeoHookeanTerm& m, const Columns& f) { return neo_hookean_energy(m, f.data()); }
Columns stress(const NeoHookeanTerm& m, const Columns& f) {
  Columns p;
  neo_hookean_stress(m, f.data(), p.data());
  return p;
}
Columns differential(const NeoHookeanTerm& m, const Columns& f, const Columns& df) {
  Columns dp;
  neo_hookean_stress_differential(m, f.data(), df.data(), dp.data());
  return dp;
}
double max_abs(const Columns& a) {
  double m = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m = std::max(m, std::abs(at(a, i, j)));
  return m;
}

// Shear modulus 1e4 Pa at Poisson ratio nu.
NeoHookeanModuli moduli(double nu) {
  const double mu = 1e4, lambda = 2.0 * mu * nu / (1.0 - 2.0 * nu);
  return stable_neo_hookean_moduli(mu, lambda);
}

std::vector<NeoHookeanTerm> terms(double nu) {
  const NeoHookeanModuli m = moduli(nu);
  return {NeoHookeanTerm::whole(m), NeoHookeanTerm::blend_per_tet(m, 0.5), NeoHookeanTerm::blend_per_node(m, 0.5),
          NeoHookeanTerm::blend_per_tet(m, 0.2)};
}

}  // namespace

TEST(NeoHookean, TheStressIsTheEnergysDerivative) {
  std::mt19937 rng(3);
  for (double nu : {0.0, 0.3, 0.45, 0.49})
    for (const NeoHookeanTerm& m : terms(nu))
      for (int trial = 0; trial < 20; ++trial) {
        const Columns f = random_deformation(rng, 0.3);
        const Columns p = stress(m, f);
        const double h = 1e-6;
        Columns fd;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) {
            Columns fp = f, fm = f;
            at(fp, i, j) += h;
            at(fm, i, j) -= h;
            at(fd, i, j) = (energy(m, fp) - energy(m, fm)) / (2 * h);
          }
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            EXPECT_NEAR(at(fd, i, j), at(p, i, j), 1e-6 * max_abs(p)) << "nu " << nu << " s " << m.s << " (" << i << "," << j << ")";
      }
}

TEST(NeoHookean, TheDifferentialIsTheStresssDerivative) {
  std::mt19937 rng(5);
  for (double nu : {0.0, 0.3, 0.45, 0.49})
    for (const NeoHookeanTerm& m : terms(nu))
      for (int trial = 0; trial < 20; ++trial) {
        const Columns f = random_deformation(rng, 0.3), df = random_deformation(rng, 1.0);
        Columns dir = df;
        for (int j = 0; j < 3; ++j) at(dir, j, j) -= 1.0;  // a random direction, not I + ...
        const Columns dp = differential(m, f, dir);
        const double h = 1e-6;
        Columns fp = f, fm = f;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) {
            at(fp, i, j) += h * at(dir, i, j);
            at(fm, i, j) -= h * at(dir, i, j);
          }
        const Columns pp = stress(m, fp), pm = stress(m, fm);
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            EXPECT_NEAR((at(pp, i, j) - at(pm, i, j)) / (2 * h), at(dp, i, j), 1e-6 * max_abs(dp))
                << "nu " << nu << " s " << m.s << " (" << i << "," << j << ")";
      }
}

TEST(NeoHookean, AtRestItHasNoEnergyAndNoStress) {
  for (double nu : {0.0, 0.3, 0.49})
    for (const NeoHookeanTerm& m : terms(nu)) {
      const Columns f = identity();
      EXPECT_EQ(energy(m, f), 0.0) << nu;
      EXPECT_LT(max_abs(stress(m, f)), 1e-12 * m.mu) << nu;
    }
}

TEST(NeoHookean, ARotationChangesNeitherEnergyNorStressMagnitude) {
  std::mt19937 rng(7);
  // R about the axis (1, 2, 2) / 3 by 0.9 rad (Rodrigues).
  const double k[3] = {1.0 / 3, 2.0 / 3, 2.0 / 3}, c = std::cos(0.9), s = std::sin(0.9);
  double r[3][3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[i][j] = (i == j ? c : 0.0) + (1 - c) * k[i] * k[j];
  r[0][1] -= s * k[2], r[0][2] += s * k[1], r[1][0] += s * k[2], r[1][2] -= s * k[0], r[2][0] -= s * k[1], r[2][1] += s * k[0];
  for (const NeoHookeanTerm& m : terms(0.45))
    for (int trial = 0; trial < 10; ++trial) {
      const Columns f = random_deformation(rng, 0.3);
      Columns rf{};
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          for (int q = 0; q < 3; ++q) at(rf, i, j) += r[i][q] * at(f, q, j);
      EXPECT_NEAR(energy(m, rf), energy(m, f), 1e-12 * m.mu);
      // P(RF) = R P(F)
      const Columns p = stress(m, f), rp = stress(m, rf);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          double want = 0;
          for (int q = 0; q < 3; ++q) want += r[i][q] * at(p, q, j);
          EXPECT_NEAR(at(rp, i, j), want, 1e-10 * max_abs(p));
        }
    }
}

// Small strains: P = 2 mu eps + lambda tr(eps) I for the Lame parameters the moduli were made from.
TEST(NeoHookean, SmallStrainsHaveTheLameParametersItWasMadeFor) {
  std::mt19937 rng(11);
  for (double nu : {0.0, 0.3, 0.45}) {
    const double mu = 1e4, lambda = 2.0 * mu * nu / (1.0 - 2.0 * nu);
    const NeoHookeanTerm m = NeoHookeanTerm::whole(stable_neo_hookean_moduli(mu, lambda));
    const Columns g = random_deformation(rng, 1.0);
    const double e = 1e-7;
    Columns f = identity();
    double eps[3][3], trace = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const double gij = at(g, i, j) - (i == j ? 1.0 : 0.0);
        at(f, i, j) += e * gij;
      }
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) eps[i][j] = 0.5 * (at(f, i, j) + at(f, j, i)) - (i == j ? 1.0 : 0.0);
      trace += eps[i][i];
    }
    const Columns p = stress(m, f);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const double want = 2 * mu * eps[i][j] + (i == j ? lambda * trace : 0.0);
        EXPECT_NEAR(at(p, i, j), want, 1e-5 * (mu + lambda) * e) << nu << " (" << i << "," << j << ")";
      }
  }
}

TEST(NeoHookean, TheNodalBlendsTwoTermsAddUpToTheWholeEnergy) {
  std::mt19937 rng(13);
  for (double nu : {0.0, 0.3, 0.49}) {
    const NeoHookeanModuli mo = moduli(nu);
    for (double a : {0.5, 0.2}) {
      const NeoHookeanTerm whole = NeoHookeanTerm::whole(mo), t = NeoHookeanTerm::blend_per_tet(mo, a),
                           n = NeoHookeanTerm::blend_per_node(mo, a);
      for (int trial = 0; trial < 10; ++trial) {
        const Columns f = random_deformation(rng, 0.3);
        EXPECT_NEAR(energy(t, f) + energy(n, f), energy(whole, f), 1e-12 * std::abs(energy(whole, f)) + 1e-12 * mo.mu);
        const Columns pw = stress(whole, f), pt = stress(t, f), pn = stress(n, f);
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) EXPECT_NEAR(at(pt, i, j) + at(pn, i, j), at(pw, i, j), 1e-12 * max_abs(pw));
      }
    }
  }
}
