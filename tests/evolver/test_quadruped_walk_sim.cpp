// The shipped robot walks on its finer mesh too. Slow (8000 steps on 975 vertices: minutes), so in
// its own executable with CTest label "slow".
#include <gtest/gtest.h>

#include <string>

#include "sim_test_util.h"
#include "softgait/evolve/simulate.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

TEST(QuadrupedSimSlow, LegWaveWalksOneBodyLengthOnMed) {
  const SoftBodyModel& model = quadruped_model("med");
  SimSettings s;
  s.steps = 8000;
  const SimResult r = simulate(model, Material{}, quadruped_leg_wave(model, kLegWavePeriod), s);
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  RecordProperty("distance_m", std::to_string(r.distance));
  EXPECT_GE(r.distance, model.rest_box().size().x);
  EXPECT_GT(r.com_end.y, 0.7 * r.com_start.y);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_EQ(r.steps_done, 8000);
}
