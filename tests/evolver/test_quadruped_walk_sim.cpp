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
  // Upright all the way (Posture): its centre of mass (min_com_ratio, recorded) stays above 0.6 of
  // its rest height, clear of a collapse at 0.5 (SimSettings limits), and a few tets may invert for
  // a moment. The distance is recorded too (distance_m).
  EXPECT_GT(posture.min_com_ratio, 0.6);
  EXPECT_LE(posture.max_inverted, model.tet_count() / 200);
  EXPECT_GE(r.distance, 0.5 * model.rest_box().size().x);
  EXPECT_GT(r.com_end.y, 0.7 * r.com_start.y);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_EQ(r.steps_done, 8000);
}
