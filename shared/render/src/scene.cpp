// Scene building helpers and bounds.
#include "softgait/render/scene.h"

#include <algorithm>

namespace softgait::render {

Colour mix(Colour a, Colour b, double t) {
  const float s = static_cast<float>(std::clamp(t, 0.0, 1.0));
  return {a.r + (b.r - a.r) * s, a.g + (b.g - a.g) * s, a.b + (b.b - a.b) * s, a.a + (b.a - a.a) * s};
}

MeshItem& Scene::add_mesh(const SurfaceMesh& mesh, Colour colour, bool draw_edges) {
  MeshItem item;
  item.mesh = mesh;
  item.colour = colour;
  item.draw_edges = draw_edges;
  meshes.push_back(std::move(item));
  return meshes.back();
}

void Scene::add_line(Vec3 a, Vec3 b, Colour colour, float width_px) {
  Line line;
  line.a = a;
  line.b = b;
  line.colour = colour;
  line.width_px = width_px;
  lines.push_back(line);
}

void Scene::add_polyline(const std::vector<Vec3>& points, Colour colour, float width_px) {
  for (size_t i = 1; i < points.size(); ++i) add_line(points[i - 1], points[i], colour, width_px);
}

void Scene::add_marker(Vec3 position, Colour colour, float size_px) {
  Marker marker;
  marker.position = position;
  marker.colour = colour;
  marker.size_px = size_px;
  markers.push_back(marker);
}

Box3 bounds(const Scene& scene) {
  bool any = false;
  Box3 box;
  auto grow = [&](Vec3 p) {
    if (!any) {
      box.lo = box.hi = p;
      any = true;
      return;
    }
    for (int k = 0; k < 3; ++k) {
      box.lo[k] = std::min(box.lo[k], p[k]);
      box.hi[k] = std::max(box.hi[k], p[k]);
    }
  };
  // Only referenced vertices count, so a surface extracted with spare vertices frames tightly.
  for (const MeshItem& item : scene.meshes)
    for (const auto& face : item.mesh.faces)
      for (int v : face)
        if (v >= 0 && v < static_cast<int>(item.mesh.vertices.size())) grow(item.mesh.vertices[v]);
  for (const Line& line : scene.lines) {
    grow(line.a);
    grow(line.b);
  }
  for (const Marker& marker : scene.markers) grow(marker.position);
  return box;
}

}  // namespace softgait::render
