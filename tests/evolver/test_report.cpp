// Tests of evolver/viz/report.cpp: the self-contained HTML page of a run folder. Built twice: the
// default executable checks the page's content; with SOFTGAIT_BROWSER_TEST (CTest label "browser")
// a headless chromium renders it.
#include <gtest/gtest.h>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <memory>
#include <string>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/replay.h"
#include "softgait/evolve/report.h"
#include "softgait/evolve/voxel_robot.h"
#include "softgait/file_io.h"
#include "softgait/render/image.h"
#include "viz_test_util.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;
namespace fs = std::filesystem;

namespace {

[[maybe_unused]] size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

Density voxel_density(const std::string& name, int divisions) {
  VoxelRobot robot = voxel_quadruped(divisions);
  Density d;
  d.name = name;
  d.tet = robot.mesh;
  d.surface = boundary_surface(robot.mesh);
  d.muscles = robot.muscles;
  return d;
}

// A run folder (co-evolution, low -> medium at generation 15) with a real replay of the voxel
// quadruped, and a two-density bundle of voxel meshes: "low" has a preview PNG, "medium" does not.
struct Fixture {
  std::string root = fs::temp_directory_path().string() + "/softgait-test-report-" + std::to_string(getpid());
  std::string run = root + "/run", bundle = root + "/bundle";

  Fixture() {
    fs::remove_all(root);
    write_fixture_run(run, 30, 10, 15, true);
    write_text(run + "/best.json", R"({"fitness": 1.25, "density": "medium", "properties": {"shear_modulus": 29400,
      "poisson_ratio": 0.09, "damping": 0.0158, "friction": 0.8}})");
    const VoxelRobot robot = voxel_quadruped(1);
    const SoftBodyModel model(robot.mesh, robot.muscles);
    std::vector<int> map;
    const SurfaceMesh surface = boundary_surface(robot.mesh, &map);
    SimSettings s;
    s.steps = 60;
    ReplayOptions o;
    o.out_dir = run + "/replay";
    o.width = 320;
    o.height = 180;
    o.filmstrip_frames = 3;
    o.filmstrip_width = 160;
    o.frames = false;
    replay(model, robot.muscles, Material{}, quadruped_travelling_wave(0.5), s, surface, map, o);

    Manifest m;
    m.model_name = "voxel.obj";
    m.source_hash = content_hash("voxel");
    write_bundle(bundle, m, {voxel_density("low", 1), voxel_density("medium", 2)}, [](const std::string& tmp) {
      fs::create_directories(tmp + "/previews");
      // A tiny magenta stand-in: the report must reuse the bundle's own preview.
      render::write_png(tmp + "/previews/low-iso.png", render::make_image(8, 6, {1.0f, 0.0f, 1.0f, 1.0f}));
    });
  }
  ~Fixture() { fs::remove_all(root); }
};

const Fixture& fixture() {
  static std::unique_ptr<Fixture> f = std::make_unique<Fixture>();
  return *f;
}

}  // namespace

#ifndef SOFTGAIT_BROWSER_TEST

TEST(Report, PageHoldsPlotVideoSwitchesAndEvents) {
  const Fixture& f = fixture();
  const std::string out = f.root + "/report.html";
  write_report(f.run, f.bundle, out);
  const std::string html = read_file(out);
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("alt=\"best and mean fitness against generations and hours\" src=\"data:image/png;base64,iVBOR"),
            std::string::npos);
  EXPECT_NE(html.find("alt=\"filmstrip of the best gait\" src=\"data:image/png;base64,iVBOR"), std::string::npos);
  EXPECT_NE(html.find("<video controls"), std::string::npos);
  EXPECT_NE(html.find("src=\"data:video/mp4;base64,"), std::string::npos);
  // The switch table: generation 15, low -> medium, the event's ratio and rank correlation.
  EXPECT_NE(html.find("<table class=\"switches\">"), std::string::npos);
  EXPECT_NE(html.find("<tr><td class=\"num\">15</td><td>low</td><td>medium</td><td class=\"num\">1.6</td>"
                      "<td class=\"num\">0.8</td><td class=\"num\">0.500</td><td class=\"num\">0.750</td>"),
            std::string::npos)
      << html.substr(html.find("switches"), 600);
  // The best genome's properties, each with its unit, bounds and place in them.
  EXPECT_NE(html.find("<tr><td>shear_modulus</td><td class=\"num\">29400</td><td>Pa</td><td>5000 .. 30000</td>"
                      "<td class=\"num\">98%</td></tr>"),
            std::string::npos)
      << html.substr(html.find("properties"), 600);
  EXPECT_NE(html.find("<tr><td>damping</td><td class=\"num\">0.0158</td><td>s</td><td>0.005 .. 0.05</td>"
                      "<td class=\"num\">24%</td></tr>"),
            std::string::npos);
  // Both densities, one from the bundle's preview (the magenta stand-in) and one rendered.
  EXPECT_EQ(count(html, "class=\"density\""), 2u);
  auto uri_length = [&](const std::string& alt) {
    const std::string key = "alt=\"" + alt + "\" src=\"data:image/png;base64,";
    const size_t at = html.find(key);
    return at == std::string::npos ? std::string::npos : html.find('"', at + key.size()) - (at + key.size());
  };
  EXPECT_LT(uri_length("density low"), 400u);      // the bundle's 8 x 6 stand-in
  const size_t medium = uri_length("density medium");
  EXPECT_GT(medium, 4000u);                         // rendered here
  EXPECT_NE(medium, std::string::npos);
  const std::string caption = "medium (" + std::to_string(voxel_quadruped(2).mesh.vertices.size()) + " vertices";
  EXPECT_NE(html.find(caption), std::string::npos) << html.substr(html.rfind("<figcaption>"), 200);
  // The event log shows every line, HTML-escaped; the config is pretty-printed.
  EXPECT_EQ(count(html, "<td class=\"json\">"), 4u);
  EXPECT_NE(html.find("{&quot;generation&quot;:15,&quot;event&quot;:&quot;mesh&quot;"), std::string::npos);
  EXPECT_NE(html.find("&quot;population&quot;: 20"), std::string::npos);
  // Self-contained: nothing is fetched from elsewhere.
  EXPECT_EQ(html.find("http://"), std::string::npos);
  EXPECT_EQ(html.find("https://"), std::string::npos);
  EXPECT_EQ(html.find("src=\"/"), std::string::npos);
  for (const auto& e : fs::directory_iterator(f.root))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(Report, LargeVideoGoesBesideThePage) {
  const Fixture& f = fixture();
  ReportOptions o;
  o.embed_limit_bytes = 100;
  o.title = "small <limit> & co";
  const std::string out = f.root + "/big/page.html";
  fs::create_directories(f.root + "/big");
  write_report(f.run, "", out, o);
  const std::string html = read_file(out);
  EXPECT_NE(html.find("<video controls loop muted playsinline preload=\"metadata\" src=\"page.mp4\">"), std::string::npos);
  EXPECT_EQ(read_file(f.root + "/big/page.mp4"), read_file(f.run + "/replay/replay.mp4"));
  EXPECT_NE(html.find("<h1>small &lt;limit&gt; &amp; co</h1>"), std::string::npos);
  EXPECT_NE(html.find("No bundle given"), std::string::npos);
}

TEST(Report, MissingPartsAreErrorsOrNotes) {
  const Fixture& f = fixture();
  EXPECT_THROW(write_report(f.root + "/nowhere", "", f.root + "/x.html"), Error);
  EXPECT_FALSE(fs::exists(f.root + "/x.html"));
  // A run with no replay and no events still gets a page that says so.
  const std::string bare = f.root + "/bare";
  write_fixture_run(bare, 5, 100, -1, false);
  write_report(bare, "", f.root + "/bare.html");
  const std::string html = read_file(f.root + "/bare.html");
  EXPECT_NE(html.find("No replay in"), std::string::npos);
  EXPECT_NE(html.find("The run stayed on one mesh."), std::string::npos);
  EXPECT_EQ(html.find("<video"), std::string::npos);
  // A density the bundle does not have is an error naming the choices.
  write_fixture_run(bare, 5, 100, -1, false);
  write_text(bare + "/log.csv", "generation,density,best,mean,wall_seconds\n0,huge,1,0.5,10\n");
  EXPECT_THROW(write_report(bare, f.bundle, f.root + "/bare.html"), Error);
}

#else  // SOFTGAIT_BROWSER_TEST

TEST(ReportBrowser, ChromiumRendersThePage) {
  const std::string chromium = "/usr/bin/chromium";
  if (access(chromium.c_str(), X_OK) != 0) GTEST_SKIP() << "no " << chromium;
  const Fixture& f = fixture();
  const std::string out = f.root + "/report.html", shot = f.root + "/shot.png", profile = f.root + "/profile";
  write_report(f.run, f.bundle, out);
  fs::create_directories(profile);
  const std::vector<std::string> argv = {chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                                         "--no-first-run", "--disable-background-networking",
                                         "--disable-component-update", "--disable-sync",
                                         "--user-data-dir=" + profile, "--screenshot=" + shot,
                                         "--window-size=1200,2000", "file://" + out};
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    freopen("/dev/null", "w", stdout);
    freopen("/dev/null", "w", stderr);
    execv(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "chromium failed";
  const Png p = read_png(shot);
  EXPECT_EQ(p.width, 1200);
  EXPECT_EQ(p.height, 2000);
  EXPECT_GT(non_white_fraction(p), 0.03);
  EXPECT_GT(count_rgb(p, 0x0072B2), 200);  // the fitness curve's blue: the embedded plot is shown
}

#endif
