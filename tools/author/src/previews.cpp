#include "softgait/author/previews.h"

#include <cmath>

#include "softgait/author/spec.h"
#include "softgait/error.h"
#include "softgait/render/renderer.h"

namespace softgait::author {

namespace {

render::View to_view(const std::string& view) {
  if (view == "side") return render::View::Side;
  if (view == "top") return render::View::Top;
  if (view == "front") return render::View::Front;
  if (view == "iso") return render::View::Iso;
  throw Error("unknown view \"" + view + "\", expected side, top, front or iso");
}

render::Scene density_scene(const Density& d) {
  render::Scene scene;
  scene.add_mesh(d.surface);
  for (const Muscle& m : d.muscles) {
    Vec3 a = d.tet.vertices[static_cast<size_t>(m.vertices[0])], b = d.tet.vertices[static_cast<size_t>(m.vertices[1])];
    scene.add_line(a, b, render::palette::kMuscle, 5.0f);
    scene.add_marker(a);
    scene.add_marker(b);
  }
  render::Ground ground;
  ground.height = bounding_box(d.tet.vertices).lo.y;
  scene.ground = ground;
  return scene;
}

render::Camera camera(const std::string& view, int width, int height) {
  render::Camera c;
  c.view = to_view(view);
  c.width = width;
  c.height = height;
  return c;
}

}  // namespace

void write_density_preview(const Density& density, const std::string& view, int width, int height,
                           const std::string& png_path) {
  render::Renderer renderer;
  render::write_png(png_path, renderer.render(density_scene(density), camera(view, width, height)));
}

void write_contact_sheet(const std::vector<Density>& densities, const std::string& view, int width, int height,
                         const std::string& png_path) {
  render::Renderer renderer;
  std::vector<render::Image> panels;
  std::vector<std::string> labels;
  // All panels share one framing so sizes compare across densities.
  Box3 frame;
  bool first = true;
  for (const Density& d : densities) {
    Box3 b = bounding_box(d.tet.vertices);
    if (first) frame = b;
    for (int i = 0; i < 3; ++i) {
      frame.lo[i] = std::min(frame.lo[i], b.lo[i]);
      frame.hi[i] = std::max(frame.hi[i], b.hi[i]);
    }
    first = false;
  }
  for (const Density& d : densities) {
    render::Camera c = camera(view, width, height);
    c.framing = frame;
    panels.push_back(renderer.render(density_scene(d), c));
    labels.push_back(d.name + "\n" + std::to_string(d.tet.vertices.size()) + " vertices, " +
                     std::to_string(d.tet.tets.size()) + " tets");
  }
  const int columns = densities.size() <= 3 ? static_cast<int>(densities.size()) : static_cast<int>(std::ceil(std::sqrt(densities.size())));
  render::write_png(png_path, render::contact_sheet(panels, labels, std::max(1, columns)));
}

}  // namespace softgait::author
