// The free body's vibration modes at rest (softgait/evolve/modes.h) on a slender free-free beam:
// the first bending frequency against Euler-Bernoulli, the square section's two bending directions,
// per tet the damping ratio the viscous moduli predict, and the limits.
#include "softgait/evolve/modes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "../shared/test_meshes.h"
#include "softgait/error.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

constexpr double kLength = 1.0, kThickness = 0.05;

SoftBodyModel beam() { return SoftBodyModel(test::grid_box({kLength, kThickness, kThickness}, {40, 2, 2}), {}); }

Material material(double nu, double damping) {
  Material m;
  m.poisson_ratio = nu;
  m.damping = damping;
  return m;
}

// Free-free Euler-Bernoulli: f1 = b^2 / (2 pi) sqrt(E I / (rho A L^4)), b = 4.7300407.
double free_free_frequency(const Material& m, double density) {
  const double b = 4.7300407, i = std::pow(kThickness, 4) / 12.0, a = kThickness * kThickness;
  return b * b / (2.0 * M_PI) * std::sqrt(youngs_modulus(m) * i / (density * a * std::pow(kLength, 4)));
}

}  // namespace

TEST(RestModes, ASlenderFreeBeamBendsAtEulerBernoullisFrequencyInBothDirections) {
  const SoftBodyModel model = beam();
  for (double nu : {0.0, 0.3}) {
    const Material m = material(nu, 0.01);
    const double eb = free_free_frequency(m, model.settings().mass_density);
    const auto nodal = rest_modes(model, m, Elasticity::NodalBlend, 2);
    const auto tet = rest_modes(model, m, Elasticity::Tet, 2);
    ASSERT_EQ(nodal.size(), 2u);
    std::printf("nu %.1f: f1 / Euler-Bernoulli: nodal %.4f, per tet %.4f; f2 / f1 nodal %.4f\n", nu,
                nodal[0].frequency_hz / eb, tet[0].frequency_hz / eb, nodal[1].frequency_hz / nodal[0].frequency_hz);
    // Two elements through the thickness: the nodal element within 10% of the beam, per tet stiffer.
    EXPECT_NEAR(nodal[0].frequency_hz / eb, 1.0, 0.10) << nu;
    EXPECT_GT(tet[0].frequency_hz, 1.05 * nodal[0].frequency_hz) << nu;
    // The square section bends alike both ways.
    EXPECT_NEAR(nodal[1].frequency_hz / nodal[0].frequency_hz, 1.0, 0.02) << nu;
  }
}

// In a slender bending mode damping and stiffness each act through their Young's modulus, so where
// they are integrated alike zeta = (d omega / 2) E(d mu', d lambda') / (d E(mu, lambda)), with mu',
// lambda' the stable Neo-Hookean moduli: at nu = 0, E' / E = (4/3) (31/13) / 2. The beam's first
// mode's damping ratio over that prediction, at damping d.
static double bending_damping_over_prediction(Elasticity elasticity, double d) {
  const auto modes = rest_modes(beam(), material(0.0, d), elasticity, 1);
  const double omega = 2.0 * M_PI * modes[0].frequency_hz;
  const double ratio = 4.0 / 3.0 * 31.0 / 13.0 / 2.0;
  const double over = modes[0].damping_ratio / (d * omega / 2.0 * ratio);
  std::printf("%s: zeta / prediction %.4f\n", to_string(elasticity).c_str(), over);
  return over;
}

TEST(RestModes, PerTetABendingModesDampingRatioIsTheViscousModuliOverTheElastic) {
  // Two elements through the thickness lock the damping's volumetric part (lambda_d > 0) more than
  // the elasticity's (lambda = 0): 4.7% above the prediction here.
  const double once = bending_damping_over_prediction(Elasticity::Tet, 0.01);
  EXPECT_NEAR(once, 1.0, 0.08);
  // and it is linear in the damping
  EXPECT_NEAR(bending_damping_over_prediction(Elasticity::Tet, 0.02), once, 1e-9);
}

// Under the nodal element the damping is integrated as the elasticity is: the prediction to 1.2%
// (per tet damping on the nodal elasticity gave twice it on this beam, two elements thick).
TEST(RestModes, NodalABendingModesDampingRatioIsTheViscousModuliOverTheElastic) {
  EXPECT_NEAR(bending_damping_over_prediction(Elasticity::NodalBlend, 0.01), 1.0, 0.03);
}

TEST(RestModes, TooManyModesOrTooLargeAMeshIsRefused) {
  const SoftBodyModel model = beam();
  EXPECT_THROW(rest_modes(model, material(0.3, 0.01), Elasticity::Tet, 0), Error);
  EXPECT_THROW(rest_modes(model, material(0.3, 0.01), Elasticity::Tet, 3 * model.vertex_count() - 5), Error);
  const SoftBodyModel big(test::grid_box({1, 1, 1}, {12, 12, 12}), {});  // 2197 vertices
  try {
    rest_modes(big, material(0.3, 0.01), Elasticity::Tet, 1);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at most 1500"), std::string::npos) << e.what();
  }
}
