// Tests of evolver/viz/plot.cpp: reading run folders tolerantly, and the gnuplot fitness figure.
#include <gtest/gtest.h>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "softgait/error.h"
#include "softgait/evolve/plot.h"
#include "softgait/file_io.h"
#include "viz_test_util.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;
namespace fs = std::filesystem;

namespace {

class PlotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    m_dir = fs::temp_directory_path().string() + "/softgait-test-plot-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(m_dir);
    fs::create_directories(m_dir);
  }
  void TearDown() override { fs::remove_all(m_dir); }
  std::string path(const std::string& name) const { return m_dir + "/" + name; }

  template <class F>
  std::string error_of(F&& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    ADD_FAILURE() << "expected an Error";
    return {};
  }

  std::string m_dir;
};

}  // namespace

TEST_F(PlotTest, ReadsTheRunModulesLogAndEvents) {
  write_fixture_run(path("a"), 30, 10, 15, true);
  const RunData run = read_run(path("a"));
  EXPECT_EQ(run.name, "a");
  ASSERT_EQ(run.log.size(), 30u);
  EXPECT_EQ(run.log[12].generation, 12);
  EXPECT_EQ(run.log[12].phase, "joint");
  EXPECT_EQ(run.log[12].density, "low");
  EXPECT_DOUBLE_EQ(run.log[12].best, 0.5 + 0.08 * 12);
  EXPECT_EQ(run.log[12].evaluations, 260);
  EXPECT_DOUBLE_EQ(run.log[12].wall_seconds, 780.0);
  EXPECT_EQ(run.events.size(), 4u);
  ASSERT_EQ(run.mesh_switches.size(), 1u);
  const SwitchEvent& m = run.mesh_switches[0];
  EXPECT_EQ(m.generation, 15);
  EXPECT_EQ(m.from, "low");
  EXPECT_EQ(m.to, "medium");
  EXPECT_DOUBLE_EQ(m.transfer_ratio, 0.5);  // the event's own numbers win over the log's
  EXPECT_DOUBLE_EQ(m.best_before, 1.6);
  EXPECT_DOUBLE_EQ(m.rank_correlation, 0.75);
  EXPECT_FALSE(m.from_log);
  ASSERT_EQ(run.phase_switches.size(), 1u);
  EXPECT_EQ(run.phase_switches[0].generation, 10);
  EXPECT_EQ(run.phase_switches[0].to, "joint");
}

TEST_F(PlotTest, SwitchesComeFromTheLogWithoutEvents) {
  write_fixture_run(path("b"), 30, 10, 15, false);
  const RunData run = read_run(path("b"));
  ASSERT_EQ(run.mesh_switches.size(), 1u);
  EXPECT_TRUE(run.mesh_switches[0].from_log);
  EXPECT_EQ(run.mesh_switches[0].generation, 15);
  EXPECT_DOUBLE_EQ(run.mesh_switches[0].transfer_ratio, 0.4 / (0.5 + 0.08 * 14));
  ASSERT_EQ(run.phase_switches.size(), 1u);
  EXPECT_EQ(run.phase_switches[0].generation, 10);
}

TEST_F(PlotTest, LogColumnsAreFoundByName) {
  write_text(path("log.csv"),
             "Wall Seconds, Best,generation,extra,Mean\n"
             "1.5,0.25,0,x,0.125\n"
             "3.0,-1e9,1,y,-5e8\n"
             "4.5,0.5,2,z,0.25\n"
             "6.0,0.7,3");  // cut short by a writer still writing: skipped
  const std::vector<LogRow> rows = read_run_log(path("log.csv"));
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[2].generation, 2);
  EXPECT_DOUBLE_EQ(rows[2].best, 0.5);
  EXPECT_DOUBLE_EQ(rows[2].wall_seconds, 4.5);
  EXPECT_TRUE(std::isnan(rows[1].best));  // a diverged generation is kept off the axes
  EXPECT_TRUE(rows[0].phase.empty());
}

TEST_F(PlotTest, MalformedLogsNameFileAndLine) {
  write_text(path("log.csv"), "generation,best,mean\n0,1,0.5\n1,abc,0.5\n");
  EXPECT_EQ(error_of([&] { read_run_log(path("log.csv")); }),
            "log.csv:3: column \"best\": expected a number, got \"abc\"");
  write_text(path("log.csv"), "generation,best,mean\n0,1,0.5\n1,2\n2,3,1\n");
  EXPECT_EQ(error_of([&] { read_run_log(path("log.csv")); }),
            "log.csv:3: expected 3 fields (as in the header), got 2");
  write_text(path("log.csv"), "gen_count,best,mean\n");
  EXPECT_NE(error_of([&] { read_run_log(path("log.csv")); }).find("no \"generation\" column"), std::string::npos);
  write_text(path("events.jsonl"), "{\"event\":\"start\"}\n{\"event\": oops}\n{}\n");
  EXPECT_EQ(error_of([&] { read_run_events(path("events.jsonl")); }).rfind("events.jsonl:2: not valid JSON", 0), 0u);
  EXPECT_NE(error_of([&] { read_run(path("missing")); }).find("missing: run folder not found"), std::string::npos);
  fs::create_directories(path("empty"));
  EXPECT_NE(error_of([&] { read_run(path("empty")); }).find("empty/log.csv: not found"), std::string::npos);
  PlotOptions o;
  o.out = path("x.png");
  EXPECT_NE(error_of([&] { plot_runs({path("empty")}, o); }).find("log.csv"), std::string::npos);
}

TEST_F(PlotTest, FigureShowsRunsAndMarksSwitches) {
  write_fixture_run(path("coev"), 30, 10, 15, true);
  write_fixture_run(path("baseline"), 30, 1000, -1, true, 0.7);
  PlotOptions o;
  o.out = path("fitness.png");
  o.width = 1200;
  o.height = 450;
  o.title = "co-evolution vs baseline";
  o.work_dir = path("work");
  plot_runs({path("coev"), path("baseline")}, o);
  const Png p = read_png(o.out);
  EXPECT_EQ(p.width, 1200);
  EXPECT_EQ(p.height, 450);
  EXPECT_GT(non_white_fraction(p), 0.01);
  EXPECT_GT(count_rgb(p, 0x0072B2), 300);  // first run's colour
  EXPECT_GT(count_rgb(p, 0xD55E00), 300);  // second run's colour

  // The mesh switch at generation 15 (= 16 minutes) is a line in both panels; runs of 30 minutes
  // get a time axis in minutes.
  const std::string script = read_file(path("work/plot.gp"));
  EXPECT_NE(script.find("set arrow 1 from first 15, graph 0 to first 15, graph 1"), std::string::npos) << script;
  EXPECT_NE(script.find("set arrow 1 from first 16, graph 0 to first 16, graph 1"), std::string::npos) << script;
  EXPECT_NE(script.find("set xlabel 'wall-clock time (min)'"), std::string::npos) << script;
  EXPECT_NE(script.find("set label 1 'medium' at first 15"), std::string::npos);
  EXPECT_NE(script.find("set arrow 2 from first 10, graph 0"), std::string::npos);  // the phase switch
  EXPECT_NE(script.find("title 'coev best'"), std::string::npos);
  EXPECT_NE(script.find("title 'baseline mean'"), std::string::npos);
  EXPECT_EQ(script.find("set arrow 3"), std::string::npos);  // the baseline has no switches

  // Without the switches the picture differs (the markers are really drawn).
  write_fixture_run(path("flat"), 30, 1000, -1, false);
  PlotOptions o2 = o;
  o2.out = path("flat.png");
  o2.work_dir.clear();
  plot_runs({path("flat"), path("baseline")}, o2);
  const Png q = read_png(o2.out);
  ASSERT_EQ(q.rgb.size(), p.rgb.size());
  long differing = 0;
  for (size_t i = 0; i < p.rgb.size(); ++i) differing += p.rgb[i] != q.rgb[i];
  EXPECT_GT(differing, 1000);
  for (const auto& e : fs::directory_iterator(m_dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

// An experiment table's figure: seeds of one configuration share a colour and one legend entry,
// switches at the same place are marked once, and only the best curves are drawn.
TEST_F(PlotTest, GroupsShareColourLegendAndMarkers) {
  write_fixture_run(path("a1"), 30, 10, 15, true);
  write_fixture_run(path("a2"), 30, 10, 15, true, 0.8);
  write_fixture_run(path("b1"), 30, 1000, -1, true, 0.7);
  PlotOptions o;
  o.out = path("groups.png");
  o.by_hours = false;
  o.work_dir = path("work");
  o.labels = {"A s1", "A s2", "B s1"};
  o.groups = {"A", "A", "B"};
  o.mean = false;
  plot_runs({path("a1"), path("a2"), path("b1")}, o);
  const Png p = read_png(o.out);
  EXPECT_GT(count_rgb(p, 0x0072B2), 300);  // group A's colour
  EXPECT_GT(count_rgb(p, 0xD55E00), 300);  // group B's colour
  EXPECT_LT(count_rgb(p, 0x009E73), 10);   // no third colour for A's second seed
  const std::string script = read_file(path("work/plot.gp"));
  auto count = [&](const std::string& what) {
    size_t n = 0;
    for (size_t at = script.find(what); at != std::string::npos; at = script.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("title 'A'"), 1u) << script;
  EXPECT_EQ(count("title 'B'"), 1u);
  EXPECT_EQ(count("notitle"), 1u);                        // A's second seed
  EXPECT_EQ(count(":4 with lines"), 0u);                  // no mean curves
  EXPECT_EQ(count("graph 0 to first 15, graph 1"), 1u);   // both A seeds switch mesh at 15: one marker
  EXPECT_EQ(count("graph 0 to first 10, graph 1"), 1u);   // their phase switch: one marker
  o.groups = {"A"};
  EXPECT_EQ(error_of([&] { plot_runs({path("a1"), path("a2"), path("b1")}, o); }), "plot: 1 groups for 3 runs");
}

TEST_F(PlotTest, SinglePanelAndMissingGnuplot) {
  write_fixture_run(path("a"), 12, 5, 8, true);
  PlotOptions o;
  o.out = path("gen.png");
  o.by_hours = false;
  o.width = 640;
  o.height = 400;
  plot_runs({path("a")}, o);
  const Png p = read_png(o.out);
  EXPECT_EQ(p.width, 640);
  EXPECT_EQ(p.height, 400);

  const std::string saved = std::getenv("PATH") ? std::getenv("PATH") : "";
  setenv("PATH", m_dir.c_str(), 1);
  o.out = path("none.png");
  const std::string what = error_of([&] { plot_runs({path("a")}, o); });
  setenv("PATH", saved.c_str(), 1);
  EXPECT_NE(what.find("gnuplot not found"), std::string::npos) << what;
  EXPECT_FALSE(fs::exists(o.out));
}

// The extension chooses the format; a run of one generation is still drawn (as a point).
TEST_F(PlotTest, FormatFollowsTheExtensionAndOneGenerationShows) {
  write_fixture_run(path("one"), 1, 1000, -1, false);
  PlotOptions o;
  o.work_dir = path("one-work");
  o.out = path("one.svg");
  plot_runs({path("one")}, o);
  // A run of a minute gets a time axis in seconds, not 0.017 hours.
  EXPECT_NE(read_file(path("one-work/plot.gp")).find("set xlabel 'wall-clock time (s)'"), std::string::npos);
  o.by_hours = false;
  o.work_dir.clear();
  plot_runs({path("one")}, o);
  EXPECT_NE(read_file(o.out).find("<svg"), std::string::npos);
  o.out = path("one.pdf");
  plot_runs({path("one")}, o);
  EXPECT_EQ(read_file(o.out).rfind("%PDF", 0), 0u);
  o.out = path("one.png");
  plot_runs({path("one")}, o);
  // The run's colour in the right two thirds, away from the legend: its one best and mean points.
  Png p = read_png(o.out);
  for (int y = 0; y < p.height; ++y)
    for (int x = 0; x < p.width / 3; ++x)
      for (int c = 0; c < 3; ++c) p.rgb[3 * (size_t(y) * p.width + x) + c] = 255;
  EXPECT_GT(count_rgb(p, 0x0072B2), 20);
  o.out = path("one.jpg");
  EXPECT_EQ(error_of([&] { plot_runs({path("one")}, o); }),
            o.out + ": unknown figure format \".jpg\", expected .png, .svg or .pdf");
  EXPECT_FALSE(fs::exists(o.out));
}
