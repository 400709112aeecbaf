// softgait-evolve fidelity: the per-density measures of "one robot at every density", on the voxel
// bundle (low 56 vertices, medlow 261).
#include <gtest/gtest.h>

#include <cmath>

#include "run_test_util.h"
#include "softgait/evolve/fidelity.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

FidelityOptions small(const std::string& bundle) {
  FidelityOptions o;
  o.bundle = bundle;
  o.settle_steps = 30;
  o.fire_steps = 20;
  return o;
}

}  // namespace

// A density compared with itself is the same robot: every measure equal, every muscle within 15%.
TEST(Fidelity, ADensityAgainstItselfAgreesExactly) {
  TempDir t;
  FidelityOptions o = small(write_voxel_bundle(t));
  o.densities = {"low", "medlow"};
  const FidelityReport both = measure_fidelity(o);
  ASSERT_EQ(both.densities.size(), 2u);
  EXPECT_EQ(both.reference, "medlow");
  EXPECT_EQ(both.densities[0].vertices, 56);
  EXPECT_EQ(both.densities[1].vertices, 261);
  ASSERT_EQ(both.muscles.size(), both.densities[0].ground_contraction.size());
  for (const DensityFidelity& d : both.densities) {
    EXPECT_TRUE(d.settle_status.empty()) << d.settle_status;
    EXPECT_GT(d.settled_height, 0.0);
    EXPECT_GT(d.contact_nodes, 0);
    for (double c : d.free_contraction) EXPECT_GT(c, 0.0);  // every muscle shortens its end distance
    ASSERT_EQ(d.modes.size(), 6u);
    for (size_t i = 1; i < d.modes.size(); ++i) EXPECT_GE(d.modes[i].frequency_hz, d.modes[i - 1].frequency_hz);
    EXPECT_GT(d.modes[0].frequency_hz, 0.0);
    EXPECT_GT(d.modes[0].damping_ratio, 0.0);
  }
  o.densities = {"low"};
  const FidelityReport one = measure_fidelity(o);
  EXPECT_EQ(one.densities[0].ground_contraction, both.densities[0].ground_contraction);  // deterministic
  const std::string md = format_fidelity(one);
  EXPECT_NE(md.find("| low | 56 |"), std::string::npos) << md;
  EXPECT_NE(md.find(std::to_string(one.muscles.size()) + " of " + std::to_string(one.muscles.size()) + " muscles within"),
            std::string::npos)
      << md;
  EXPECT_NE(format_fidelity_json(one).find("\"ground_within_15_percent\""), std::string::npos);
  EXPECT_NE(md.find("Vibration modes"), std::string::npos) << md;
  EXPECT_NE(md.find("(+0.0%), ζ "), std::string::npos) << md;  // low against itself
  EXPECT_NE(format_fidelity_json(one).find("\"damping_ratio\""), std::string::npos);
  o.modes = 0;
  EXPECT_TRUE(measure_fidelity(o).densities[0].modes.empty());
}

TEST(Fidelity, BadInputIsOneLineNamingTheBundle) {
  TempDir t;
  FidelityOptions o = small(write_voxel_bundle(t));
  o.densities = {"low", "huge"};
  EXPECT_EQ(error_of([&] { measure_fidelity(o); }),
            o.bundle + ": bundle " + o.bundle + " has no density \"huge\", expected one of: low, medlow");
  o.densities = {"low"};
  o.reference = "medlow";
  EXPECT_EQ(error_of([&] { measure_fidelity(o); }),
            "fidelity: the reference density \"medlow\" is not among the densities compared");
  o.reference.clear();
  o.material.friction = -1;
  EXPECT_NE(error_of([&] { measure_fidelity(o); }).find("friction"), std::string::npos);
}

// The command: markdown on stdout; a bad flag value is one line and a non-zero exit.
TEST(Fidelity, CommandPrintsTheTablesAndRefusesBadInput) {
  TempDir t;
  const std::string bundle = write_voxel_bundle(t);
  const auto [ok, out] = run_cli({"fidelity", bundle, "--densities", "low", "--settle-steps", "10", "--fire-steps", "5"});
  EXPECT_EQ(ok, 0) << out;
  EXPECT_NE(out.find("| low | 56 |"), std::string::npos) << out;
  const auto [bad, err] = run_cli({"fidelity", bundle, "--densities", "low", "--friction", "-2"});
  EXPECT_EQ(bad, 1) << err;
  EXPECT_EQ(count_lines(err), 1) << err;
  EXPECT_NE(err.find("friction"), std::string::npos) << err;
  const auto [neg, nerr] = run_cli({"fidelity", bundle, "--densities", "low", "--modes", "-1"});
  EXPECT_EQ(neg, 1) << nerr;
  EXPECT_EQ(count_lines(nerr), 1) << nerr;
  EXPECT_NE(nerr.find("vibration modes (expected 0 or more)"), std::string::npos) << nerr;
}
