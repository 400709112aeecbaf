#pragma once
/// softgait::render: headless OpenGL rendering of scenes to images through OSMesa (no X server).
#include <memory>

#include "softgait/render/camera.h"
#include "softgait/render/image.h"
#include "softgait/render/scene.h"

namespace softgait::render {

/// Owns one off-screen GL context, created once and reused for every frame.
///
/// Thread safety: a Renderer may be used by one thread at a time (each render() makes its context
/// current on the calling thread). Separate Renderers may render concurrently on separate threads,
/// e.g. one per worker. The same scene and camera always give the same bytes.
class Renderer {
 public:
  /// Creates the context; throws Error if OSMesa cannot create one.
  Renderer();
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Draw `scene` seen by `camera` into a camera.width x camera.height image. Throws Error for a size
  /// outside [1, 8192], a bad camera setting, a non-finite position or an out-of-range face index.
  Image render(const Scene& scene, const Camera& camera);

 private:
  struct Impl;
  std::unique_ptr<Impl> m_impl;
};

}  // namespace softgait::render
