// issue #4: the robot can walk. Slow (8000 steps), so in its own executable with CTest label "slow".
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "sim_test_util.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

// A hand-written gait walks at least one body length in 8000 steps with default properties.
TEST(SimulateSlow, TravellingWaveWalksOneBodyLength) {
  const VoxelRobot robot = voxel_quadruped(1);
  const SoftBodyModel model(robot.mesh, robot.muscles);
  SimSettings s;
  s.muscles.reference_area = 0.04;  // the voxel robot's thick legs: the force this test was written for
  s.steps = 8000;
  Posture posture(model);
  const SimResult r = simulate(model, Material{}, quadruped_travelling_wave(0.5), s, std::ref(posture));
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  RecordProperty("min_com_ratio", std::to_string(posture.min_com_ratio));
  EXPECT_GT(posture.min_com_ratio, 0.6);  // upright all the way (Posture; recorded above)
  EXPECT_LE(posture.max_inverted, model.tet_count() / 200);
  const double body_length = model.rest_box().size().x;
  RecordProperty("distance_m", std::to_string(r.distance));
  RecordProperty("heading_deg", std::to_string(r.heading * 180 / M_PI));
  EXPECT_GE(r.distance, body_length);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_GE(r.path_length, r.distance);
  EXPECT_EQ(r.steps_done, 8000);
}
