#pragma once
/// Where the picture is taken from and how big it is.
#include <optional>

#include "softgait/geometry.h"

namespace softgait::render {

/// Named view directions. Side looks along -z at the xy plane (x to the right, y up); Front looks
/// along -x (z to the left); Top looks down -y (x to the right, +z down the image); Iso looks from
/// the front-left-above diagonal (azimuth 45, elevation 35.26); Orbit uses azimuth/elevation.
enum class View { Side, Top, Front, Iso, Orbit };

enum class Projection { Perspective, Orthographic };

/// A camera aimed at a framing box: the box (the scene's bounds, or `framing` when set, so that
/// every frame of a video keeps one camera; stretched to reach the ground's height when the scene
/// has a ground) fills the image up to `margin` on each side.
struct Camera {
  View view = View::Iso;
  /// For View::Orbit: the eye lies in direction (sin az cos el, sin el, cos az cos el) from the
  /// target, so az = 0, el = 0 is the side view and az = 90 the front view.
  double azimuth_deg = 45.0, elevation_deg = 25.0;
  Projection projection = Projection::Perspective;
  double fov_y_deg = 30.0;  ///< vertical field of view of a perspective camera
  /// Explicit region to frame instead of the scene's bounds; geometry outside it may be cut off.
  std::optional<Box3> framing;
  double margin = 0.06;           ///< fraction of the image kept free on each side, [0, 0.45]
  int width = 800, height = 600;  ///< output size in pixels, each in [1, 8192]
  /// Supersampling factor per axis (1..4): the image is drawn this many times larger and box-filtered
  /// down, which anti-aliases edges. Lowered automatically so the internal image stays <= 8192 a side.
  int supersample = 3;
};

}  // namespace softgait::render
