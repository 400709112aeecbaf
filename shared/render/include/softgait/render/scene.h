#pragma once
/// What to draw: triangle meshes, wide line segments, round markers, a ground plane and text.
/// Positions are in model coordinates (metres, +y up, x forward, z lateral).
#include <optional>
#include <string>
#include <vector>

#include "softgait/geometry.h"
#include "softgait/render/image.h"

namespace softgait::render {

/// The colours softgait's figures use, so previews and replays look alike.
namespace palette {
constexpr Colour kBackground{1.0f, 1.0f, 1.0f, 1.0f};
constexpr Colour kBody{0.58f, 0.70f, 0.86f, 1.0f};          ///< soft blue-grey surface
constexpr Colour kEdge{0.22f, 0.27f, 0.38f, 1.0f};          ///< mesh edges
constexpr Colour kMuscle{1.0f, 0.82f, 0.0f, 1.0f};          ///< muscles (bold yellow)
constexpr Colour kMuscleActive{0.90f, 0.12f, 0.10f, 1.0f};  ///< a firing muscle in replays
constexpr Colour kMarker{0.12f, 0.12f, 0.14f, 1.0f};        ///< muscle endpoints
constexpr Colour kTrail{0.10f, 0.40f, 0.85f, 1.0f};         ///< centre-of-mass trail
constexpr Colour kGround{0.90f, 0.90f, 0.88f, 1.0f};
constexpr Colour kGrid{0.72f, 0.72f, 0.70f, 1.0f};
}  // namespace palette

/// Linear blend a + (b - a) t of two colours, t clamped to [0, 1] (e.g. by muscle activation).
Colour mix(Colour a, Colour b, double t);

/// Flat: one normal per face (the faceted look of a mesh viewer). Smooth: area-weighted vertex
/// normals, interpolated across faces.
enum class Shading { Flat, Smooth };

/// A lit triangle mesh. colour.a < 1 draws it translucent (sorted back to front), which shows
/// muscles inside the body.
struct MeshItem {
  SurfaceMesh mesh;
  Colour colour = palette::kBody;
  Shading shading = Shading::Flat;
  bool draw_edges = true;  ///< overlay every edge, pushed back so lines stay crisp
  Colour edge_colour = palette::kEdge;
  float edge_width_px = 1.0f;
};

/// An unlit, opaque segment of constant screen width with round caps (muscles, trails, axes).
struct Line {
  Vec3 a{}, b{};
  Colour colour = palette::kMuscle;
  float width_px = 4.0f;
  /// Opacity of the parts hidden behind surfaces: 0 = fully depth-tested, 1 = always on top.
  float hidden_opacity = 0.35f;
};

/// A round, screen-facing dot with a thin outline (muscle endpoints, contact points).
struct Marker {
  Vec3 position{};
  Colour colour = palette::kMarker;
  float size_px = 9.0f;  ///< diameter
  Colour outline{1.0f, 1.0f, 1.0f, 1.0f};
  float outline_px = 1.5f;       ///< 0 for none
  float hidden_opacity = 0.35f;  ///< as for Line
};

/// A horizontal floor slab whose top is y = height, with grid lines, sized around the framed
/// region; opaque meshes cast a drop shadow (light from above) on it when `shadows` is set.
struct Ground {
  double height = 0.0;
  double grid_spacing = 0.0;  ///< metres between grid lines; 0 picks 1, 2 or 5 x 10^k
  Colour colour = palette::kGround;
  Colour grid_colour = palette::kGrid;
  float grid_width_px = 1.0f;
  bool shadows = true;
};

/// Text drawn over the finished image, top-left corner at pixel (x, y) (frame times, titles).
struct TextLabel {
  int x = 0, y = 0;
  std::string text;
  Colour colour{0.1f, 0.1f, 0.12f, 1.0f};
  int scale = 2;
};

/// Everything one image shows.
struct Scene {
  std::vector<MeshItem> meshes;
  std::vector<Line> lines;
  std::vector<Marker> markers;
  std::optional<Ground> ground;
  std::vector<TextLabel> labels;
  Colour background = palette::kBackground;

  /// Append a mesh with the given colour; returns it for further settings (the reference is valid
  /// until the next add_mesh).
  MeshItem& add_mesh(const SurfaceMesh& mesh, Colour colour = palette::kBody, bool draw_edges = true);
  /// Append one segment.
  void add_line(Vec3 a, Vec3 b, Colour colour = palette::kMuscle, float width_px = 4.0f);
  /// Append #P - 1 segments joining consecutive points (e.g. the centre-of-mass trail).
  void add_polyline(const std::vector<Vec3>& points, Colour colour = palette::kTrail, float width_px = 2.5f);
  /// Append one marker.
  void add_marker(Vec3 position, Colour colour = palette::kMarker, float size_px = 9.0f);
};

/// Bounding box of the scene's meshes, lines and markers (not the ground); all zero when empty.
Box3 bounds(const Scene& scene);

}  // namespace softgait::render
