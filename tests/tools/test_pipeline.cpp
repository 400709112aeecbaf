#include "softgait/author/pipeline.h"

#include <gtest/gtest.h>
#include <unistd.h>

#define STB_IMAGE_IMPLEMENTATION
#include <stb_image.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "softgait/error.h"
#include "softgait/file_io.h"

using namespace softgait;
using namespace softgait::author;
namespace fs = std::filesystem;

namespace {
const std::string kAssets = std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped";

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("softgait-pipeline-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

// The shipped spec at two small densities, so the test stays quick.
AuthorSpec small_spec() {
  AuthorSpec s = read_author_spec(kAssets + "/quadruped.spec.json");
  s.densities = {{"low", 100}, {"medlow", 300}};
  s.previews.width = 320;
  s.previews.height = 240;
  s.previews.views = {"iso"};
  return s;
}

std::string tree_bytes(const fs::path& dir) {
  std::string all;
  std::vector<fs::path> files;
  for (auto& e : fs::recursive_directory_iterator(dir)) if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (auto& f : files) all += fs::relative(f, dir).string() + "\n" + read_file(f.string()) + "\n";
  return all;
}
}  // namespace

TEST(Pipeline, BuildsTheShippedRobotDeterministically) {
  TempDir t;
  const std::string spec_file = kAssets + "/quadruped.spec.json";
  BuildReport r = build_bundle(small_spec(), spec_file, (t.path / "a").string());
  ASSERT_EQ(r.densities.size(), 2u);
  EXPECT_EQ(r.muscles, 16);
  for (const DensityReport& d : r.densities) {
    EXPECT_NEAR(static_cast<double>(d.vertices), d.target_vertices, 0.2 * d.target_vertices) << d.name;
    EXPECT_GE(d.min_dihedral_deg, 10.0) << d.name;
    EXPECT_EQ(d.muscles, 16) << d.name;
    EXPECT_NEAR(d.volume_ratio, 1.0, 0.03) << d.name;  // the default shape tolerance
    EXPECT_GE(d.hausdorff_ratio, 0.0) << d.name;
    EXPECT_LE(d.hausdorff_ratio, 0.03) << d.name;
  }
  EXPECT_LT(r.densities[0].vertices, r.densities[1].vertices);
  // Both densities are small enough for the nonlinear match: low is matched to medlow.
  ASSERT_TRUE(r.calibration.has_value());
  EXPECT_EQ(r.calibration->method, "nonlinear");
  EXPECT_EQ(r.calibration->reference, "medlow");
  EXPECT_EQ(r.calibration->match, "medlow");
  EXPECT_EQ(r.calibration->matched_strength, default_match_strength(kDefaultElasticity));
  EXPECT_EQ(r.calibration->elasticity, kDefaultElasticity);

  Bundle b = read_bundle((t.path / "a").string());
  ASSERT_TRUE(b.manifest.calibration.has_value());
  EXPECT_EQ(b.manifest.calibration->match, "medlow");
  for (const Density& d : b.densities) {
    std::set<std::string> names;
    for (const Muscle& m : d.muscles) names.insert(m.name);
    for (const char* n : {"fl_front_l", "fl_front_r", "bl_out_r", "belly_r", "back_l"}) EXPECT_TRUE(names.count(n)) << n;
  }

  build_bundle(small_spec(), spec_file, (t.path / "b").string());
  EXPECT_EQ(tree_bytes(t.path / "a"), tree_bytes(t.path / "b"));

  // Re-placing the same muscles on the bundle changes nothing.
  place_bundle_muscles((t.path / "b").string(), small_spec(), spec_file);
  EXPECT_EQ(tree_bytes(t.path / "a"), tree_bytes(t.path / "b"));

  // The shipped robot is its own mirror image, so its meshes are mirrored; muscles placed with
  // another plane are refused on them (their ends would be reflected across it).
  EXPECT_TRUE(r.mirrored_mesh);
  EXPECT_TRUE(b.manifest.mirrored_mesh);
  EXPECT_LE(r.model_asymmetry, kSymmetricModel);
  AuthorSpec tilted = small_spec();
  tilted.symmetry = Plane{{1, 0, 0}, 0.0};
  std::string message;
  try {
    place_bundle_muscles((t.path / "b").string(), tilted, spec_file);
  } catch (const Error& e) {
    message = e.what();
  }
  EXPECT_EQ(message, spec_file + ": symmetry_plane: differs from the plane the bundle's meshes are mirrored across "
                                 "(expected that plane, or none)");
  EXPECT_EQ(tree_bytes(t.path / "a"), tree_bytes(t.path / "b"));
}

TEST(Pipeline, PreviewsShowTheBodyAndItsMuscles) {
  TempDir t;
  BuildReport r = build_bundle(small_spec(), kAssets + "/quadruped.spec.json", (t.path / "a").string());
  ASSERT_EQ(r.previews.size(), 3u);  // two densities and a contact sheet
  for (const std::string& p : r.previews) {
    int w = 0, h = 0, n = 0;
    unsigned char* px = stbi_load((t.path / "a" / p).string().c_str(), &w, &h, &n, 4);
    ASSERT_NE(px, nullptr) << p;
    long yellow = 0, background = 0, other = 0;
    for (long i = 0; i < static_cast<long>(w) * h; ++i) {
      const unsigned char* c = px + 4 * i;
      if (c[0] > 200 && c[1] > 160 && c[2] < 80) ++yellow;          // muscle yellow
      else if (c[0] > 245 && c[1] > 245 && c[2] > 245) ++background;
      else ++other;
    }
    stbi_image_free(px);
    EXPECT_GT(yellow, 100) << p;                  // muscles are drawn
    EXPECT_GT(other, static_cast<long>(w) * h / 10) << p;  // the body and ground fill the picture
  }
}

TEST(Pipeline, ABadModelLeavesNoBundle) {
  TempDir t;
  const fs::path model = t.path / "open.obj";
  std::ofstream(model) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n";  // one face missing
  AuthorSpec s = small_spec();
  s.model = model.string();
  EXPECT_THROW(build_bundle(s, "spec.json", (t.path / "out").string()), Error);
  EXPECT_FALSE(fs::exists(t.path / "out"));
  for (auto& e : fs::directory_iterator(t.path)) EXPECT_EQ(e.path().filename(), "open.obj");
}

TEST(Pipeline, ADensityThatStraysFromTheShapeIsRefusedUnlessAccepted) {
  TempDir t;
  // A UV sphere of radius 1 (8 rings of 16): at 40 vertices the tet mesh loses ~15% of its volume.
  const fs::path model = t.path / "sphere.obj";
  {
    std::ofstream out(model);
    const int rings = 8, segments = 16;
    const double pi = 3.14159265358979323846;
    out << "v 0 1 0\n";
    for (int i = 1; i < rings; ++i)
      for (int j = 0; j < segments; ++j)
        out << "v " << std::sin(pi * i / rings) * std::cos(2 * pi * j / segments) << " " << std::cos(pi * i / rings)
            << " " << std::sin(pi * i / rings) * std::sin(2 * pi * j / segments) << "\n";
    out << "v 0 -1 0\n";
    const auto v = [&](int i, int j) { return 2 + (i - 1) * segments + j % segments; };  // 1-based
    const int last = 2 + (rings - 1) * segments;
    for (int j = 0; j < segments; ++j) out << "f 1 " << v(1, j + 1) << " " << v(1, j) << "\n";
    for (int i = 1; i + 1 < rings; ++i)
      for (int j = 0; j < segments; ++j)
        out << "f " << v(i, j) << " " << v(i, j + 1) << " " << v(i + 1, j + 1) << "\nf " << v(i, j) << " "
            << v(i + 1, j + 1) << " " << v(i + 1, j) << "\n";
    for (int j = 0; j < segments; ++j) out << "f " << last << " " << v(rings - 1, j) << " " << v(rings - 1, j + 1) << "\n";
  }
  const std::string dir = (t.path / "out").string();
  BuildOptions options;
  options.previews = false;
  std::string message;
  try {
    tetra_bundle(model.string(), {{"low", 40}}, dir, options);
  } catch (const Error& e) {
    message = e.what();
  }
  EXPECT_EQ(message.rfind(model.string() + ": density \"low\" strays from the model's shape: volume ratio 0.", 0), 0u)
      << message;
  EXPECT_NE(message.find("(expected 1 ± 0.03)"), std::string::npos) << message;
  EXPECT_NE(message.find("(accept it with --accept-shape)"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir));
  // Accepted, the bundle is written and records what was measured; info reads it back.
  options.accept_shape = true;
  const BuildReport r = tetra_bundle(model.string(), {{"low", 40}}, dir, options);
  ASSERT_EQ(r.densities.size(), 1u);
  EXPECT_LT(r.densities[0].volume_ratio, 0.97);
  EXPECT_GT(r.densities[0].hausdorff_ratio, 0.0);
  const BuildReport info = bundle_info(dir);
  EXPECT_EQ(info.densities[0].volume_ratio, r.densities[0].volume_ratio);
  EXPECT_EQ(info.densities[0].hausdorff_ratio, r.densities[0].hausdorff_ratio);
  EXPECT_NE(format_report_json(info).find("\"hausdorff_ratio\""), std::string::npos);
  EXPECT_NE(format_report(info).find("hausdorff-%"), std::string::npos);
}

// --repair fix on a cube with one face turned: the bundle records the repair, and info prints it.
TEST(Pipeline, ARepairedModelIsRecordedInTheBundle) {
  TempDir t;
  const std::string model = std::string(SOFTGAIT_TEST_DATA) + "/models/bad/flipped_face.obj", dir = (t.path / "out").string();
  BuildOptions options;
  options.previews = false;
  std::string refused;
  try {
    tetra_bundle(model, {{"low", 40}}, dir, options);
  } catch (const Error& e) {
    refused = e.what();
  }
  EXPECT_NE(refused.find("not consistently oriented"), std::string::npos);  // the library's default is off
  options.repair.mode = RepairMode::Fix;
  const BuildReport r = tetra_bundle(model, {{"low", 40}}, dir, options);
  ASSERT_TRUE(r.repair.has_value());
  const BuildReport info = bundle_info(dir);
  ASSERT_TRUE(info.repair.has_value());
  EXPECT_EQ(info.repair->actions, std::vector<std::string>{"turned 1 faces to agree with their neighbours and face outward"});
  EXPECT_NE(format_report(info).find("model repair: fix, moved by 0.00% of the diagonal (Hausdorff), volume not comparable"),
            std::string::npos)
      << format_report(info);
  EXPECT_NE(format_report_json(info).find("\"model_repair\""), std::string::npos);
}

// A repaired model's bundle is the same, byte for byte, every time: a fix and a (coarse) wrap.
TEST(Pipeline, ARepairedModelGivesTheSameBundleTwice) {
  TempDir t;
  const std::string models = std::string(SOFTGAIT_TEST_DATA) + "/models/bad/";
  BuildOptions fix;
  fix.previews = false;
  fix.repair.mode = RepairMode::Fix;
  BuildOptions wrap = fix;
  wrap.repair.mode = RepairMode::Wrap;
  wrap.repair.wrap_alpha = 0.2;
  wrap.repair.max_deviation = 0.5;
  wrap.accept_shape = true;
  int i = 0;
  for (const auto& [file, options] : {std::pair{"flipped_face.obj", fix}, std::pair{"self_intersecting.obj", wrap}}) {
    SCOPED_TRACE(file);
    const fs::path a = t.path / ("a" + std::to_string(i)), b = t.path / ("b" + std::to_string(i++));
    const BuildReport first = tetra_bundle(models + file, {{"low", 40}, {"med", 200}}, a.string(), options);
    tetra_bundle(models + file, {{"low", 40}, {"med", 200}}, b.string(), options);
    ASSERT_TRUE(first.repair.has_value());
    EXPECT_FALSE(first.repair->actions.empty());
    EXPECT_EQ(tree_bytes(a), tree_bytes(b));
  }
}

TEST(Pipeline, InfoAndExport) {
  TempDir t;
  const std::string dir = (t.path / "a").string();
  BuildOptions no_previews;
  no_previews.previews = false;
  build_bundle(small_spec(), kAssets + "/quadruped.spec.json", dir, no_previews);
  BuildReport info = bundle_info(dir);
  ASSERT_EQ(info.densities.size(), 2u);
  EXPECT_GT(info.densities[1].volume_ratio, 0.8);
  EXPECT_LT(info.densities[1].max_snap_error, 0.1);
  EXPECT_NE(format_report_json(info).find("\"max_snap_error_m\""), std::string::npos);
  std::ostringstream strength;
  strength << default_match_strength(kDefaultElasticity);
  EXPECT_NE(format_report(info).find("muscle calibration: nonlinear for elasticity " + to_string(kDefaultElasticity) +
                                     ", scales relative to medlow, coarser densities matched to medlow at strength " +
                                     strength.str() + "\n"),
            std::string::npos)
      << format_report(info);
  EXPECT_NE(format_report_json(info).find("\"match_density\": \"medlow\""), std::string::npos);
  // Re-placed with the linear calibration, the record says so and names no match.
  AuthorSpec linear = small_spec();
  linear.muscles.calibration = CalibrationMethod::Linear;
  // Previews of before survive a muscles --no-previews, and the report says they are old.
  fs::create_directories(dir + "/previews");
  write_file_atomic(dir + "/previews/low-iso.png", "earlier preview");
  const BuildReport kept = place_bundle_muscles(dir, linear, kAssets + "/quadruped.spec.json", no_previews);
  EXPECT_EQ(read_file(dir + "/previews/low-iso.png"), "earlier preview");
  EXPECT_EQ(kept.kept_previews, 1);
  EXPECT_NE(format_report(kept).find("kept " + dir + "/previews/ (1 files) from before: they show the bundle as it was"),
            std::string::npos);
  info = bundle_info(dir);
  ASSERT_TRUE(info.calibration.has_value());
  EXPECT_EQ(info.calibration->method, "linear");
  EXPECT_EQ(info.calibration->match, "");
  EXPECT_NE(format_report(info).find("muscle calibration: linear for elasticity " + to_string(kDefaultElasticity) + ", scales relative to medlow\n"), std::string::npos);
  auto files = export_density(dir, "low", "tetgen", (t.path / "low").string());
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(read_file(files[0]).rfind(std::to_string(info.densities[0].vertices) + " 3 0 0\n", 0), 0u);
  files = export_density(dir, "medlow", "vtk", (t.path / "m.vtk").string());
  EXPECT_NE(read_file(files[0]).find("CELL_TYPES"), std::string::npos);
  EXPECT_THROW(export_density(dir, "nope", "vtk", (t.path / "x.vtk").string()), Error);
}
