// Tests of softgait::render: rendered content, view conventions, determinism, PNG and sheets.
#include <gtest/gtest.h>

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#include <dirent.h>
#include <stb_image.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>

#include "softgait/error.h"
#include "softgait/render/renderer.h"

namespace softgait::render {
namespace {

// Axis-aligned box [lo, hi] as 12 outward counter-clockwise triangles.
SurfaceMesh box_mesh(Vec3 lo, Vec3 hi) {
  SurfaceMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.push_back({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
  m.faces = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
             {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return m;
}

SurfaceMesh unit_cube() { return box_mesh({-0.5, -0.5, -0.5}, {0.5, 0.5, 0.5}); }

Camera small_camera(View view = View::Iso) {
  Camera c;
  c.view = view;
  c.width = 160;
  c.height = 120;
  c.supersample = 2;
  return c;
}

bool same_rgb(const uint8_t* p, Colour c) {
  auto b = [](float v) { return static_cast<int>(std::lround(v * 255.0f)); };
  return p[0] == b(c.r) && p[1] == b(c.g) && p[2] == b(c.b);
}

long count_colour(const Image& img, Colour c) {
  long n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += same_rgb(img.pixel(x, y), c);
  return n;
}

long count_different(const Image& a, const Image& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  long n = 0;
  for (size_t i = 0; i + 3 < a.rgba.size() && i + 3 < b.rgba.size(); i += 4)
    n += a.rgba[i] != b.rgba[i] || a.rgba[i + 1] != b.rgba[i + 1] || a.rgba[i + 2] != b.rgba[i + 2];
  return n;
}

// Mean pixel position of pixels of colour c (x, y), or (-1, -1) if none.
std::pair<double, double> centroid(const Image& img, Colour c) {
  double sx = 0, sy = 0;
  long n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (same_rgb(img.pixel(x, y), c)) sx += x, sy += y, ++n;
  return n ? std::make_pair(sx / n, sy / n) : std::make_pair(-1.0, -1.0);
}

Scene cube_with_muscle() {
  Scene s;
  s.add_mesh(unit_cube());
  // On the +z face, pulled slightly outward: visible from the side and iso views.
  s.add_line({-0.4, -0.3, 0.52}, {0.4, 0.3, 0.52}, palette::kMuscle, 6.0f);
  s.add_marker({-0.4, -0.3, 0.52});
  s.add_marker({0.4, 0.3, 0.52});
  return s;
}

const Colour kRed{1, 0, 0, 1}, kBlue{0, 0, 1, 1}, kGreen{0, 1, 0, 1};

TEST(Render, CubeIsNotBlank) {
  Renderer r;
  Scene s;
  s.add_mesh(unit_cube());
  const Image img = r.render(s, small_camera());
  ASSERT_EQ(img.width, 160);
  ASSERT_EQ(img.height, 120);
  ASSERT_EQ(img.rgba.size(), 160u * 120u * 4u);
  const long background = count_colour(img, s.background);
  // The framed cube covers a good part of the image, and not all of it.
  EXPECT_GT(160 * 120 - background, 160 * 120 / 5);
  EXPECT_GT(background, 160 * 120 / 10);
  // Faces facing different ways are shaded differently.
  EXPECT_NE(img.pixel(80, 30)[2], img.pixel(60, 80)[2]);
}

TEST(Render, EmptySceneIsBackground) {
  Renderer r;
  Scene s;
  s.background = {0.2f, 0.3f, 0.4f, 1};
  const Image img = r.render(s, small_camera());
  EXPECT_EQ(count_colour(img, s.background), 160 * 120);
}

TEST(Render, MusclePixelsPresent) {
  Renderer r;
  Scene with = cube_with_muscle();
  Scene without;
  without.add_mesh(unit_cube());
  for (View v : {View::Side, View::Iso}) {
    const long muscle = count_colour(r.render(with, small_camera(v)), palette::kMuscle);
    EXPECT_GT(muscle, 80) << "view " << static_cast<int>(v);
    EXPECT_EQ(count_colour(r.render(without, small_camera(v)), palette::kMuscle), 0);
  }
  // Seen from the other side the muscle is behind the cube: no full-strength muscle pixels.
  Camera back = small_camera(View::Orbit);
  back.azimuth_deg = 180;
  back.elevation_deg = 10;
  EXPECT_EQ(count_colour(r.render(with, back), palette::kMuscle), 0);
}

TEST(Render, HiddenMusclesShowFaintlyOrNot) {
  Renderer r;
  Scene s;
  s.add_mesh(unit_cube());
  s.add_line({-0.3, 0, 0}, {0.3, 0, 0}, kRed, 8.0f);  // inside the cube
  auto reddish = [](const Image& img) {
    long n = 0;
    for (size_t i = 0; i < img.rgba.size(); i += 4) n += img.rgba[i] > img.rgba[i + 2] + 20;
    return n;
  };
  const Camera cam = small_camera(View::Side);
  EXPECT_GT(reddish(r.render(s, cam)), 50);  // default hidden_opacity shows it through
  s.lines[0].hidden_opacity = 0;
  EXPECT_EQ(reddish(r.render(s, cam)), 0);
  s.meshes[0].colour.a = 0.4f;  // a translucent body shows it again
  EXPECT_GT(reddish(r.render(s, cam)), 50);
}

TEST(Render, ViewsDiffer) {
  Renderer r;
  Scene s;
  s.add_mesh(box_mesh({-0.4, 0, -0.1}, {0.4, 0.2, 0.1}));
  s.add_line({-0.4, 0.2, 0.1}, {0.4, 0.2, 0.1});
  std::vector<Image> images;
  for (View v : {View::Side, View::Top, View::Front, View::Iso})
    images.push_back(r.render(s, small_camera(v)));
  for (size_t i = 0; i < images.size(); ++i)
    for (size_t j = i + 1; j < images.size(); ++j)
      EXPECT_GT(count_different(images[i], images[j]), 160 * 120 / 20) << "views " << i << " and " << j;
  Camera ortho = small_camera(View::Iso);
  ortho.projection = Projection::Orthographic;
  EXPECT_GT(count_different(images[3], r.render(s, ortho)), 100);
}

TEST(Render, ViewConventions) {
  // Markers at +x (red), -x (blue) and +z (green) around a body at the origin.
  Scene s;
  s.add_mesh(box_mesh({-0.1, 0, -0.1}, {0.1, 0.2, 0.1}));
  s.add_marker({1, 0.1, 0}, kRed, 12);
  s.add_marker({-1, 0.1, 0}, kBlue, 12);
  s.add_marker({0, 0.1, 1}, kGreen, 12);
  for (Marker& m : s.markers) m.outline_px = 0;
  Renderer r;
  const Image side = r.render(s, small_camera(View::Side));
  EXPECT_GT(centroid(side, kRed).first, centroid(side, kBlue).first);  // x to the right
  const Image top = r.render(s, small_camera(View::Top));
  EXPECT_GT(centroid(top, kRed).first, centroid(top, kBlue).first);  // x to the right
  EXPECT_GT(centroid(top, kGreen).second, top.height / 2.0 + 10);    // +z down the image
  const Image front = r.render(s, small_camera(View::Front));
  EXPECT_LT(centroid(front, kGreen).first, front.width / 2.0 - 10);  // +z to the left
  // Up is up: a marker above the body appears above it in the side view.
  s.add_marker({0, 1, 0}, {1, 0, 1, 1}, 12);
  s.markers.back().outline_px = 0;
  const Image side2 = r.render(s, small_camera(View::Side));
  EXPECT_LT(centroid(side2, {1, 0, 1, 1}).second, centroid(side2, kRed).second);
}

TEST(Render, GroundGridAndShadow) {
  Scene s;
  s.add_mesh(unit_cube());
  s.ground = Ground{};
  s.ground->height = -0.5;
  s.ground->grid_spacing = 0.25;
  s.ground->grid_width_px = 3;
  Camera cam = small_camera(View::Top);
  cam.projection = Projection::Orthographic;
  Renderer r;
  const Image with_shadow = r.render(s, cam);
  EXPECT_GT(count_colour(with_shadow, s.ground->colour), 160 * 120 / 10);
  EXPECT_GT(count_colour(with_shadow, s.ground->grid_colour), 200);
  // The cube's shadow falls beside it (the light is not straight above).
  s.ground->shadows = false;
  const Image without = r.render(s, cam);
  EXPECT_GT(count_different(with_shadow, without), 300);
  // Side on, the ground lies below the cube: none of it in the top rows.
  const Image side = r.render(s, small_camera(View::Side));
  long ground_top = 0, ground_bottom = 0;
  for (int x = 0; x < side.width; ++x) {
    ground_top += same_rgb(side.pixel(x, 2), s.ground->colour);
    ground_bottom += same_rgb(side.pixel(x, side.height - 3), s.ground->colour);  // in front of it
  }
  EXPECT_EQ(ground_top, 0);
  EXPECT_GT(ground_bottom, side.width / 2);
}

TEST(Render, AutoFramingFollowsTheBodyExplicitFramingDoesNot) {
  Renderer r;
  Scene a = cube_with_muscle(), b = cube_with_muscle();
  for (Vec3& p : b.meshes[0].mesh.vertices) p.x += 2.0;
  for (Line& l : b.lines) l.a.x += 2.0, l.b.x += 2.0;
  for (Marker& m : b.markers) m.position.x += 2.0;
  Camera cam = small_camera(View::Side);
  cam.projection = Projection::Orthographic;
  EXPECT_LT(count_different(r.render(a, cam), r.render(b, cam)), 160 * 120 / 200);
  cam.framing = Box3{{-0.6, -0.6, -0.6}, {2.6, 0.6, 0.6}};
  EXPECT_GT(count_different(r.render(a, cam), r.render(b, cam)), 160 * 120 / 20);
}

TEST(Render, Deterministic) {
  Scene s = cube_with_muscle();
  s.ground = Ground{};
  s.ground->height = -0.5;
  s.add_polyline({{-0.5, 0.6, 0}, {0, 0.7, 0.1}, {0.5, 0.6, 0}});
  s.labels.push_back({4, 4, "t = 0.5 s"});
  const Camera cam = small_camera();
  Renderer r1;
  const Image first = r1.render(s, cam);
  Scene other;
  other.add_mesh(box_mesh({0, 0, 0}, {3, 1, 1}));
  other.meshes[0].colour.a = 0.5f;
  Camera big = cam;
  big.width = 300;
  r1.render(other, big);  // a different frame in between changes nothing
  EXPECT_EQ(first.rgba, r1.render(s, cam).rgba);
  Renderer r2;
  EXPECT_EQ(first.rgba, r2.render(s, cam).rgba);
}

TEST(Render, OneRendererPerThread) {
  const Scene s = cube_with_muscle();
  const Camera cam = small_camera();
  const Image expected = Renderer().render(s, cam);
  Image results[2];
  std::thread threads[2];
  for (int i = 0; i < 2; ++i)
    threads[i] = std::thread([&, i] {
      Renderer r;
      for (int k = 0; k < 3; ++k) results[i] = r.render(s, cam);
    });
  for (auto& t : threads) t.join();
  for (const Image& img : results) EXPECT_EQ(expected.rgba, img.rgba);
}

TEST(Render, MovedRenderer) {
  Renderer a;
  Renderer b(std::move(a));
  const Image img = b.render(cube_with_muscle(), small_camera());
  EXPECT_GT(count_colour(img, palette::kMuscle), 0);
  EXPECT_THROW(a.render(cube_with_muscle(), small_camera()), Error);  // NOLINT(bugprone-use-after-move)
  a = std::move(b);
  EXPECT_EQ(a.render(cube_with_muscle(), small_camera()).rgba, img.rgba);
}

TEST(Render, BadArgumentsThrow) {
  Renderer r;
  const Scene s = cube_with_muscle();
  auto with = [](auto change) {
    Camera c = small_camera();
    change(c);
    return c;
  };
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.width = 0; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.height = -5; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.width = 8193; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.height = 100000; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.supersample = 0; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.supersample = 5; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.margin = 0.5; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.fov_y_deg = 0; })), Error);
  EXPECT_THROW(r.render(s, with([](Camera& c) { c.framing = Box3{{1, 0, 0}, {0, 1, 1}}; })), Error);
  Scene nan = s;
  nan.meshes[0].mesh.vertices[3].y = std::nan("");
  EXPECT_THROW(r.render(nan, small_camera()), Error);
  Scene bad_face = s;
  bad_face.meshes[0].mesh.faces[2][1] = 8;
  try {
    r.render(bad_face, small_camera());
    ADD_FAILURE() << "no error for an out-of-range face index";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("face 2 uses vertex 8"), std::string::npos) << e.what();
  }
  // The renderer is still usable after an error.
  EXPECT_GT(count_colour(r.render(s, small_camera()), palette::kMuscle), 0);
}

TEST(Render, LargeImagesLowerTheSupersampling) {
  Renderer r;
  Camera c = small_camera();
  c.width = 5000;
  c.height = 40;
  c.supersample = 4;  // 20000 internal pixels would be too wide: drawn at 1x instead
  const Image img = r.render(cube_with_muscle(), c);
  EXPECT_EQ(img.width, 5000);
  EXPECT_EQ(img.height, 40);
  EXPECT_GT(count_colour(img, palette::kMuscle), 0);
}

std::string temp_dir() {
  std::string dir = testing::TempDir() + "softgait_render_" + std::to_string(getpid());
  if (mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) ADD_FAILURE() << "cannot create " << dir;
  return dir;
}

std::vector<std::string> list_dir(const std::string& dir) {
  std::vector<std::string> names;
  if (DIR* d = opendir(dir.c_str())) {
    while (dirent* e = readdir(d))
      if (e->d_name[0] != '.') names.push_back(e->d_name);
    closedir(d);
  }
  return names;
}

TEST(Png, WrittenAndReadBack) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/cube.png";
  Renderer r;
  Camera cam = small_camera();
  cam.width = 123;  // odd sizes survive the row flip and the encoder
  cam.height = 77;
  const Image img = r.render(cube_with_muscle(), cam);
  write_png(path, img);
  int w = 0, h = 0, n = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 4);
  ASSERT_NE(data, nullptr) << stbi_failure_reason();
  EXPECT_EQ(w, 123);
  EXPECT_EQ(h, 77);
  EXPECT_EQ(std::vector<uint8_t>(data, data + static_cast<size_t>(w) * h * 4), img.rgba);
  stbi_image_free(data);
  EXPECT_EQ(list_dir(dir), std::vector<std::string>{"cube.png"});  // no temporary left behind
  std::remove(path.c_str());
}

TEST(Png, FailuresNameThePath) {
  const std::string path = temp_dir() + "/no/such/dir/out.png";
  try {
    write_png(path, make_image(4, 4, kRed));
    ADD_FAILURE() << "no error writing into a missing directory";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  Image broken = make_image(4, 4, kRed);
  broken.rgba.pop_back();
  EXPECT_THROW(write_png(temp_dir() + "/broken.png", broken), Error);
  EXPECT_THROW(make_image(0, 4, kRed), Error);
}

TEST(Text, DrawnInsideItsMeasuredBox) {
  Image img = make_image(200, 60, {1, 1, 1, 1});
  const Image blank = img;
  int w = 0, h = 0;
  text_size("Density 2: 1536 tets", 2, &w, &h);
  EXPECT_GT(w, 100);
  EXPECT_EQ(h, 20);
  draw_text(img, 10, 20, "Density 2: 1536 tets", {0, 0, 0, 1}, 2);
  long inside = 0, outside = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const bool changed = img.pixel(x, y)[0] != 255;
      const bool in_box = x >= 10 && x < 10 + w && y >= 20 && y < 20 + h;
      (in_box ? inside : outside) += changed;
    }
  EXPECT_GT(inside, 150);
  EXPECT_EQ(outside, 0);
  // Clipped at the image border, and odd characters do not crash.
  draw_text(img, -5, 55, "edge\x01\x7f\xff", {0, 0, 0, 1}, 3);
  EXPECT_GT(count_different(img, blank), inside);
}

TEST(ContactSheet, SizeAndPanels) {
  const std::vector<Image> panels = {make_image(40, 30, kRed), make_image(40, 30, kGreen),
                                     make_image(20, 10, kBlue)};
  SheetStyle style;
  const Image sheet = contact_sheet(panels, {"coarse", "medium", "fine"}, 2, style);
  int text_h = 0;
  text_size("x", style.label_scale, nullptr, &text_h);
  const int label_h = text_h + style.gap / 2;
  EXPECT_EQ(sheet.width, 2 * 40 + 3 * style.gap);
  EXPECT_EQ(sheet.height, 2 * (30 + label_h) + 3 * style.gap);
  // Each panel is copied whole into its cell; the smaller one is centred.
  EXPECT_EQ(count_colour(sheet, kRed), 40 * 30);
  EXPECT_EQ(count_colour(sheet, kGreen), 40 * 30);
  EXPECT_EQ(count_colour(sheet, kBlue), 20 * 10);
  EXPECT_TRUE(same_rgb(sheet.pixel(style.gap, style.gap), kRed));
  EXPECT_TRUE(same_rgb(sheet.pixel(2 * style.gap + 40, style.gap), kGreen));
  const int row2 = 2 * style.gap + 30 + label_h;
  EXPECT_TRUE(same_rgb(sheet.pixel(style.gap + 10, row2 + 10), kBlue));
  EXPECT_TRUE(same_rgb(sheet.pixel(style.gap + 29, row2 + 19), kBlue));
  EXPECT_FALSE(same_rgb(sheet.pixel(style.gap + 9, row2 + 10), kBlue));
  // Labels are drawn in the strip under each panel.
  long label_pixels = 0;
  for (int y = style.gap + 30; y < style.gap + 30 + label_h; ++y)
    for (int x = style.gap; x < style.gap + 40; ++x) label_pixels += same_rgb(sheet.pixel(x, y), style.text);
  EXPECT_GT(label_pixels, 20);
  // A caption of two lines gets a strip of two lines, and its second line is drawn in it.
  const Image two = contact_sheet(panels, {"coarse\n91 vertices", "medium", "fine"}, 2, style);
  int one_line = 0, two_lines = 0;
  text_size("coarse", style.label_scale, nullptr, &one_line);
  text_size("coarse\n91 vertices", style.label_scale, nullptr, &two_lines);
  EXPECT_EQ(two.height, 2 * (30 + two_lines + style.gap / 2) + 3 * style.gap);
  long second_line = 0;
  for (int y = style.gap + 30 + style.gap / 2 + one_line; y < style.gap + 30 + style.gap / 2 + two_lines; ++y)
    for (int x = style.gap; x < style.gap + 40; ++x) second_line += same_rgb(two.pixel(x, y), style.text);
  EXPECT_GT(second_line, 10);
  // Without labels there is no strip; more columns than panels is one row.
  const Image bare = contact_sheet(panels, {}, 5, style);
  EXPECT_EQ(bare.width, 3 * 40 + 4 * style.gap);
  EXPECT_EQ(bare.height, 30 + 2 * style.gap);
}

TEST(ContactSheet, BadArgumentsThrow) {
  const std::vector<Image> panels = {make_image(8, 8, kRed), make_image(8, 8, kBlue)};
  EXPECT_THROW(contact_sheet({}, {}, 2), Error);
  EXPECT_THROW(contact_sheet(panels, {"only one"}, 2), Error);
  EXPECT_THROW(contact_sheet(panels, {}, 0), Error);
  std::vector<Image> broken = panels;
  broken[1].rgba.resize(3);
  EXPECT_THROW(contact_sheet(broken, {}, 2), Error);
}

TEST(Scene, BoundsAndHelpers) {
  Scene s;
  EXPECT_EQ(bounds(s).diagonal(), 0.0);
  s.add_mesh(unit_cube());
  s.add_polyline({{0, 0, 0}, {1, 2, 0}, {1, 2, 3}});
  EXPECT_EQ(s.lines.size(), 2u);
  s.add_marker({-2, 0, 0});
  const Box3 b = bounds(s);
  EXPECT_EQ(b.lo, (Vec3{-2, -0.5, -0.5}));
  EXPECT_EQ(b.hi, (Vec3{1, 2, 3}));
  const Colour half = mix(palette::kMuscle, palette::kMuscleActive, 0.5);
  EXPECT_FLOAT_EQ(half.r, 0.5f * (palette::kMuscle.r + palette::kMuscleActive.r));
  EXPECT_FLOAT_EQ(mix(kRed, kBlue, 7).b, 1.0f);
}

}  // namespace
}  // namespace softgait::render
