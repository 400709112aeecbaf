#include "softgait/author/spec.h"

#include <gtest/gtest.h>

#include "softgait/error.h"

using namespace softgait;
using namespace softgait::author;

namespace {
std::string error_of(const std::string& text) {
  try {
    parse_author_spec(text, "dir/spec.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Spec, TheShippedSpecParses) {
  AuthorSpec s = read_author_spec(std::string(SOFTGAIT_SOURCE_DIR) + "/assets/quadruped/quadruped.spec.json");
  EXPECT_EQ(s.densities.size(), 5u);
  EXPECT_EQ(s.densities[0].name, "low");
  EXPECT_EQ(s.densities[4].target_vertices, 10000);
  EXPECT_EQ(s.muscles.list.size(), 8u);
  EXPECT_TRUE(s.symmetry.has_value());
  EXPECT_NE(s.model.find("assets/quadruped/quadruped.obj"), std::string::npos);
}

TEST(Spec, DefaultsAndRelativeModelPath) {
  AuthorSpec s = parse_author_spec(R"({"model": "m.obj"})", "dir/spec.json");
  EXPECT_EQ(s.model, "dir/m.obj");
  EXPECT_EQ(s.densities.size(), 5u);
  EXPECT_FALSE(s.symmetry);
  EXPECT_TRUE(s.muscles.list.empty());
}

TEST(Spec, ShapeTolerance) {
  const AuthorSpec defaults = parse_author_spec("{}", "s.json");
  EXPECT_EQ(defaults.shape_tolerance.volume, 0.03);
  EXPECT_EQ(defaults.shape_tolerance.hausdorff, 0.03);
  const AuthorSpec s = parse_author_spec(R"({"shape_tolerance": {"hausdorff": 0.08}})", "s.json");
  EXPECT_EQ(s.shape_tolerance.volume, 0.03);
  EXPECT_EQ(s.shape_tolerance.hausdorff, 0.08);
}

TEST(Spec, EndpointsAsPositionsOrVertices) {
  AuthorSpec s = parse_author_spec(
      R"({"muscles": {"list": [{"name": "a_l", "a": [1, 2, 3], "b": {"density": "low", "vertex": 4}, "mirror": true}]}})",
      "s.json");
  ASSERT_EQ(s.muscles.list.size(), 1u);
  EXPECT_EQ(*s.muscles.list[0].a.position, (Vec3{1, 2, 3}));
  EXPECT_EQ(s.muscles.list[0].b.density, "low");
  EXPECT_EQ(s.muscles.list[0].b.vertex, 4);
}

TEST(Spec, BadSpecsNameTheElement) {
  struct C { const char* text; const char* expected; };
  for (const C& c : std::vector<C>{
           {R"({"modle": "m.obj"})", "dir/spec.json: modle: unknown key"},
           {R"({"model": 3})", "dir/spec.json: model: expected a string"},
           {R"({"densities": []})", "dir/spec.json: densities: expected a non-empty array"},
           {R"({"densities": [{"name": "a", "vertices": 100}, {"name": "b", "vertices": 50}]})",
            "dir/spec.json: densities[1].vertices: expected more vertices"},
           {R"({"densities": [{"name": "A", "vertices": 100}]})", "dir/spec.json: densities[0].name: invalid name"},
           {R"({"densities": [{"name": "a", "vertices": 3}]})", "dir/spec.json: densities[0].vertices: expected an integer in [8"},
           {R"({"muscles": {"list": [{"name": "x", "a": [0, 0], "b": [1, 1, 1]}]}})",
            "dir/spec.json: muscles.list[0].a: expected an array of 3 numbers"},
           {R"({"muscles": {"list": [{"name": "x", "a": [0, 0, 0], "b": [0, 0, 0]}]}})",
            "dir/spec.json: muscles.list[0].b: the same position as a"},
           {R"({"muscles": {"list": [{"name": "x", "a": [0, 0, 0], "b": [1, 0, 0], "mirror": true}]}})",
            "dir/spec.json: muscles.list[0].name: a mirrored muscle's name must end in \"_l\""},
           {R"({"muscles": {"list": [{"name": "x_l", "a": [0, 0, 0], "b": [1, 0, 0], "mirror": true},
                                     {"name": "x_r", "a": [0, 0, 0], "b": [1, 0, 0]}]}})",
            "dir/spec.json: muscles.list[1].name: duplicate muscle \"x_r\""},
           {R"({"muscles": {"list": [{"name": "x y", "a": [0, 0, 0], "b": [1, 0, 0]}]}})",
            "dir/spec.json: muscles.list[0].name: invalid muscle name"},
           {R"({"muscles": {"list": [{"name": "x", "a": {"vertex": 1}, "b": [1, 0, 0]}]}})",
            "dir/spec.json: muscles.list[0].a.density: missing"},
           {R"({"densities": [{"name": "a", "vertices": 100}, {"name": "b", "vertices": 60000}],
                "muscles": {"list": [{"name": "x", "a": [0, 0, 0], "b": [1, 0, 0]}]}})",
            "dir/spec.json: densities[1].vertices: 60000 with muscles (expected at most 50000"},
           {R"({"previews": {"views": ["back"]}})", "dir/spec.json: previews.views[0]: expected one of"},
           {R"({"shape_tolerance": {"volume": -0.1}})", "dir/spec.json: shape_tolerance.volume: expected a number in [0"},
           {R"({"shape_tolerance": {"hausdorf": 0.05}})", "dir/spec.json: shape_tolerance.hausdorf: unknown key"},
           {R"({"symmetry_plane": {"normal": [0, 0, 0]}})", "dir/spec.json: symmetry_plane.normal: expected a non-zero"},
           {"{\"model\": \"m.obj\",\n}", "dir/spec.json:2: column"},
       }) {
    std::string msg = error_of(c.text);
    EXPECT_EQ(msg.rfind(c.expected, 0), 0u) << "spec: " << c.text << "\ngot: " << msg;
  }
}
