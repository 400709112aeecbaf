// The shipped robot walks on its finer mesh too (the leg wave, as on low in test_quadruped_sim). Slow (8000 steps on 975 vertices: minutes), so in
// its own executable with CTest label "slow".
#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "sim_test_util.h"
#include "softgait/evolve/simulate.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

TEST(QuadrupedSimSlow, LegWaveWalksHalfABodyLengthOnMed) {
  const SoftBodyModel& model = quadruped_model("med");
  SimSettings s;
  s.steps = 8000;
  Posture posture(model);
  const SimResult r = simulate(model, Material{}, quadruped_leg_wave(model, kLegWavePeriod), s, std::ref(posture));
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  RecordProperty("distance_m", std::to_string(r.distance));
  RecordProperty("min_com_ratio", std::to_string(posture.min_com_ratio));
  // Upright all the way (Posture): measured on the mirrored med (958 vertices) under the nodal
  // element and the Coulomb contact, it walks 0.74 m (1.15 m body), its centre of mass dips to 0.71
  // of its rest height and 4 of 3210 tets invert for a moment, against a collapse at 0.5
  // (SimSettings limits). On the med made whole (bundles before the mirrored mesh) it walked
  // 2.94 m, and per tet with Bullet's contact 2.85 m.
  EXPECT_GT(posture.min_com_ratio, 0.6);
  EXPECT_LE(posture.max_inverted, model.tet_count() / 200);
  EXPECT_GE(r.distance, 0.5 * model.rest_box().size().x);
  EXPECT_GT(r.com_end.y, 0.7 * r.com_start.y);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_EQ(r.steps_done, 8000);
}
