// The second translation unit that includes CGAL (its distance header is heavy, so apart from the
// mesher's): the Hausdorff distance between a density's surface and the source surface.
#include "softgait/author/shape.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Surface_mesh.h>

#include "distance_measure.h"
#include "softgait/error.h"

namespace softgait::author {
namespace {

using distance_measure::Kernel;
using distance_measure::kSampleSpacing;
using CgalSurface = CGAL::Surface_mesh<Kernel::Point_3>;

CgalSurface to_cgal(const SurfaceMesh& surface, const char* what) {
  CgalSurface out;
  std::vector<CgalSurface::Vertex_index> ids;
  ids.reserve(surface.vertices.size());
  for (const Vec3& p : surface.vertices) ids.push_back(out.add_vertex(Kernel::Point_3(p.x, p.y, p.z)));
  for (const auto& f : surface.faces) {
    for (int i : f)
      if (i < 0 || i >= static_cast<int>(ids.size()))
        throw Error("measure_shape", 0, std::string(what) + ": face vertex index out of range");
    if (out.add_face(ids[f[0]], ids[f[1]], ids[f[2]]) == CgalSurface::null_face())
      throw Error("measure_shape", 0, std::string(what) + ": not an oriented 2-manifold surface");
  }
  if (out.number_of_faces() == 0) throw Error("measure_shape", 0, std::string(what) + ": no faces");
  return out;
}

}  // namespace

DensityShape measure_shape(const SurfaceMesh& source, const SurfaceMesh& boundary) {
  const double diagonal = bounding_box(source.vertices).diagonal();
  const double source_volume = volume(source);
  if (!(diagonal > 0) || !(source_volume > 0))
    throw Error("measure_shape", 0, "the source surface has no extent or volume");
  const CgalSurface a = to_cgal(source, "source"), b = to_cgal(boundary, "boundary");
  namespace p = CGAL::parameters;
  // Grid sampling places the same points every time (random sampling would need a seed per call).
  const auto grid = p::use_grid_sampling(true).grid_spacing(kSampleSpacing * diagonal);
  namespace pmp = CGAL::Polygon_mesh_processing;
  const double d = std::max(pmp::approximate_Hausdorff_distance<CGAL::Sequential_tag>(a, b, grid, p::default_values()),
                            pmp::approximate_Hausdorff_distance<CGAL::Sequential_tag>(b, a, grid, p::default_values()));
  DensityShape shape;
  shape.volume_ratio = volume(boundary) / source_volume;
  shape.hausdorff_ratio = d / diagonal;
  return shape;
}

std::string shape_violation(const DensityShape& shape, const ShapeTolerance& tolerance) {
  std::string out;
  char text[160];
  if (!(std::abs(shape.volume_ratio - 1) <= tolerance.volume)) {
    std::snprintf(text, sizeof text, "volume ratio %.4f (expected 1 ± %g)", shape.volume_ratio, tolerance.volume);
    out = text;
  }
  if (!(shape.hausdorff_ratio <= tolerance.hausdorff)) {
    std::snprintf(text, sizeof text, "Hausdorff distance %.2f%% of the bounding-box diagonal (expected at most %g%%)",
                  100 * shape.hausdorff_ratio, 100 * tolerance.hausdorff);
    out += (out.empty() ? "" : ", ") + std::string(text);
  }
  return out;
}

}  // namespace softgait::author
