#include "test_util.h"
#include "softgait/formats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "softgait/error.h"
#include "test_meshes.h"

using namespace softgait;

namespace {
// The message an Error thrown by f carries ("" when nothing is thrown).
TetMesh odd_mesh() {
  TetMesh m = test::grid_box({1.0 / 3.0, 0.1, 1e-7}, {2, 1, 1});
  m.vertices[0].x = -std::nextafter(0.0, 1.0);  // a denormal survives the round trip too
  return m;
}
}  // namespace

TEST(Formats, TetRoundTripIsExact) {
  TetMesh m = odd_mesh();
  std::string text = format_tet(m);
  TetMesh back = parse_tet(text, "x.tet");
  EXPECT_EQ(back.vertices, m.vertices);
  EXPECT_EQ(back.tets, m.tets);
  EXPECT_EQ(format_tet(back), text);
}

TEST(Formats, DoublesRoundTrip) {
  for (double d : {0.1, 1.0 / 3.0, -2.5e-300, 6.02214076e23, std::numeric_limits<double>::denorm_min()}) {
    EXPECT_EQ(std::strtod(format_double(d).c_str(), nullptr), d);
  }
}

struct BadCase {
  const char* text;
  const char* expected;  // substring of the message, which must also start with "bad.tet:<line>"
  int line;
};

class BadTet : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadTet, NamesFileLineAndProblem) {
  const BadCase& c = GetParam();
  std::string msg = error_of([&] { parse_tet(c.text, "bad.tet"); });
  ASSERT_FALSE(msg.empty()) << "no error for: " << c.text;
  std::string prefix = "bad.tet";
  if (c.line > 0) prefix += ":" + std::to_string(c.line);
  EXPECT_EQ(msg.rfind(prefix + ": ", 0), 0u) << msg;
  EXPECT_NE(msg.find(c.expected), std::string::npos) << msg;
}

constexpr const char* kTetOk = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
INSTANTIATE_TEST_SUITE_P(
    Cases, BadTet,
    ::testing::Values(
        BadCase{"", "unexpected end of file", 0},
        BadCase{"softgait-tet 2\n", "unsupported softgait-tet version 2", 1},
        BadCase{"tetmesh 1\n", "expected header", 1},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n", "unexpected end of file", 4},
        BadCase{"softgait-tet 1\nvertices -3\n", "negative", 2},
        BadCase{"softgait-tet 1\nvertices 1000000000\n", "exceeds the limit", 2},
        BadCase{"softgait-tet 1\nvertices 4000000\n0 0 0\n", "does not fit", 2},
        BadCase{"softgait-tet 1\nvertices 1\n0 nan 0\ntets 0\n", "not finite", 3},
        BadCase{"softgait-tet 1\nvertices 1\n0 inf 0\ntets 0\n", "not finite", 3},
        BadCase{"softgait-tet 1\nvertices 1\n0 0\ntets 0\n", "3 fields", 3},
        BadCase{"softgait-tet 1\nvertices 1\n0 0 x\ntets 0\n", "not a number", 3},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 4\n", "out of range", 8},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 -1\n", "out of range", 8},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 2 1 3\n", "not positively oriented", 8},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 1 3\n", "repeats a vertex", 8},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 2\n0 1 2 3\n1 2 0 3\n", "duplicate", 9},
        BadCase{"softgait-tet 1\nvertices 4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\ntets 1\n0 1 2 3\n0 1 2 3\n", "after the tets", 9},
        BadCase{"softgait-tet 1\nvertices 5\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n5 5 5\ntets 1\n0 1 2 3\n", "used by no tet", 0}));

TEST(Formats, TetIgnoresCommentsAndCrLf) {
  std::string text = std::string("softgait-tet 1\r\n# a comment\r\nvertices 4\r\n") + kTetOk + "\ntets 1\r\n0 1 2 3\r\n";
  EXPECT_EQ(parse_tet(text, "x.tet").tets.size(), 1u);
}

TEST(Formats, Utf16IsRefused) {
  std::string text("s\0o\0f\0t\0", 8);
  EXPECT_NE(error_of([&] { parse_tet(text, "u.tet"); }).find("u.tet: contains NUL bytes"), std::string::npos);
}

TEST(Formats, MusclesRoundTripIsExact) {
  std::vector<Muscle> m = {{"hip_l", {3, 7}, {Vec3{0.1, 0.2, 0.3}, Vec3{-1.0 / 3, 2, 1e-9}}, {0.1, 1.0 / 3, 7.0}},
                           {"spine.1", {0, 1}, {Vec3{}, Vec3{1, 1, 1}}}};
  std::string text = format_muscles(m);
  auto back = parse_muscles(text, "m.txt", 8);
  ASSERT_EQ(back.size(), 2u);
  for (size_t i = 0; i < m.size(); ++i) {
    EXPECT_EQ(back[i].name, m[i].name);
    EXPECT_EQ(back[i].vertices, m[i].vertices);
    EXPECT_EQ(back[i].anchors, m[i].anchors);
    EXPECT_EQ(back[i].strength_scale, m[i].strength_scale);
  }
  EXPECT_EQ(format_muscles(back), text);
}

TEST(Formats, BadMusclesNameFileAndLine) {
  const std::string head = "softgait-muscles 2\nmuscles 2\n";
  struct C { std::string body; const char* expected; };
  std::vector<C> cases = {
      {"a 0 1 0 0 0 1 1 1 1 1 1\na 2 3 0 0 0 1 1 1 1 1 1\n", "bad.txt:4: muscle \"a\": duplicate name"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb 1 0 0 0 0 1 1 1 1 1 1\n", "bad.txt:4: muscle \"b\": joins the same two vertices"},
      {"a 0 9 0 0 0 1 1 1 1 1 1\nb 1 2 0 0 0 1 1 1 1 1 1\n", "bad.txt:3: muscle \"a\": vertex 9 out of range (mesh has 8 vertices)"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb 2 2 0 0 0 1 1 1 1 1 1\n", "bad.txt:4: muscle \"b\": both ends are vertex 2"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb/c 2 3 0 0 0 1 1 1 1 1 1\n", "bad.txt:4: muscle \"b/c\": invalid name"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb 2 3 0 0 0 1 nan 1 1 1 1\n", "bad.txt:4: muscle \"b\" anchor: 'nan' is not finite"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\n", "bad.txt:3: unexpected end of file"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb 2 3 0 0 0 1 1 1\n", "bad.txt:4: expected muscle 1 as name a b ax ay az bx by bz s0 s1 s2 (12 fields)"},
      {"a 0 1 0 0 0 1 1 1 1 1 1\nb 2 3 0 0 0 1 1 1 1 0 1\n", "bad.txt:4: muscle \"b\": strength scale 0, expected a positive number"},
  };
  for (const C& c : cases) {
    std::string msg = error_of([&] { parse_muscles(head + c.body, "bad.txt", 8); });
    EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << "got: " << msg;
  }
  // A version-1 file (no calibration) says how to get a current one.
  const std::string old = error_of([&] { parse_muscles("softgait-muscles 1\nmuscles 1\na 0 1 0 0 0 1 1 1\n", "old.txt", 8); });
  EXPECT_EQ(old.rfind("old.txt:1: softgait-muscles version 1 has no muscle strength calibration", 0), 0u) << old;
  // ... unless it has no muscles: then there is nothing to calibrate.
  EXPECT_TRUE(parse_muscles("softgait-muscles 1\n# a comment\nmuscles 0\n", "empty.txt", 8).empty());
}

TEST(Formats, ObjRoundTripIsExact) {
  SurfaceMesh s = boundary_surface(odd_mesh());
  std::string text = format_obj(s);
  SurfaceMesh back = parse_obj(text, "s.obj");
  EXPECT_EQ(back.vertices, s.vertices);
  EXPECT_EQ(back.faces, s.faces);
}

TEST(Formats, BadObjNamesFileAndLine) {
  EXPECT_EQ(error_of([] { parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "s.obj"); }).rfind("s.obj:4: face index 4 out of range", 0), 0u);
  EXPECT_EQ(error_of([] { parse_obj("v 0 0 0\nvn 1 0 0\n", "s.obj"); }).rfind("s.obj:2: unexpected 'vn'", 0), 0u);
  EXPECT_EQ(error_of([] { parse_obj("v 0 0 0\nf 1 2 3 4\n", "s.obj"); }).rfind("s.obj:2: expected a triangle", 0), 0u);
  EXPECT_EQ(error_of([] { parse_obj("v 0 0 -inf\n", "s.obj"); }).rfind("s.obj:1: vertex z", 0), 0u);
}

TEST(Formats, InteropExportsAreConsistent) {
  TetMesh m = test::grid_box({1, 1, 1}, {1, 1, 1});
  std::string node = format_tetgen_node(m), ele = format_tetgen_ele(m);
  EXPECT_EQ(node.rfind("8 3 0 0\n", 0), 0u);
  EXPECT_EQ(ele.rfind("6 4 0\n", 0), 0u);
  EXPECT_EQ(std::count(node.begin(), node.end(), '\n'), 9);
  EXPECT_EQ(std::count(ele.begin(), ele.end(), '\n'), 7);
  std::vector<Muscle> mus = {{"a", {0, 7}, {m.vertices[0], m.vertices[7]}}};
  std::string vtk = format_vtk(m, mus);
  EXPECT_NE(vtk.find("POINTS 8 double"), std::string::npos);
  EXPECT_NE(vtk.find("CELLS 7 33"), std::string::npos);
  EXPECT_NE(vtk.find("CELL_TYPES 7\n10\n10\n10\n10\n10\n10\n3\n"), std::string::npos);
}
