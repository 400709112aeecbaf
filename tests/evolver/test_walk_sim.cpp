// issue #4: the robot can walk. Slow (8000 steps), so in its own executable with CTest label "slow".
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "softgait/evolve/simulate.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

// A hand-written gait walks at least one body length in 8000 steps with default properties.
TEST(SimulateSlow, TravellingWaveWalksOneBodyLength) {
  const VoxelRobot robot = voxel_quadruped(1);
  const SoftBodyModel model(robot.mesh, robot.muscles);
  SimSettings s;
  s.muscles.reference_area = 0.04;  // the voxel robot's thick legs: the force this test was written for
  s.steps = 8000;
  const SimResult r = simulate(model, Material{}, quadruped_travelling_wave(0.5), s);
  ASSERT_EQ(r.status, SimStatus::Ok) << r.diverged_reason;
  const double body_length = model.rest_box().size().x;
  RecordProperty("distance_m", std::to_string(r.distance));
  RecordProperty("heading_deg", std::to_string(r.heading * 180 / M_PI));
  EXPECT_GE(r.distance, body_length);
  EXPECT_LT(r.cap_fraction, 0.01);
  EXPECT_GE(r.path_length, r.distance);
  EXPECT_EQ(r.steps_done, 8000);
}
