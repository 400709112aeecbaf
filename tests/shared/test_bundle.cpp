#include "test_util.h"
#include "softgait/bundle.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/formats.h"
#include "test_meshes.h"

using namespace softgait;
namespace fs = std::filesystem;

namespace {
struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("softgait-test-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::vector<Density> two_densities() {
  std::vector<Density> out;
  for (auto [name, n] : {std::pair{"low", 1}, std::pair{"med", 3}}) {
    Density d;
    d.name = name;
    d.tet = test::grid_box({1.0, 0.5, 0.25}, {2 * n, n, n});
    d.surface = boundary_surface(d.tet);
    d.muscles = remap_muscles({{"m_l", {0, 0}, {Vec3{0, 0, 0}, Vec3{1, 0.5, 0.25}}}}, d.tet);
    out.push_back(d);
  }
  return out;
}

Manifest manifest() {
  Manifest m;
  m.model_name = "box.obj";
  m.source_hash = content_hash("box");
  m.symmetry = {{0, 0, 1}, 0.125};
  return m;
}

void overwrite(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }
}  // namespace

TEST(Bundle, RoundTrip) {
  TempDir t;
  auto dir = (t.path / "b").string();
  auto dens = two_densities();
  write_bundle(dir, manifest(), dens);
  Bundle b = read_bundle(dir);
  ASSERT_EQ(b.densities.size(), 2u);
  EXPECT_EQ(b.manifest.model_name, "box.obj");
  EXPECT_EQ(b.manifest.symmetry.offset, 0.125);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(b.densities[i].tet.vertices, dens[i].tet.vertices);
    EXPECT_EQ(b.densities[i].tet.tets, dens[i].tet.tets);
    EXPECT_EQ(b.densities[i].surface.faces, dens[i].surface.faces);
    EXPECT_EQ(b.densities[i].muscles[0].vertices, dens[i].muscles[0].vertices);
    EXPECT_EQ(b.manifest.densities[i].vertex_count, static_cast<long long>(dens[i].tet.vertices.size()));
  }
  EXPECT_EQ(&b.density("med"), &b.densities[1]);
  EXPECT_NE(error_of([&] { b.density("max"); }).find("has no density \"max\", expected one of: low, med"), std::string::npos);
  EXPECT_EQ(format_manifest(parse_manifest(read_file(dir + "/bundle.json"), "x")), read_file(dir + "/bundle.json"));
}

TEST(Bundle, RewriteReplacesAtomicallyAndLeavesNoTemporaries) {
  TempDir t;
  auto dir = (t.path / "b").string();
  write_bundle(dir, manifest(), two_densities());
  auto dens = two_densities();
  dens.pop_back();
  write_bundle(dir, manifest(), dens);
  EXPECT_EQ(read_bundle(dir).densities.size(), 1u);
  EXPECT_FALSE(fs::exists(dir + "/med.tet"));
  int entries = 0;
  for (auto& e : fs::directory_iterator(t.path)) { (void)e; ++entries; }
  EXPECT_EQ(entries, 1);
}

TEST(Bundle, RefusesToReplaceSomethingThatIsNotABundle) {
  TempDir t;
  fs::create_directories(t.path / "notes");
  overwrite(t.path / "notes" / "keep.txt", "precious");
  EXPECT_NE(error_of([&] { write_bundle((t.path / "notes").string(), manifest(), two_densities()); })
                .find("is not a bundle"), std::string::npos);
  EXPECT_EQ(read_file((t.path / "notes" / "keep.txt").string()), "precious");
}

TEST(Bundle, InvalidDensityIsRefusedBeforeAnythingIsWritten) {
  TempDir t;
  auto dens = two_densities();
  dens[1].muscles.push_back(dens[1].muscles[0]);  // duplicate name
  EXPECT_NE(error_of([&] { write_bundle((t.path / "b").string(), manifest(), dens); }).find("duplicate name"),
            std::string::npos);
  EXPECT_TRUE(fs::is_empty(t.path));
}

TEST(Bundle, DetectsEditedFilesAndBadManifests) {
  TempDir t;
  auto dir = (t.path / "b").string();
  write_bundle(dir, manifest(), two_densities());
  const std::string mpath = dir + "/bundle.json";
  const std::string good = read_file(mpath);

  // A changed mesh file no longer matches its hash.
  std::string tet = read_file(dir + "/low.tet");
  overwrite(dir + "/low.tet", tet + "# edited\n");
  EXPECT_NE(error_of([&] { read_bundle(dir); }).find(mpath + ": density \"low\": content hash"), std::string::npos);
  overwrite(dir + "/low.tet", tet);

  struct C { std::string from, to, expected; };
  std::vector<C> cases = {
      {"\"format_version\": 1", "\"format_version\": 7", mpath + ": format_version: unsupported version 7"},
      {"\"units\": \"m\"", "\"units\": \"mm\"", mpath + ": units: expected \"m\""},
      {"\"name\": \"low\"", "\"name\": \"med\"", mpath + ": densities[1].name: duplicate density \"med\""},
      {"\"tet\": \"low.tet\"", "\"tet\": \"../low.tet\"", mpath + ": densities[0].files: \"../low.tet\" is not a plain"},
      {"\"units\": \"m\"", "\"units\": \"m\", \"colour\": 3", mpath + ": colour: unknown key"},
      {"\"units\": \"m\"", "\"units\": \"m\",", mpath + ":"},
      {"\"normal\": [", "\"normal\": [0,", mpath + ": symmetry_plane.normal: expected an array of 3 numbers"},
  };
  for (const C& c : cases) {
    std::string text = good;
    size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    overwrite(mpath, text);
    std::string msg = error_of([&] { read_bundle(dir); });
    EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << "got: " << msg;
  }
  overwrite(mpath, good);
  EXPECT_NO_THROW(read_bundle(dir));

  // A missing file and a folder where a file should be are named.
  fs::rename(dir + "/med.obj", dir + "/med.obj.away");
  EXPECT_EQ(error_of([&] { read_bundle(dir); }).rfind(dir + "/med.obj: cannot open", 0), 0u);
  fs::create_directories(dir + "/med.obj");
  EXPECT_EQ(error_of([&] { read_bundle(dir); }).rfind(dir + "/med.obj: is a directory", 0), 0u);
  EXPECT_EQ(error_of([&] { read_bundle((t.path / "nothing").string()); }).find("is not a bundle folder"),
            (t.path / "nothing").string().size() + 2);
}

TEST(Bundle, MuscleCalibrationIsRecordedAndChecked) {
  TempDir t;
  auto dir = (t.path / "b").string();
  Manifest m = manifest();
  write_bundle(dir, m, two_densities());
  EXPECT_FALSE(read_bundle(dir).manifest.calibration.has_value());  // bundles before the record
  m.calibration = MuscleCalibration{"nonlinear", "med", "med", 0.1, Elasticity::NodalBlend};
  write_bundle(dir, m, two_densities());
  const std::string mpath = dir + "/bundle.json";
  const std::string good = read_file(mpath);
  const Bundle b = read_bundle(dir);
  ASSERT_TRUE(b.manifest.calibration.has_value());
  EXPECT_EQ(b.manifest.calibration->method, "nonlinear");
  EXPECT_EQ(b.manifest.calibration->reference, "med");
  EXPECT_EQ(b.manifest.calibration->match, "med");
  EXPECT_EQ(b.manifest.calibration->matched_strength, 0.1);
  EXPECT_EQ(b.manifest.calibration->elasticity, Elasticity::NodalBlend);
  EXPECT_EQ(format_manifest(b.manifest), good);
  // The record is not part of the bundle's identity (the files are the same muscles).
  Manifest without = b.manifest;
  without.calibration.reset();
  EXPECT_EQ(bundle_hash(without), bundle_hash(b.manifest));

  struct C { std::string from, to, expected; };
  const std::vector<C> cases = {
      {"\"method\": \"nonlinear\"", "\"method\": \"cubic\"",
       mpath + ": muscle_calibration.method: \"cubic\" is not a calibration, expected \"linear\" or \"nonlinear\""},
      {"\"reference_density\": \"med\"", "\"reference_density\": \"max\"",
       mpath + ": muscle_calibration.reference_density: \"max\" is not one of the bundle's densities"},
      {"\"match_density\": \"med\"", "\"match_density\": \"high\"",
       mpath + ": muscle_calibration.match_density: \"high\" is not one of the bundle's densities"},
      {"\"method\": \"nonlinear\"", "\"method\": \"linear\"",
       mpath + ": muscle_calibration.match_density: only a nonlinear calibration matches densities"},
      {"\"matched_strength\": 0.1", "\"matched_strength\": -0.1", mpath + ": muscle_calibration.matched_strength:"},
      {"\"matched_strength\": 0.1", "\"matched_strength\": 0.1, \"when\": 1", mpath + ": muscle_calibration.when: unknown key"},
      {"\"elasticity\": \"nodal\"", "\"elasticity\": \"hex\"",
       mpath + ": muscle_calibration.elasticity: \"hex\" is not an elastic formulation, expected \"tet\" or \"nodal\""},
  };
  for (const C& c : cases) {
    std::string text = good;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    overwrite(mpath, text);
    const std::string msg = error_of([&] { read_bundle(dir); });
    EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << "got: " << msg;
  }
  // Bundles written before the formulation was recorded were calibrated for the only one then.
  std::string old = good;
  const std::string key = "\"elasticity\": \"nodal\",";
  const size_t at = old.find(key);
  ASSERT_NE(at, std::string::npos);
  old.erase(at, key.size());
  overwrite(mpath, old);
  EXPECT_EQ(read_bundle(dir).manifest.calibration->elasticity, Elasticity::Tet);
}

// Whether the densities are a mirrored half: written, read back, "whole" when absent (bundles
// before it), and anything else refused naming the key.
TEST(Bundle, MeshSymmetryIsRecordedAndChecked) {
  TempDir t;
  auto dir = (t.path / "b").string();
  Manifest m = manifest();
  m.mirrored_mesh = true;
  write_bundle(dir, m, two_densities());
  const std::string mpath = dir + "/bundle.json";
  const std::string good = read_file(mpath);
  EXPECT_TRUE(read_bundle(dir).manifest.mirrored_mesh);
  EXPECT_NE(good.find("\"mesh_symmetry\": \"mirrored\""), std::string::npos);
  std::string text = good;
  text.replace(text.find("\"mesh_symmetry\": \"mirrored\","), std::string("\"mesh_symmetry\": \"mirrored\",").size(), "");
  overwrite(mpath, text);
  EXPECT_FALSE(read_bundle(dir).manifest.mirrored_mesh);
  text = good;
  text.replace(text.find("\"mirrored\""), std::string("\"mirrored\"").size(), "\"half\"");
  overwrite(mpath, text);
  EXPECT_EQ(error_of([&] { read_bundle(dir); }),
            mpath + ": mesh_symmetry: \"half\", expected \"mirrored\" or \"whole\"");
}

TEST(Bundle, ModelRepairIsRecordedAndChecked) {
  TempDir t;
  auto dir = (t.path / "b").string();
  Manifest m = manifest();
  write_bundle(dir, m, two_densities());
  EXPECT_EQ(read_file(dir + "/bundle.json").find("model_repair"), std::string::npos);  // used as read: absent
  m.repair = ModelRepair{"fix", {"filled 1 holes (3 boundary edges, 0.06 m of boundary)"}, 0.0042, std::nan("")};
  write_bundle(dir, m, two_densities());
  const Manifest back = read_bundle(dir).manifest;
  ASSERT_TRUE(back.repair.has_value());
  EXPECT_EQ(back.repair->mode, "fix");
  EXPECT_EQ(back.repair->actions, m.repair->actions);
  EXPECT_EQ(back.repair->hausdorff_ratio, 0.0042);
  EXPECT_TRUE(std::isnan(back.repair->volume_change));  // null: the model read enclosed no volume
  const std::string mpath = dir + "/bundle.json";
  std::string text = read_file(mpath);
  text.replace(text.find("\"fix\""), 5, "\"glue\"");
  overwrite(mpath, text);
  EXPECT_EQ(error_of([&] { read_bundle(dir); }), mpath + ": model_repair.mode: \"glue\" is not a repair, expected \"fix\" or \"wrap\"");
}

TEST(Bundle, DensityShapeIsRecordedAndChecked) {
  TempDir t;
  auto dir = (t.path / "b").string();
  std::vector<Density> densities = two_densities();
  write_bundle(dir, manifest(), densities);
  for (const Density& d : read_bundle(dir).densities) EXPECT_FALSE(d.shape.has_value());  // bundles before the record
  densities[0].shape = DensityShape{0.8395, 0.0674};
  densities[1].shape = DensityShape{1.0, 0.0};
  write_bundle(dir, manifest(), densities);
  const std::string mpath = dir + "/bundle.json";
  const std::string good = read_file(mpath);
  const Bundle b = read_bundle(dir);
  ASSERT_TRUE(b.densities[0].shape.has_value());
  EXPECT_EQ(b.densities[0].shape->volume_ratio, 0.8395);
  EXPECT_EQ(b.densities[0].shape->hausdorff_ratio, 0.0674);
  ASSERT_TRUE(b.manifest.densities[1].shape.has_value());
  EXPECT_EQ(b.manifest.densities[1].shape->volume_ratio, 1.0);
  EXPECT_EQ(format_manifest(b.manifest), good);
  // Read and rewritten (as `muscles` does), the record stays.
  write_bundle(dir, b.manifest, b.densities);
  EXPECT_EQ(read_file(mpath), good);
  // Not part of the bundle's identity.
  Manifest without = b.manifest;
  for (DensityInfo& d : without.densities) d.shape.reset();
  EXPECT_EQ(bundle_hash(without), bundle_hash(b.manifest));

  struct C { std::string from, to, expected; };
  const std::vector<C> cases = {
      {"\"volume_ratio\": 0.8395", "\"volume_ratio\": -1", mpath + ": densities[0].shape.volume_ratio:"},
      {"\"hausdorff_ratio\": 0.0674", "\"hausdorff_ratio\": \"small\"", mpath + ": densities[0].shape.hausdorff_ratio:"},
      {"\"hausdorff_ratio\": 0.0674", "\"hausdorff_ratio\": 0.0674, \"area_ratio\": 1",
       mpath + ": densities[0].shape.area_ratio: unknown key"},
      {"\"volume_ratio\": 0.8395,", "", mpath + ": densities[0].shape.volume_ratio:"},
  };
  for (const C& c : cases) {
    std::string text = good;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    overwrite(mpath, text);
    const std::string msg = error_of([&] { read_bundle(dir); });
    EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << "got: " << msg;
  }
}

TEST(Bundle, SurfaceMustBeTheTetBoundary) {
  TempDir t;
  auto dens = two_densities();
  dens[0].surface.faces.pop_back();
  auto dir = (t.path / "b").string();
  write_bundle(dir, manifest(), dens);
  EXPECT_NE(error_of([&] { read_bundle(dir); }).find("low.obj: "), std::string::npos);
}
