// Import: good models weld to closed outward surfaces; every bad one fails with a one-line Error
// naming the file and the problem.
#include "test_util.h"
#include "softgait/author/import.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <vector>
#include <map>
#include <functional>
#include <fstream>
#include <cmath>
#include <array>
#include <set>
#include <string>

#include "softgait/error.h"
#include "softgait/file_io.h"

namespace softgait::author {
namespace {

const std::string kModels = std::string(SOFTGAIT_TEST_DATA) + "/models/";

double enclosed_volume(const SurfaceMesh& m) {
  double v6 = 0;
  for (const auto& t : m.faces) v6 += dot(m.vertices[t[0]], cross(m.vertices[t[1]], m.vertices[t[2]]));
  return v6 / 6;
}

// Closed and consistently oriented: every directed edge once, its reverse once.
bool closed_oriented(const SurfaceMesh& m) {
  std::set<std::pair<int, int>> directed;
  for (const auto& t : m.faces)
    for (int i = 0; i < 3; ++i)
      if (!directed.insert({t[i], t[(i + 1) % 3]}).second) return false;
  for (const auto& [a, b] : directed)
    if (!directed.count({b, a})) return false;
  return true;
}

void expect_unit_cube(const SurfaceMesh& m) {
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.faces.size(), 12u);
  EXPECT_TRUE(closed_oriented(m));
  EXPECT_NEAR(enclosed_volume(m), 1.0, 1e-12);
  EXPECT_NO_THROW(check_surface(m, "cube"));
}

TEST(Import, CubeInEveryFormat) {
  for (const char* file : {"cube.obj", "cube_quads.obj", "cube.off", "cube.stl", "cube.ply"}) {
    SCOPED_TRACE(file);
    expect_unit_cube(import_model(kModels + file));
  }
}

// OFF allows comments and blank lines anywhere; assimp 5.2.5 would read them as vertex and face
// lines, so they are dropped before it reads the file, and an error still names the file's line.
TEST(Import, OffCommentsAndBlankLinesAreSkipped) {
  const SurfaceMesh commented = import_model(kModels + "cube_comments.off");
  expect_unit_cube(commented);
  EXPECT_EQ(commented.faces, import_model(kModels + "cube.off").faces);
  std::string text = read_file(kModels + "cube_comments.off");
  text.replace(text.find("1 1 1\n"), 5, "1 nan 1");
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("softgait-nan-comments-" + std::to_string(::getpid()) + ".off")).string();
  write_file_atomic(path, text);
  const std::string e = error_of([&] { import_model(path); });
  std::filesystem::remove(path);
  EXPECT_NE(e.find(".off:12: vertex 6 coordinate 'nan'"), std::string::npos) << e;
}

TEST(Import, DuplicatedSeamVerticesOfGroupsWeld) {
  // 6 o/g groups of 4 private corners each: 24 corners that must weld to 8 shared vertices.
  expect_unit_cube(import_model(kModels + "cube_groups.obj"));
}

TEST(Import, InwardSurfaceIsFlipped) {
  const SurfaceMesh m = import_model(kModels + "cube_inward.obj");
  expect_unit_cube(m);
}

TEST(Import, SameFileGivesSameMesh) {
  const SurfaceMesh a = import_model(kModels + "cube_groups.obj");
  const SurfaceMesh b = import_model(kModels + "cube_groups.obj");
  EXPECT_EQ(a.faces, b.faces);
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  for (std::size_t i = 0; i < a.vertices.size(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]);
}

// `file` (under models/bad/ unless it is a path) must fail with a message naming it and saying `what`.
void expect_rejected(const std::string& file, const std::string& what, const ImportLimits& limits = {}) {
  SCOPED_TRACE(file);
  const std::string path = file.find('/') == std::string::npos ? kModels + "bad/" + file : file;
  try {
    import_model(path, limits);
    ADD_FAILURE() << "no error for " << path;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(std::filesystem::path(path).filename().string()), std::string::npos) << message;
    EXPECT_NE(message.find(what), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

TEST(Import, OpenSurface) { expect_rejected("open.obj", "not closed: 4 boundary edge(s)"); }
TEST(Import, SelfIntersecting) { expect_rejected("self_intersecting.obj", "intersects itself"); }
TEST(Import, EmptyFile) { expect_rejected("empty.obj", "empty"); }
TEST(Import, PointsAndLinesOnly) { expect_rejected("lines.obj", "expected triangle"); }
TEST(Import, NanCoordinate) { expect_rejected("nan.obj", "nan.obj:8: 'v' coordinate 'nan'"); }
// assimp indexes its texture and normal arrays with a face's v/vt/vn fields unchecked.
TEST(Import, TextureIndexBeyondTextureCoordinates) { expect_rejected("texture_index.obj", "names texture coordinate '2' (expected 1..1"); }
TEST(Import, NormalIndexBeyondNormals) { expect_rejected("normal_index.obj", "names normal '2' (expected 1..1"); }
// assimp runs in a child process: its crash or hang is an error, and the process goes on.
TEST(Import, AssimpAbortIsAnError) {
  expect_rejected(kModels + "../bad/model_assimp_abort.ply", "assimp crashed reading it (signal SIGABRT: ai_assert failure");
  expect_unit_cube(import_model(kModels + "cube.ply"));  // the reader still works afterwards
}
TEST(Import, AssimpTimeLimit) {
  ImportLimits now;
  now.max_import_seconds = 1e-9;  // passed before the child can answer
  expect_rejected(kModels + "cube.obj", "assimp did not finish reading it within 1e-09 s", now);
}
TEST(Import, HugeIndex) { expect_rejected("huge_index.obj", "index"); }
TEST(Import, WrappedOffCount) { expect_rejected("wrapped_count.off", "1073741832 vertices"); }
TEST(Import, OffCountBeyond32Bits) { expect_rejected("overflow_count.off", "vertex count '5000000000'"); }
TEST(Import, OffCountBeyondFile) { expect_rejected("truncated.off", "only 20 lines follow"); }
TEST(Import, OffIndexOutOfRange) { expect_rejected("off_index.off", "off_index.off:22: vertex index '8' out of range"); }
TEST(Import, PlyCountAboveLimit) { expect_rejected("huge_count.ply", "huge_count.ply:3: PLY element vertex count '900000000'"); }
TEST(Import, PlyCountBeyondFile) { expect_rejected("truncated.ply", "body holds at most"); }
TEST(Import, BinaryStlCountBeyondFile) { expect_rejected("truncated.stl", "announces 3000000 triangles"); }
TEST(Import, PinchedVertex) { expect_rejected("pinched.obj", "not manifold at vertex"); }
TEST(Import, EdgeInFourFaces) { expect_rejected("crowded_edge.obj", "in more than two faces"); }
TEST(Import, TwoParts) { expect_rejected("two_parts.obj", "2 separate parts"); }
TEST(Import, InconsistentOrientation) { expect_rejected("flipped_face.obj", "not consistently oriented"); }
TEST(Import, ZeroAreaTriangle) { expect_rejected("zero_area.obj", "zero area"); }
TEST(Import, NoVolume) { expect_rejected("flat.obj", "encloses no volume"); }
TEST(Import, MissingFile) { expect_rejected(kModels + "bad/no_such_model.obj", "no_such_model.obj"); }

TEST(Import, Directory) {
  const auto dir = std::filesystem::temp_directory_path() / "softgait_import_dir_test.obj";
  std::filesystem::create_directories(dir);
  expect_rejected(dir.string(), "softgait_import_dir_test.obj");
  std::filesystem::remove(dir);
}

TEST(Import, UnknownExtension) { expect_rejected(kModels + "cube.obj.unknown_format", "unsupported file type"); }

TEST(Import, Limits) {
  ImportLimits small;
  small.max_file_bytes = 100;
  try {
    import_model(kModels + "cube.stl", small);
    ADD_FAILURE() << "size cap ignored";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cube.stl"), std::string::npos) << e.what();
  }
  ImportLimits few;
  few.max_vertices = 20;  // cube_groups has 24 corners before welding
  expect_rejected(kModels + "cube_groups.obj", "more than 20 'v' lines", few);
  ImportLimits tiny;
  tiny.max_abs_coordinate = 0.5;
  expect_rejected(kModels + "cube.obj", "has coordinate 1", tiny);
}

TEST(CheckSurface, IndexOutOfRange) {
  SurfaceMesh m = import_model(kModels + "cube.obj");
  m.faces[3][1] = 8;
  EXPECT_THROW(check_surface(m, "mesh"), Error);
  m.faces[3][1] = -1;
  EXPECT_THROW(check_surface(m, "mesh"), Error);
}

TEST(CheckSurface, SelfIntersectionIsOptional) {
  // The self-intersecting fixture passes every other check.
  SurfaceMesh m;
  const Vec3 v[9] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}, {0.5, 0.5, -0.5}};
  m.vertices.assign(v, v + 9);
  m.faces = {{0, 3, 2}, {0, 2, 1}, {0, 1, 5}, {0, 5, 4}, {2, 3, 7}, {2, 7, 6}, {1, 2, 6}, {1, 6, 5}, {0, 4, 7}, {0, 7, 3},
             {4, 5, 8}, {5, 6, 8}, {6, 7, 8}, {7, 4, 8}};
  EXPECT_NO_THROW(check_surface(m, "spike", {}, false));
  EXPECT_TRUE(surface_self_intersects(m));
  EXPECT_THROW(check_surface(m, "spike"), Error);
  m.vertices[8] = {0.5, 0.5, 1.5};  // the spike outward instead: valid
  EXPECT_FALSE(surface_self_intersects(m));
  EXPECT_NO_THROW(check_surface(m, "spike"));
}

}  // namespace
}  // namespace softgait::author

namespace softgait::author {
namespace {

// An OBJ of `faces` over `vertices` in a scratch folder.
std::string write_obj(const std::string& name, const std::vector<Vec3>& vertices, const std::vector<std::array<int, 3>>& faces) {
  const std::string path = (std::filesystem::temp_directory_path() / ("softgait-repair-" + name + ".obj")).string();
  std::ofstream out(path);
  for (const Vec3& v : vertices) out << "v " << v.x << " " << v.y << " " << v.z << "\n";
  for (const auto& f : faces) out << "f " << f[0] + 1 << " " << f[1] + 1 << " " << f[2] + 1 << "\n";
  return path;
}

// A unit cube whose faces are n x n grids of quads, two triangles each, outward.
SurfaceMesh grid_cube(int n) {
  SurfaceMesh m;
  std::map<std::array<long, 3>, int> index;
  auto vertex = [&](long x, long y, long z) {
    const auto [it, added] = index.emplace(std::array<long, 3>{x, y, z}, static_cast<int>(m.vertices.size()));
    if (added) m.vertices.push_back({double(x) / n, double(y) / n, double(z) / n});
    return it->second;
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side)
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          auto at = [&](int a, int b) {
            std::array<long, 3> p{};
            p[axis] = side * n;
            p[(axis + 1) % 3] = a;
            p[(axis + 2) % 3] = b;
            return vertex(p[0], p[1], p[2]);
          };
          const int q[4] = {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)};
          if (side == 1) {
            m.faces.push_back({q[0], q[1], q[2]});
            m.faces.push_back({q[0], q[2], q[3]});
          } else {
            m.faces.push_back({q[0], q[2], q[1]});
            m.faces.push_back({q[0], q[3], q[2]});
          }
        }
  return m;
}

RepairOptions mode(RepairMode m) {
  RepairOptions o;
  o.mode = m;
  return o;
}

TEST(Repair, FixLeavesASoundModelAsItIs) {
  for (const char* file : {"cube.obj", "cube_quads.obj", "cube.off", "cube.stl", "cube.ply", "cube_inward.obj"}) {
    SCOPED_TRACE(file);
    RepairReport r;
    const SurfaceMesh fixed = import_model(kModels + file, {}, mode(RepairMode::Fix), &r);
    const SurfaceMesh as_read = import_model(kModels + file);
    EXPECT_EQ(fixed.vertices.size(), as_read.vertices.size());
    EXPECT_EQ(fixed.faces, as_read.faces);
    EXPECT_FALSE(r.changed());
    EXPECT_EQ(r.mode, "fix");
  }
}

TEST(Repair, FixFillsASmallHoleAndTurnsAFlippedFace) {
  SurfaceMesh cube = grid_cube(40);
  cube.faces.erase(cube.faces.begin() + 40);  // one small triangle missing: legs of 1/40, on a face
  const std::string open = write_obj("hole", cube.vertices, cube.faces);
  EXPECT_NE(error_of([&] { import_model(open); }).find("surface is not closed: 3 boundary edge(s)"), std::string::npos);
  RepairReport r;
  const SurfaceMesh fixed = import_model(open, {}, mode(RepairMode::Fix), &r);
  EXPECT_NO_THROW(check_surface(fixed, "fixed"));
  ASSERT_EQ(r.actions.size(), 1u);
  EXPECT_EQ(r.actions[0].rfind("filled 1 holes (3 boundary edges, ", 0), 0u) << r.actions[0];
  // The hole's triangle is put back where it was; its inside lies as far from the surface read as
  // its inradius, h (2 - sqrt 2) / 2 for legs h, which the distance measures (within its sampling).
  const double inradius = (1.0 / 40) * (2 - std::sqrt(2.0)) / 2, diagonal = std::sqrt(3.0);
  EXPECT_LE(r.hausdorff_ratio, inradius / diagonal * 1.0001);
  EXPECT_GE(r.hausdorff_ratio, 0.75 * inradius / diagonal);
  EXPECT_TRUE(std::isnan(r.volume_change));  // an open surface encloses no volume to compare with
  EXPECT_NEAR(enclosed_volume(fixed), 1.0, 1e-12);

  RepairReport flipped;
  const SurfaceMesh turned = import_model(kModels + "bad/flipped_face.obj", {}, mode(RepairMode::Fix), &flipped);
  expect_unit_cube(turned);
  EXPECT_EQ(flipped.actions, std::vector<std::string>{"turned 1 faces to agree with their neighbours and face outward"});
}

TEST(Repair, FixRefusesWhatItCannotMakeSoundAndSaysToWrap) {
  EXPECT_NE(error_of([&] { import_model(kModels + "bad/pinched.obj", {}, mode(RepairMode::Fix)); })
                .find("after --repair fix (split 1 non-manifold vertices (a copy for each fan of faces)): surface has 2 "
                      "separate parts (expected one connected closed surface); try --repair wrap"),
            std::string::npos);
  EXPECT_NE(error_of([&] { import_model(kModels + "bad/self_intersecting.obj", {}, mode(RepairMode::Fix)); })
                .find("surface intersects itself (expected a surface without self-intersections); try --repair wrap"),
            std::string::npos);
  // A large hole filled is far from the surface read: the bound refuses it, naming the measure.
  const std::string e = error_of([&] { import_model(kModels + "bad/open.obj", {}, mode(RepairMode::Fix)); });
  EXPECT_NE(e.find("open.obj: --repair fix moved the surface by 28.8% of the bounding-box diagonal (two-sided "
                   "Hausdorff distance), expected at most 1% (--max-repair-deviation)"),
            std::string::npos)
      << e;
  RepairOptions wide = mode(RepairMode::Fix);
  wide.max_deviation = 0.5;
  expect_unit_cube(import_model(kModels + "bad/open.obj", {}, wide));
}

TEST(Repair, WrapMakesOverlappingBoxesAndATriangleSoupSoundAndIsDeterministic) {
  SurfaceMesh a = grid_cube(1), boxes = a;
  for (const Vec3& v : a.vertices) boxes.vertices.push_back(v + Vec3{0.5, 0.5, 0.5});
  for (const auto& f : a.faces) boxes.faces.push_back({f[0] + 8, f[1] + 8, f[2] + 8});
  SurfaceMesh soup;  // the cube's triangles apart, each shrunk 2% towards its centre
  for (const auto& f : a.faces) {
    const Vec3 c = (a.vertices[f[0]] + a.vertices[f[1]] + a.vertices[f[2]]) * (1.0 / 3);
    const int base = static_cast<int>(soup.vertices.size());
    for (int k = 0; k < 3; ++k) soup.vertices.push_back(c + (a.vertices[f[k]] - c) * 0.98);
    soup.faces.push_back({base, base + 1, base + 2});
  }
  for (const auto& [name, model] : {std::pair{"boxes", boxes}, std::pair{"soup", soup}}) {
    SCOPED_TRACE(name);
    const std::string path = write_obj(name, model.vertices, model.faces);
    EXPECT_NE(error_of([&] { import_model(path); }), "");
    EXPECT_NE(error_of([&] { import_model(path, {}, mode(RepairMode::Fix)); }).find("try --repair wrap"), std::string::npos);
    RepairReport r;
    RepairOptions o = mode(RepairMode::Wrap);
    // The boxes' faces inside each other are gone from the wrap: cube A's corner (1, 1, 1) lies 0.5
    // inside B, a tenth and more of the diagonal 1.5 sqrt 3, so the default bound (5%) refuses it.
    if (std::string(name) == "boxes") {
      EXPECT_NE(error_of([&] { import_model(path, {}, o); }).find("moved the surface by 19."), std::string::npos);
      o.max_deviation = 0.3;
    }
    const SurfaceMesh wrapped = import_model(path, {}, o, &r);
    EXPECT_NO_THROW(check_surface(wrapped, name));
    ASSERT_EQ(r.actions.size(), 1u);
    EXPECT_EQ(r.actions[0].rfind("wrapped with alpha ", 0), 0u) << r.actions[0];
    if (std::string(name) == "boxes") {
      EXPECT_NEAR(r.hausdorff_ratio, 0.5 / (1.5 * std::sqrt(3.0)), 0.01);
    } else {
      EXPECT_GT(r.hausdorff_ratio, 0.001);  // at least the offset, 0.2% of the diagonal
      EXPECT_LT(r.hausdorff_ratio, 0.05);
    }
    const SurfaceMesh again = import_model(path, {}, o);
    EXPECT_EQ(again.faces, wrapped.faces);
    ASSERT_EQ(again.vertices.size(), wrapped.vertices.size());
    for (size_t i = 0; i < again.vertices.size(); ++i) EXPECT_EQ(norm(again.vertices[i] - wrapped.vertices[i]), 0.0);
  }
}

// Two cubes two sides apart stay two parts in a wrap of alpha 2%; the error says a wider alpha joins them.
TEST(Repair, WrapOfPartsFarApartSaysHowToJoinThem) {
  SurfaceMesh a = grid_cube(1), two = a;
  for (const Vec3& v : a.vertices) two.vertices.push_back(v + Vec3{3, 0, 0});
  for (const auto& f : a.faces) two.faces.push_back({f[0] + 8, f[1] + 8, f[2] + 8});
  const std::string path = write_obj("two_cubes", two.vertices, two.faces);
  const std::string e = error_of([&] { import_model(path, {}, mode(RepairMode::Wrap)); });
  EXPECT_NE(e.find("surface has 2 separate parts (expected one connected closed surface); a --wrap-alpha wider than "
                   "the gaps between them joins them"),
            std::string::npos)
      << e;
}

// An open cube's opening is far wider than the default alpha: its wrap goes in and wraps both
// sides of each wall, a shell twice the offset thick with nothing inside to mesh, and is refused.
// An alpha wider than the opening closes it (the lid is far from the walls read: a wide bound).
TEST(Repair, WrapRefusesTheShellOfAnOpenSurface) {
  const std::string path = kModels + "bad/open.obj";  // a unit cube without its top
  const std::string e = error_of([&] { import_model(path, {}, mode(RepairMode::Wrap)); });
  EXPECT_NE(e.find("open.obj: --repair wrap made a shell 0."), std::string::npos) << e;
  EXPECT_NE(e.find("around an open or flat surface, with nothing inside to mesh (expected a wrap that encloses the "
                   "model; a --wrap-alpha wider than its openings closes them)"),
            std::string::npos)
      << e;
  RepairOptions wide = mode(RepairMode::Wrap);
  wide.wrap_alpha = 0.8;
  wide.max_deviation = 0.5;
  RepairReport r;
  const SurfaceMesh closed = import_model(path, {}, wide, &r);
  EXPECT_NO_THROW(check_surface(closed, "closed"));
  EXPECT_NEAR(enclosed_volume(closed), 1.0, 0.05);
}

}  // namespace
}  // namespace softgait::author
