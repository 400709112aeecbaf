// Golden values: results pinned across commits, so that a change to the authored bundle, to any
// trajectory or to the GA cannot pass unnoticed. tests/data/golden/quadruped.json holds
// - the hash of the shipped robot's bundle as the make_quadruped_bundle fixture builds it;
// - for the random genomes of `eval --seed 1..3` on low and medlow at 2000 steps under the default
//   settings: the distance (all 17 digits), the status, the substeps and a hash of every double of
//   the result (final node positions included, sim_test_util.h result_hash);
// - the hash of log.csv (without its wall-time column) of a short co-evolution run over both
//   phases and both densities (kRunConfig).
// A change that moves them updates the file in the same commit, and its message says why:
//   SOFTGAIT_UPDATE_GOLDEN=1 ctest -R Golden   # rewrites the file; then review the diff
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "run_test_util.h"
#include "sim_test_util.h"
#include "softgait/evolve/run.h"
#include "softgait/evolve/simulate.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;
using softgait::json::Json;

namespace {

const char* const kGoldenFile = SOFTGAIT_TEST_DATA "/golden/quadruped.json";

// Two generations of each phase, the second phase on medlow; 300 steps an evaluation.
const char* const kRunConfig = R"({"mode": "coevolution", "seed": 7, "population": 6, "generations": 4,
  "generations_per_phase": 2, "first_phase": "gait", "cull_fraction": 0.5, "mutation_scale": 0.2,
  "schedule": [{"density": "low", "start_generation": 0}, {"density": "medlow", "start_generation": 2}],
  "steps": 300})";

std::string hex(std::uint64_t h) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

Json evaluation(const std::string& density, std::uint64_t seed) {
  const SoftBodyModel& model = quadruped_model(density);
  const Genome0 g = eval_seed_genome(model, seed);
  SimSettings s;
  s.steps = 2000;
  const SimResult r = simulate(model, g.material, g.gait, s);
  char distance[32];
  std::snprintf(distance, sizeof distance, "%.17g", r.distance);
  return Json{{"density", density},
              {"seed", seed},
              {"status", r.status == SimStatus::Ok ? "ok" : "diverged: " + r.diverged_reason},
              {"distance", distance},
              {"substeps", r.substeps},
              {"result_hash", hex(result_hash(r))}};
}

Json actual_values() {
  Json out = Json::object();
  out["bundle"] = bundle_hash(quadruped_bundle().manifest);
  out["evaluations"] = Json::array();
  for (const char* density : {"low", "medlow"})
    for (std::uint64_t seed = 1; seed <= 3; ++seed) out["evaluations"].push_back(evaluation(density, seed));
  TempDir t;
  start_run(options(std::getenv("SOFTGAIT_QUADRUPED_BUNDLE"), write_config(t, kRunConfig), t / "run", 2));
  out["run_log"] = content_hash(log_without_time(t / "run"));
  return out;
}

TEST(Golden, TheShippedRobotsBundleTrajectoriesAndShortRunAreUnchanged) {
  const Json actual = actual_values();
  if (std::getenv("SOFTGAIT_UPDATE_GOLDEN")) {
    write_file_atomic(kGoldenFile, json::dump(actual));
    std::cout << "wrote " << kGoldenFile << "\n";
    return;
  }
  const Json golden = json::read(kGoldenFile);
  EXPECT_EQ(golden.at("bundle"), actual.at("bundle")) << "the authored bundle changed";
  ASSERT_EQ(golden.at("evaluations").size(), actual.at("evaluations").size());
  for (size_t i = 0; i < actual.at("evaluations").size(); ++i)
    EXPECT_EQ(golden.at("evaluations")[i], actual.at("evaluations")[i]) << "evaluation " << i;
  EXPECT_EQ(golden.at("run_log"), actual.at("run_log")) << "the short run's log.csv changed";
  if (::testing::Test::HasFailure())
    std::cout << "actual values (SOFTGAIT_UPDATE_GOLDEN=1 writes them to " << kGoldenFile << "):\n"
              << json::dump(actual);
}

}  // namespace
