// The third translation unit that includes CGAL (its repair and wrap headers are heavy): the
// repairs of `--repair fix`, the alpha wrap of `--repair wrap`, and their measures.
#include "softgait/author/repair.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <set>
#include <vector>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/stitch_borders.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/alpha_wrap_3.h>

#include "distance_measure.h"
#include "import_parts.h"
#include "softgait/author/import.h"
#include "softgait/error.h"

namespace softgait::author {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using MeasureKernel = distance_measure::Kernel;
using Triangle = MeasureKernel::Triangle_3;
using CgalSurface = CGAL::Surface_mesh<Point>;
namespace pmp = CGAL::Polygon_mesh_processing;

// Samples of the distance measure: grid points on every triangle no farther apart than the
// measure's spacing (distance_measure.h), and its corners and centre.
using distance_measure::kSampleSpacing;

using import_detail::fmt_percent;

std::vector<Triangle> triangles_of(const SurfaceMesh& s) {
  std::vector<Triangle> out;
  out.reserve(s.faces.size());
  auto p = [&](int i) { return MeasureKernel::Point_3(s.vertices[i].x, s.vertices[i].y, s.vertices[i].z); };
  for (const auto& f : s.faces) out.emplace_back(p(f[0]), p(f[1]), p(f[2]));
  return out;
}

// The largest distance from a sample of `from` to the triangles of `to` (both may be soups).
double one_sided_distance(const std::vector<Triangle>& from, const std::vector<Triangle>& to, double spacing) {
  using Primitive = CGAL::AABB_triangle_primitive<MeasureKernel, std::vector<Triangle>::const_iterator>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<MeasureKernel, Primitive>>;
  Tree tree(to.begin(), to.end());
  tree.accelerate_distance_queries();
  double worst = 0;
  for (const Triangle& t : from) {
    const double longest = std::sqrt(std::max({CGAL::squared_distance(t[0], t[1]), CGAL::squared_distance(t[1], t[2]),
                                               CGAL::squared_distance(t[2], t[0])}));
    const int n = std::max(1, static_cast<int>(std::ceil(longest / spacing)));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const double a = double(i) / n, b = double(j) / n, c = 1.0 - a - b;
        const MeasureKernel::Point_3 q(a * t[0].x() + b * t[1].x() + c * t[2].x(), a * t[0].y() + b * t[1].y() + c * t[2].y(),
                      a * t[0].z() + b * t[1].z() + c * t[2].z());
        worst = std::max(worst, tree.squared_distance(q));
      }
    worst = std::max(worst, tree.squared_distance(CGAL::centroid(t)));
  }
  return std::sqrt(worst);
}

SurfaceMesh to_surface(CgalSurface& mesh) {
  mesh.collect_garbage();
  SurfaceMesh out;
  for (const auto v : mesh.vertices()) {
    const Point& p = mesh.point(v);
    out.vertices.push_back({p.x(), p.y(), p.z()});
  }
  for (const auto f : mesh.faces()) {
    std::array<int, 3> t{};
    int k = 0;
    for (const auto v : CGAL::vertices_around_face(mesh.halfedge(f), mesh)) {
      if (k < 3) t[k] = static_cast<int>(v.idx());
      ++k;
    }
    if (k != 3) throw Error("repair: a face with " + std::to_string(k) + " corners, expected triangles");
    out.faces.push_back(t);
  }
  return out;
}

// --repair fix: the soup repaired and oriented, made a mesh, its borders stitched, its holes filled.
SurfaceMesh fix(const SurfaceMesh& read, const RepairOptions& o, std::vector<std::string>& actions) {
  std::vector<Point> points;
  for (const Vec3& v : read.vertices) points.emplace_back(v.x, v.y, v.z);
  std::vector<std::vector<std::size_t>> polygons;
  for (const auto& f : read.faces) polygons.push_back({std::size_t(f[0]), std::size_t(f[1]), std::size_t(f[2])});
  const std::size_t points_read = points.size(), faces_read = polygons.size();
  pmp::repair_polygon_soup(points, polygons);
  if (polygons.size() != faces_read)
    actions.push_back("removed " + std::to_string(faces_read - polygons.size()) + " degenerate or duplicate faces");
  if (points.size() != points_read)
    actions.push_back("removed " + std::to_string(points_read - points.size()) + " unused or duplicate vertices");
  const std::size_t points_repaired = points.size();
  const std::vector<std::vector<std::size_t>> before_orienting = polygons;
  pmp::orient_polygon_soup(points, polygons);
  std::size_t turned = 0;
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    const auto& p = polygons[i];
    const auto& q = before_orienting[i];
    const bool same_turn = (p[0] == q[0] && p[1] == q[1]) || (p[0] == q[1] && p[1] == q[2]) || (p[0] == q[2] && p[1] == q[0]);
    turned += p.size() == 3 && q.size() == 3 && std::set<std::size_t>(p.begin(), p.end()) == std::set<std::size_t>(q.begin(), q.end()) && !same_turn;
  }
  const std::size_t oriented_faces = polygons.size();
  if (points.size() != points_repaired)
    actions.push_back("split " + std::to_string(points.size() - points_repaired) +
                      " non-manifold vertices (a copy for each fan of faces)");
  CgalSurface mesh;
  pmp::polygon_soup_to_polygon_mesh(points, polygons, mesh);
  if (const std::size_t stitched = pmp::stitch_borders(mesh); stitched > 0)
    actions.push_back("stitched " + std::to_string(stitched) + " pairs of coincident border edges");
  std::vector<CgalSurface::Halfedge_index> cycles;
  pmp::extract_boundary_cycles(mesh, std::back_inserter(cycles));
  int filled = 0, too_large = 0;
  std::size_t filled_edges = 0, largest_left = 0;
  double filled_length = 0;
  for (const auto h : cycles) {
    std::size_t edges = 0;
    double length = 0;
    for (const auto e : CGAL::halfedges_around_face(h, mesh)) {
      ++edges;
      length += std::sqrt(CGAL::squared_distance(mesh.point(mesh.source(e)), mesh.point(mesh.target(e))));
    }
    if (edges > static_cast<std::size_t>(o.max_hole_edges)) {
      ++too_large;
      largest_left = std::max(largest_left, edges);
      continue;
    }
    std::vector<CgalSurface::Face_index> patch;
    pmp::triangulate_hole(mesh, h, std::back_inserter(patch));
    ++filled;
    filled_edges += edges;
    filled_length += length;
  }
  if (filled > 0) {
    char b[160];
    std::snprintf(b, sizeof b, "filled %d holes (%zu boundary edges, %.4g m of boundary)", filled, filled_edges, filled_length);
    actions.push_back(b);
  }
  if (too_large > 0)
    actions.push_back("left " + std::to_string(too_large) + " holes larger than " + std::to_string(o.max_hole_edges) +
                      " boundary edges open (the largest has " + std::to_string(largest_left) +
                      "; --max-hole-edges, or --repair wrap)");
  if (CGAL::is_closed(mesh) && !pmp::is_outward_oriented(mesh)) {
    pmp::reverse_face_orientations(mesh);
    turned = oriented_faces - turned;  // the faces as read that end up turned
  }
  if (turned > 0) actions.push_back("turned " + std::to_string(turned) + " faces to agree with their neighbours and face outward");
  return to_surface(mesh);
}

// --repair wrap: CGAL's 3D alpha wrap of the read triangles.
SurfaceMesh wrap(const SurfaceMesh& read, const RepairOptions& o, double diagonal, std::vector<std::string>& actions) {
  std::vector<Point> points;
  for (const Vec3& v : read.vertices) points.emplace_back(v.x, v.y, v.z);
  std::vector<std::array<std::size_t, 3>> faces;
  for (const auto& f : read.faces) faces.push_back({std::size_t(f[0]), std::size_t(f[1]), std::size_t(f[2])});
  CgalSurface mesh;
  CGAL::alpha_wrap_3(points, faces, o.wrap_alpha * diagonal, o.wrap_offset * diagonal, mesh);
  char b[200];
  std::snprintf(b, sizeof b, "wrapped with alpha %.4g m (%s of the diagonal) and offset %.4g m (%s): %zu vertices, %zu faces",
                o.wrap_alpha * diagonal, fmt_percent(o.wrap_alpha).c_str(), o.wrap_offset * diagonal,
                fmt_percent(o.wrap_offset).c_str(), std::size_t(mesh.number_of_vertices()), std::size_t(mesh.number_of_faces()));
  actions.push_back(b);
  if (CGAL::is_closed(mesh) && !pmp::is_outward_oriented(mesh)) pmp::reverse_face_orientations(mesh);
  return to_surface(mesh);
}

// The wrap of an open surface whose openings are wider than alpha, or of a flat one, is a shell
// around both its sides, twice the offset thick: nothing inside to mesh (the mesher refines such a
// shell until its budget stops it, or CGAL crashes in it). Its mean thickness 2V/A (V enclosed,
// A its area: t for a shell of thickness t, 2r/3 for a ball of radius r) tells it apart.
constexpr double kShellOffsets = 3;
void refuse_shell(const SurfaceMesh& wrapped, const RepairOptions& o, double diagonal, const std::string& name) {
  double area = 0;
  for (const auto& f : wrapped.faces)
    area += 0.5 * norm(cross(wrapped.vertices[f[1]] - wrapped.vertices[f[0]], wrapped.vertices[f[2]] - wrapped.vertices[f[0]]));
  const double thickness = area > 0 ? 2 * volume(wrapped) / area : 0;
  if (thickness < kShellOffsets * o.wrap_offset * diagonal)
    throw Error(name, 0, "--repair wrap made a shell " + fmt_percent(thickness / diagonal) +
                             " of the diagonal thick on average (2 x volume / area; --wrap-offset is " +
                             fmt_percent(o.wrap_offset) + ") around an open or flat surface, with nothing inside to mesh "
                             "(expected a wrap that encloses the model; a --wrap-alpha wider than its openings closes them)");
}

// The volume the read surface encloses, when it is one closed, consistently oriented manifold
// surface (inward or outward); else NaN.
double enclosed_volume(const SurfaceMesh& read, const std::string& name) {
  try {
    import_detail::check_topology(read, name);
  } catch (const Error&) {
    return std::nan("");
  }
  return std::abs(import_detail::signed_volume(read));
}

}  // namespace

std::string to_string(RepairMode mode) {
  return mode == RepairMode::Fix ? "fix" : mode == RepairMode::Wrap ? "wrap" : "off";
}

bool repair_mode_named(const std::string& name, RepairMode* mode) {
  for (RepairMode m : {RepairMode::Off, RepairMode::Fix, RepairMode::Wrap})
    if (to_string(m) == name) {
      *mode = m;
      return true;
    }
  return false;
}

SurfaceMesh repair_surface(const SurfaceMesh& read, const RepairOptions& o, const std::string& name,
                           RepairReport* report) {
  RepairReport r;
  r.mode = to_string(o.mode);
  if (o.mode == RepairMode::Off) throw Error(name, 0, "repair_surface: --repair off repairs nothing");
  if (!(o.wrap_alpha > 0 && o.wrap_alpha <= 1) || !(o.wrap_offset > 0 && o.wrap_offset <= 1))
    throw Error("--wrap-alpha and --wrap-offset: expected fractions of the diagonal in (0, 1]");
  const double diagonal = bounding_box(read.vertices).diagonal();
  if (!(diagonal > 0)) throw Error(name, 0, "the model has no extent (expected a surface bounding a volume)");
  SurfaceMesh out = o.mode == RepairMode::Fix ? fix(read, o, r.actions) : wrap(read, o, diagonal, r.actions);
  std::string summary;
  for (const std::string& a : r.actions) summary += (summary.empty() ? "" : "; ") + a;
  try {
    check_surface(out, name);
  } catch (const Error& e) {
    std::string what = e.what();
    if (what.rfind(name + ": ", 0) == 0) what = what.substr(name.size() + 2);
    throw Error(name, 0, "after --repair " + r.mode + " (" + (summary.empty() ? "no change" : summary) + "): " + what +
                             (o.mode == RepairMode::Fix ? "; try --repair wrap"
                              : what.find("separate parts") != std::string::npos
                                  ? "; a --wrap-alpha wider than the gaps between them joins them"
                                  : ""));
  }
  if (o.mode == RepairMode::Wrap) refuse_shell(out, o, diagonal, name);
  const std::vector<Triangle> a = triangles_of(read), b = triangles_of(out);
  const double spacing = kSampleSpacing * diagonal;
  r.hausdorff_ratio = std::max(one_sided_distance(a, b, spacing), one_sided_distance(b, a, spacing)) / diagonal;
  r.volume_change = volume(out) / enclosed_volume(read, name) - 1.0;
  const double bound = o.max_deviation >= 0 ? o.max_deviation : o.mode == RepairMode::Fix ? 0.01 : 0.05;
  if (r.hausdorff_ratio > bound)
    throw Error(name, 0, "--repair " + r.mode + " moved the surface by " + fmt_percent(r.hausdorff_ratio) +
                             " of the bounding-box diagonal (two-sided Hausdorff distance), expected at most " +
                             fmt_percent(bound) + " (--max-repair-deviation)");
  if (report) *report = r;
  return out;
}

}  // namespace softgait::author
