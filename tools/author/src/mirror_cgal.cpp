// The third translation unit that includes CGAL: the clip of a surface to one side of a plane.
#include <algorithm>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/clip.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Surface_mesh.h>

#include "softgait/author/mirror.h"
#include "softgait/error.h"

namespace softgait::author {

SurfaceMesh half_surface(const SurfaceMesh& surface, const Plane& plane) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
  Mesh mesh;
  std::vector<Mesh::Vertex_index> ids;
  for (const Vec3& p : surface.vertices) ids.push_back(mesh.add_vertex(Kernel::Point_3(p.x, p.y, p.z)));
  for (const auto& f : surface.faces)
    if (mesh.add_face(ids[f[0]], ids[f[1]], ids[f[2]]) == Mesh::null_face())
      throw Error("the surface is not an oriented 2-manifold");
  double below = 0, above = 0;
  for (const Vec3& p : surface.vertices) {
    below = std::min(below, plane.signed_distance(p));
    above = std::max(above, plane.signed_distance(p));
  }
  if (!(below < 0 && above > 0)) throw Error("the symmetry plane does not cut the body");
  const Kernel::Plane_3 cut(plane.normal.x, plane.normal.y, plane.normal.z, -plane.offset);
  namespace pmp = CGAL::Polygon_mesh_processing;
  if (!pmp::clip(mesh, cut, CGAL::parameters::clip_volume(true)) || !CGAL::is_closed(mesh))
    throw Error("the half of the surface beside the symmetry plane is not a closed 2-manifold");
  if (!pmp::triangulate_faces(mesh))
    throw Error("the cap of the half beside the symmetry plane could not be triangulated");
  mesh.collect_garbage();
  SurfaceMesh out;
  for (auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    out.vertices.push_back({p.x(), p.y(), p.z()});
  }
  for (auto f : mesh.faces()) {
    std::array<int, 3> tri{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(mesh.halfedge(f), mesh)) {
      if (k == 3) throw Error("a face of the clipped half is not a triangle");
      tri[k++] = static_cast<int>(v.idx());
    }
    if (k != 3) throw Error("a face of the clipped half is not a triangle");
    out.faces.push_back(tri);
  }
  return out;
}

}  // namespace softgait::author
