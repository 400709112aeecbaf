// The translation unit that includes CGAL's meshers (it dominates compile time; built with -g0):
// Mesh_3 tetrahedralization, tetrahedral remeshing of coarse densities, the size searches, and the
// self-intersection test used by import. (shape_cgal.cpp, the other CGAL file, measures shapes.)
#include "softgait/author/tetrahedralize.h"
#include "softgait/author/mirror.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/exceptions.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polyhedral_mesh_domain_with_features_3.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Mesh_3/Slivers_exuder.h>
#include <CGAL/make_mesh_3.h>
#include <CGAL/odt_optimize_mesh_3.h>
#include <CGAL/tetrahedral_remeshing.h>
#include <CGAL/Mesh_3/Sliver_perturber.h>
#include <CGAL/Mesh_3/sliver_criteria.h>

#include "import_parts.h"
#include "softgait/author/import.h"
#include "softgait/error.h"

namespace softgait::author {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using CgalSurface = CGAL::Surface_mesh<Point>;
using Domain = CGAL::Polyhedral_mesh_domain_with_features_3<Kernel, CgalSurface>;
using Triangulation = CGAL::Mesh_triangulation_3<Domain, CGAL::Default, CGAL::Sequential_tag>::type;
using Complex = CGAL::Mesh_complex_3_in_triangulation_3<Triangulation, Domain::Corner_index, Domain::Curve_index>;
using Criteria = CGAL::Mesh_criteria_3<Triangulation>;
using VertexHandle = Triangulation::Vertex_handle;
// The same triangulation data structure as a plain triangulation, which tetrahedral remeshing takes.
using RemeshTriangulation = CGAL::Triangulation_3<Triangulation::Geom_traits, Triangulation::Triangulation_data_structure>;

const char* const kWhere = "tetrahedralize";
constexpr double kPi = 3.14159265358979323846;
constexpr int kMoreInitialPoints = 60;
constexpr double kNotManifold = -1;  // the "angle" of a candidate whose boundary is not manifold
// Relative volume error below which a remeshed mesh counts as keeping the volume exactly (rounding).
constexpr double kExactVolume = 1e-9;
// Rounds of CGAL's tetrahedral remeshing (split, collapse, flip, smooth) per remeshed mesh; its default is 1.
constexpr int kRemeshIterations = 5;

// A refinement that reached its vertex budget (Mesher::refine): the search takes it as a sample
// of at least that many vertices, other errors end a mesher's search.
struct BudgetReached : Error {
  BudgetReached(const std::string& message, std::size_t vertices) : Error(message), vertices(vertices) {}
  std::size_t vertices;
};

using import_detail::fmt_percent;

// The first line of a CGAL failure's explanation (or its expression).
std::string cgal_reason(const CGAL::Failure_exception& e) {
  std::string text = e.message().empty() ? e.expression() : e.message();
  text = text.substr(0, text.find('\n'));
  return text.empty() ? "an assertion failed" : text;
}

// CGAL's halfedge surface of ours; throws if the faces do not form an oriented 2-manifold.
CgalSurface to_cgal(const SurfaceMesh& surface) {
  CgalSurface out;
  out.reserve(static_cast<CgalSurface::size_type>(surface.vertices.size()),
              static_cast<CgalSurface::size_type>(3 * surface.faces.size() / 2),
              static_cast<CgalSurface::size_type>(surface.faces.size()));
  std::vector<CgalSurface::Vertex_index> ids;
  ids.reserve(surface.vertices.size());
  for (const Vec3& p : surface.vertices) ids.push_back(out.add_vertex(Point(p.x, p.y, p.z)));
  const auto n = static_cast<long long>(ids.size());
  for (std::size_t f = 0; f < surface.faces.size(); ++f) {
    const auto& t = surface.faces[f];
    for (int i : t)
      if (i < 0 || i >= n)
        throw Error(kWhere, 0, "face " + std::to_string(f) + " has vertex index " + std::to_string(i) +
                                   " out of range (" + std::to_string(n) + " vertices)");
    if (out.add_face(ids[t[0]], ids[t[1]], ids[t[2]]) == CgalSurface::null_face())
      throw Error(kWhere, 0, "face " + std::to_string(f) +
                                 " cannot be added: the surface is not an oriented 2-manifold");
  }
  return out;
}

// Cheap guard in front of CGAL's mesher, which crashes on open surfaces.
void require_closed(const SurfaceMesh& surface) {
  std::map<std::pair<int, int>, int> directed;
  const auto n = static_cast<long long>(surface.vertices.size());
  for (const auto& t : surface.faces)
    for (int i = 0; i < 3; ++i) {
      const int a = t[i], b = t[(i + 1) % 3];
      if (a < 0 || a >= n || b < 0 || b >= n)
        throw Error(kWhere, 0, "vertex index out of range (expected a surface checked by check_surface)");
      if (++directed[{a, b}] > 1)
        throw Error(kWhere, 0, "edge (" + std::to_string(a) + ", " + std::to_string(b) +
                                   ") is used twice in the same direction (expected a closed, oriented surface)");
    }
  if (surface.faces.empty()) throw Error(kWhere, 0, "surface has no faces (expected a closed surface)");
  for (const auto& [edge, count] : directed)
    if (directed.count({edge.second, edge.first}) == 0)
      throw Error(kWhere, 0, "surface is not closed: edge (" + std::to_string(edge.first) + ", " +
                                 std::to_string(edge.second) + ") has one face (expected a closed surface)");
}

// Canonical tet mesh (canonical_tet_mesh) of the complex's cells, independent of CGAL's container
// order, so equal meshes give equal bytes. `cells` are the cells to take (Mesh_3's complex, or a
// remeshed triangulation's inner cells).
template <class Handle, class Cells>
TetMesh extract_cells(const Cells& in_complex) {
  std::map<Handle, int> index;
  TetMesh mesh;
  for (const auto& c : in_complex) {
    std::array<int, 4> t{};
    for (int i = 0; i < 4; ++i) {
      const auto [at, added] = index.emplace(c->vertex(i), static_cast<int>(mesh.vertices.size()));
      if (added) {
        const auto& p = c->vertex(i)->point().point();
        mesh.vertices.push_back(Vec3{p.x(), p.y(), p.z()});
      }
      t[i] = at->second;
    }
    mesh.tets.push_back(t);
  }
  return canonical_tet_mesh(mesh);
}

TetMesh extract(const Complex& c3t3) {
  std::vector<Triangulation::Cell_handle> cells;
  for (auto c = c3t3.cells_in_complex_begin(); c != c3t3.cells_in_complex_end(); ++c) cells.push_back(c);
  return extract_cells<VertexHandle>(cells);
}

// Smallest interior dihedral angle of tet (a, b, c, d), in degrees.
double tet_min_dihedral_deg(const std::array<Vec3, 4>& p) {
  static constexpr int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}, {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  double smallest = 180;
  for (const auto& e : kEdges) {
    const Vec3 axis = p[e[1]] - p[e[0]];
    const double len2 = dot(axis, axis);
    if (len2 <= 0) return 0;
    Vec3 u = p[e[2]] - p[e[0]], v = p[e[3]] - p[e[0]];
    u -= axis * (dot(u, axis) / len2);
    v -= axis * (dot(v, axis) / len2);
    const double nu = norm(u), nv = norm(v);
    if (nu <= 0 || nv <= 0) return 0;
    smallest = std::min(smallest, std::acos(std::clamp(dot(u, v) / (nu * nv), -1.0, 1.0)) * (180.0 / kPi));
  }
  return smallest;
}

using Face = std::array<int, 3>;

// Face of `tet` opposite its vertex `skip`, as sorted indices.
Face face_without(const std::array<int, 4>& tet, int skip) {
  Face f{};
  for (int i = 0, k = 0; i < 4; ++i)
    if (i != skip) f[k++] = tet[i];
  std::sort(f.begin(), f.end());
  return f;
}

// Whether the boundary faces `faces` (all containing vertex v) form one closed fan around v, i.e.
// the boundary is a 2-manifold at v and at each edge from v. No faces: v is not on the boundary.
bool single_fan(int v, const std::vector<Face>& faces) {
  if (faces.empty()) return true;
  std::map<int, std::vector<int>> link;
  for (const Face& f : faces) {
    int a = -1, b = -1;
    for (int x : f)
      if (x != v) (a < 0 ? a : b) = x;
    link[a].push_back(b);
    link[b].push_back(a);
  }
  for (const auto& [unused, next] : link)
    if (next.size() != 2) return false;
  const int start = link.begin()->first;
  int prev = -1, cur = start;
  std::size_t steps = 0;
  do {
    const auto& next = link[cur];
    const int to = next[0] != prev ? next[0] : next[1];
    prev = cur;
    cur = to;
    ++steps;
  } while (cur != start && steps <= link.size());
  return cur == start && steps == link.size();
}

// Boundary faces of `mesh` (faces of exactly one tet, sorted indices) and, per vertex, the
// boundary faces containing it; false if some face is shared by more than two tets.
bool boundary_faces(const TetMesh& mesh, std::vector<Face>& boundary, std::vector<std::vector<Face>>* per_vertex) {
  std::vector<Face> faces;
  faces.reserve(4 * mesh.tets.size());
  for (const auto& tet : mesh.tets)
    for (int skip = 0; skip < 4; ++skip) faces.push_back(face_without(tet, skip));
  std::sort(faces.begin(), faces.end());
  boundary.clear();
  if (per_vertex) per_vertex->assign(mesh.vertices.size(), {});
  bool ok = true;
  for (std::size_t i = 0; i < faces.size();) {
    std::size_t j = i;
    while (j < faces.size() && faces[j] == faces[i]) ++j;
    if (j - i > 2) ok = false;
    if (j - i == 1) {
      boundary.push_back(faces[i]);
      if (per_vertex)
        for (int v : faces[i]) (*per_vertex)[v].push_back(faces[i]);
    }
    i = j;
  }
  return ok;
}

// Whether the boundary of `mesh` is a closed 2-manifold (edge- and vertex-manifold) and every
// vertex belongs to a tet. Mesh_3 can return complexes of coarse curved models whose boundary
// has an edge in four faces: such a candidate must be rejected, not returned.
bool boundary_is_manifold(const TetMesh& mesh) {
  std::vector<Face> boundary;
  std::vector<std::vector<Face>> per_vertex;
  if (!boundary_faces(mesh, boundary, &per_vertex) || boundary.empty()) return false;
  std::vector<char> used(mesh.vertices.size(), 0);
  for (const auto& tet : mesh.tets)
    for (int v : tet) used[v] = 1;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
    if (!used[v] || !single_fan(static_cast<int>(v), per_vertex[v])) return false;
  // Connected (as check_surface requires): union-find over the boundary faces' vertices.
  std::vector<int> parent(mesh.vertices.size());
  for (std::size_t v = 0; v < parent.size(); ++v) parent[v] = static_cast<int>(v);
  const auto root = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (const Face& f : boundary) {
    parent[root(f[1])] = root(f[0]);
    parent[root(f[2])] = root(f[0]);
  }
  const int first = root(boundary.front()[0]);
  for (const Face& f : boundary)
    if (root(f[0]) != first) return false;
  return true;
}

// Remove boundary slivers: a tet below `min_angle` with one to three faces on the boundary is
// peeled off when the boundary stays a 2-manifold at each of its vertices (checked on the fan of
// boundary faces around it; a vertex left in no tet is dropped). Only bad tets are removed, so the
// smallest dihedral angle never decreases. Mesh_3 leaves such tets where all four vertices lie on
// the surface (flat patches, tightly curved parts) and perturb and exude cannot fix them, since
// surface vertices must stay on the surface; a tet with a vertex inside the body is kept (its
// removal would dent the surface down to that vertex), and so is one touching `keep_on` (a half
// mesh's cut, so that the halves still meet face to face). Returns the number of tets removed.
int peel_boundary_slivers(TetMesh& mesh, double min_angle, const std::optional<Plane>& keep_on) {
  int removed_total = 0;
  // Vertices of keep_on: tets touching them stay.
  const std::vector<char> on_cut = keep_on ? on_plane(mesh.vertices, *keep_on) : std::vector<char>(mesh.vertices.size(), 0);
  for (int pass = 0; pass < 64; ++pass) {
    std::vector<Face> boundary;
    std::vector<std::vector<Face>> per_vertex;
    if (!boundary_faces(mesh, boundary, &per_vertex)) break;
    std::sort(boundary.begin(), boundary.end());
    std::vector<int> tets_of(mesh.vertices.size(), 0);
    for (const auto& tet : mesh.tets)
      for (int v : tet) ++tets_of[v];
    std::vector<char> remove(mesh.tets.size(), 0), touched(mesh.vertices.size(), 0);
    int removed = 0;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
      const auto& tet = mesh.tets[t];
      // Tets sharing no vertex change disjoint fans, so each check sees the current boundary.
      if (touched[tet[0]] || touched[tet[1]] || touched[tet[2]] || touched[tet[3]]) continue;
      if (on_cut[tet[0]] || on_cut[tet[1]] || on_cut[tet[2]] || on_cut[tet[3]]) continue;
      const std::array<Vec3, 4> p{mesh.vertices[tet[0]], mesh.vertices[tet[1]], mesh.vertices[tet[2]], mesh.vertices[tet[3]]};
      if (tet_min_dihedral_deg(p) >= min_angle) continue;
      std::array<Face, 4> faces;
      std::array<bool, 4> on_boundary{};
      int count = 0;
      for (int skip = 0; skip < 4; ++skip) {
        faces[skip] = face_without(tet, skip);
        on_boundary[skip] = std::binary_search(boundary.begin(), boundary.end(), faces[skip]);
        count += on_boundary[skip];
      }
      if (count == 0 || count == 4) continue;  // interior, or a lone tet
      // A vertex inside the body would come to the boundary: a dent, not a peeled sliver.
      if (per_vertex[tet[0]].empty() || per_vertex[tet[1]].empty() || per_vertex[tet[2]].empty() ||
          per_vertex[tet[3]].empty())
        continue;
      bool ok = true;
      for (int v : tet) {
        // The fan at v after the removal: its boundary faces flip between boundary and inner.
        std::vector<Face> fan;
        for (const Face& f : per_vertex[v])
          if (std::find(faces.begin(), faces.end(), f) == faces.end()) fan.push_back(f);
        for (int k = 0; k < 4; ++k)
          if (!on_boundary[k] && std::find(faces[k].begin(), faces[k].end(), v) != faces[k].end()) fan.push_back(faces[k]);
        if (tets_of[v] == 1 ? !fan.empty() : (fan.empty() || !single_fan(v, fan))) {
          ok = false;
          break;
        }
      }
      if (!ok) continue;
      remove[t] = 1;
      ++removed;
      for (int v : tet) touched[v] = 1;
    }
    if (removed == 0) break;
    std::size_t out = 0;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t)
      if (!remove[t]) mesh.tets[out++] = mesh.tets[t];
    mesh.tets.resize(out);
    removed_total += removed;
  }
  // Drop vertices left in no tet; the order of the others (lexicographic) is kept.
  std::vector<int> renumber(mesh.vertices.size(), -1);
  for (const auto& tet : mesh.tets)
    for (int v : tet) renumber[v] = 0;
  int next = 0;
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
    if (renumber[v] == 0) {
      mesh.vertices[next] = mesh.vertices[v];
      renumber[v] = next++;
    }
  if (next != static_cast<int>(mesh.vertices.size())) {
    mesh.vertices.resize(next);
    for (auto& tet : mesh.tets)
      for (int& v : tet) v = renumber[v];
  }
  return removed_total;
}

// Vertices of the complex's cells; with `mirror`, of the complex and its mirror image across it
// (mirrored_tet_mesh): twice as many, less those on the plane.
int count_vertices(const Complex& c3t3, const std::optional<Plane>& mirror = std::nullopt) {
  std::set<VertexHandle> used;
  for (auto c = c3t3.cells_in_complex_begin(); c != c3t3.cells_in_complex_end(); ++c)
    for (int i = 0; i < 4; ++i) used.insert(c->vertex(i));
  if (!mirror) return static_cast<int>(used.size());
  std::vector<Vec3> points;
  for (const VertexHandle v : used) points.push_back({v->point().x(), v->point().y(), v->point().z()});
  const std::vector<char> shared = on_plane(points, *mirror);
  return 2 * static_cast<int>(points.size()) - static_cast<int>(std::count(shared.begin(), shared.end(), 1));
}

// Perturber visitor that stops the perturbation after a number of vertex moves.
struct PerturbBudget {
  struct Spent {};
  std::size_t* moves;
  std::size_t budget;
  void bound_reached(double) {}
  void end_of_perturbation_iteration(std::size_t) {
    if (++*moves >= budget) throw Spent{};
  }
};

// Exuder visitor that stops the exudation after a number of cell visits.
struct ExudeBudget {
  struct Spent {};
  std::size_t* pumps;
  std::size_t budget;
  void after_cell_pumped(std::size_t) {
    if (++*pumps >= budget) throw Spent{};
  }
};

// The domain of one surface (AABB tree and detected features), built once and meshed at any size.
class Mesher {
 public:
  Mesher(const SurfaceMesh& surface, const MeshQuality& quality)
      : m_quality(quality), m_domain(to_cgal(surface)) {
    if (quality.protect_features) m_domain.detect_features(quality.feature_angle_deg);
    const Box3 box = bounding_box(surface.vertices);
    m_diagonal = box.diagonal();
    m_volume = volume(surface) * copies();
  }

  // 2 where the meshes are a half's and its mirror image (quality.mirror_plane), else 1.
  double copies() const { return m_quality.mirror_plane ? 2.0 : 1.0; }
  // Vertices of the mesh finish() makes of `c3t3` (before peeling).
  int count(const Complex& c3t3) const { return count_vertices(c3t3, m_quality.mirror_plane); }

  double diagonal() const { return m_diagonal; }
  double enclosed_volume() const { return m_volume; }

  // Delaunay refinement only (no perturb / exude); deterministic for a given size and seed. With
  // max_vertices > 0, a refinement whose triangulation reaches that many vertices stops and throws
  // (a part thinner than the cells, such as the two-offset shell a wrap makes of an open surface,
  // is refined without end otherwise: the vertices, and the memory, grow until the machine's run out).
  void refine(double cell_size, Complex& c3t3, std::size_t max_vertices = 0) {
    if (!(cell_size > 0) || !std::isfinite(cell_size))
      throw Error(kWhere, 0, "cell size " + std::to_string(cell_size) + " (expected a positive length)");
    namespace p = CGAL::parameters;
    const Criteria criteria(p::edge_size = cell_size, p::facet_angle = m_quality.facet_angle_deg,
                            p::facet_size = cell_size,
                            p::facet_distance = m_quality.facet_distance_ratio * cell_size,
                            p::cell_radius_edge_ratio = m_quality.cell_radius_edge_ratio,
                            p::cell_size = cell_size);
    CGAL::Random rng(m_quality.seed);
    CGAL::get_default_random() = CGAL::Random(m_quality.seed);
    m_domain.set_random_generator(&rng);
    try {
      // CGAL's 20 initial surface points can miss thin parts at coarse sizes (a torus's tube) and
      // give an empty complex; then retry with more (each initial point stays a vertex, so more
      // by default would raise the fewest vertices reachable).
      for (const int initial_points : {-1, kMoreInitialPoints}) {
        CGAL::Mesh_error_code code = CGAL::CGAL_MESH_3_NO_ERROR;
        const auto options = p::mesh_3_options(p::number_of_initial_points = initial_points,
                                               p::maximal_number_of_vertices = max_vertices,
                                               p::pointer_to_error_code = &code);
        rng = CGAL::Random(m_quality.seed);
        const auto mesh = [&](const auto& features) {
          return m_quality.manifold ? CGAL::make_mesh_3<Complex>(m_domain, criteria, features, p::no_perturb(),
                                                                 p::no_exude(), options, p::manifold())
                                    : CGAL::make_mesh_3<Complex>(m_domain, criteria, features, p::no_perturb(),
                                                                 p::no_exude(), options);
        };
        c3t3 = m_quality.protect_features ? mesh(p::features()) : mesh(p::no_features());
        if (code == CGAL::CGAL_MESH_3_MAXIMAL_NUMBER_OF_VERTICES_REACHED)
          throw BudgetReached(std::string(kWhere) + ": at cell size " + fmt_percent(cell_size / m_diagonal) +
                                     " of the diagonal the refinement passed " + std::to_string(max_vertices) +
                                     " vertices and was stopped (expected a model without parts much thinner "
                                     "than the cells)", max_vertices);
        if (c3t3.number_of_cells_in_complex() > 0) break;
      }
    } catch (const CGAL::Failure_exception& e) {
      // An assertion of CGAL's refinement on a surface it cannot handle (a wrap's "point already
      // inserted on surface"): this mesher fails at this size, and the search goes on to the next.
      m_domain.set_random_generator(nullptr);
      throw Error(kWhere, 0, "CGAL's refinement failed at cell size " + fmt_percent(cell_size / m_diagonal) +
                                 " of the diagonal: " + cgal_reason(e));
    } catch (...) {
      m_domain.set_random_generator(nullptr);
      throw;
    }
    m_domain.set_random_generator(nullptr);
  }

  // Sliver removal: (with `smooth`) ODT smoothing, then perturbation and exudation towards the
  // sliver bound. Instead of a time limit (machine-dependent) the perturbation gets a budget of
  // moves per vertex: on coarse meshes of curved models it otherwise keeps trying for tens of seconds.
  void optimize(Complex& c3t3, bool smooth) {
    namespace p = CGAL::parameters;
    CGAL::get_default_random() = CGAL::Random(m_quality.seed);
    if (smooth && m_quality.odt_iterations > 0) {
      CGAL::odt_optimize_mesh_3(c3t3, m_domain, p::time_limit = 0,
                                p::max_iteration_number = static_cast<std::size_t>(m_quality.odt_iterations));
      CGAL::get_default_random() = CGAL::Random(m_quality.seed);
    }
    if (m_quality.perturb_moves_per_vertex > 0) {
      using Criterion = CGAL::Mesh_3::Min_dihedral_angle_criterion<Triangulation>;
      using Perturber = CGAL::Mesh_3::Sliver_perturber<Complex, Domain, Criterion, PerturbBudget>;
      const Criterion criterion(m_quality.sliver_bound_deg, c3t3.triangulation());
      Perturber perturber(c3t3, m_domain, criterion);
      // CGAL's default perturbations (perturb_mesh_3's default_perturbation_vector), owned by the
      // perturber. Leaving out the costly last one (Li_random) was tried: more slivers, more retries.
      perturber.add_perturbation(new CGAL::Mesh_3::Sq_radius_perturbation<Complex, Domain, Criterion>(40, 0.05));
      perturber.add_perturbation(new CGAL::Mesh_3::Volume_perturbation<Complex, Domain, Criterion>(40, 0.05));
      perturber.add_perturbation(new CGAL::Mesh_3::Dihedral_angle_perturbation<Complex, Domain, Criterion>(40, 0.05));
      perturber.add_perturbation(new CGAL::Mesh_3::Li_random_perturbation<Complex, Domain, Criterion>(100, 0.15));
      perturber.set_time_limit(0);
      std::size_t moves = 0;
      const std::size_t budget = static_cast<std::size_t>(m_quality.perturb_moves_per_vertex) *
                                 std::max<std::size_t>(1, c3t3.triangulation().number_of_vertices());
      try {
        perturber(PerturbBudget{&moves, budget});
      } catch (const PerturbBudget::Spent&) {
        // Thrown between two moves: the triangulation is valid; drop the perturber's cached sliver values.
        for (auto c = c3t3.cells_in_complex_begin(); c != c3t3.cells_in_complex_end(); ++c) c->reset_cache_validity();
      }
    }
    if (m_quality.exude_pumps_per_vertex > 0) {
      using Criterion = CGAL::Mesh_3::Min_dihedral_angle_criterion<Triangulation>;
      using Exuder = CGAL::Mesh_3::Slivers_exuder<Complex, Criterion, ExudeBudget>;
      const Criterion criterion(m_quality.sliver_bound_deg, c3t3.triangulation());
      Exuder exuder(c3t3, criterion);
      exuder.set_time_limit(0);
      std::size_t pumps = 0;
      const std::size_t budget = static_cast<std::size_t>(m_quality.exude_pumps_per_vertex) *
                                 std::max<std::size_t>(1, c3t3.triangulation().number_of_vertices());
      try {
        exuder(ExudeBudget{&pumps, budget});
      } catch (const ExudeBudget::Spent&) {
        // Thrown between two pumps: the weighted triangulation and the complex are consistent.
      }
    }
  }

  // The canonical mesh of the complex, boundary slivers peeled; `angle` gets its smallest
  // dihedral angle, or kNotManifold if its boundary is not a closed 2-manifold (checked by the callers).
  TetMesh finish(const Complex& c3t3, double* angle) const { return finish(extract(c3t3), angle); }

  TetMesh finish(TetMesh mesh, double* angle) const {
    if (mesh.tets.empty()) throw Error(kWhere, 0, "the mesher produced no tetrahedra (expected a surface bounding a volume)");
    if (m_quality.optimize) peel_boundary_slivers(mesh, m_quality.min_dihedral_deg, m_quality.mirror_plane);
    if (m_quality.mirror_plane) {
      std::string problem;  // the union is returned all the same, so that the search counts it
      mesh = mirrored_tet_mesh(mesh, *m_quality.mirror_plane, &problem);
      if (!problem.empty()) {
        *angle = kNotManifold;  // the halves do not meet in one closed surface
        return mesh;
      }
    }
    *angle = boundary_is_manifold(mesh) ? min_dihedral_angle_deg(mesh) : kNotManifold;
    return mesh;
  }

  // The mesh of `c3t3` (left as it is) coarsened by CGAL's tetrahedral remeshing towards edges of
  // `edge_length`. The remesher keeps the boundary's topology, moves vertices only within the
  // surface patches and along the sharp edges (the patches' borders) that Mesh_3 found, and never
  // moves corners, so a piecewise-flat model keeps its exact shape with few vertices. Deterministic
  // (no random choices, no time limit). `angle` as for finish.
  TetMesh remesh(const Complex& c3t3, double edge_length, double* angle) const {
    if (!(edge_length > 0) || !std::isfinite(edge_length))
      throw Error(kWhere, 0, "remeshing edge length " + std::to_string(edge_length) + " (expected a positive length)");
    RemeshTriangulation tr = CGAL::convert_to_triangulation_3(Complex(c3t3));
    CGAL::tetrahedral_isotropic_remeshing(tr, edge_length,
                                          CGAL::parameters::number_of_iterations(kRemeshIterations));
    std::vector<RemeshTriangulation::Cell_handle> cells;
    for (const auto c : tr.finite_cell_handles())
      if (c->subdomain_index() != Triangulation::Cell::Subdomain_index()) cells.push_back(c);
    return finish(extract_cells<RemeshTriangulation::Vertex_handle>(cells), angle);
  }

  void require_quality(double angle) const {
    if (angle == kNotManifold)
      throw Error(kWhere, 0, "the boundary of the tet mesh is not a closed 2-manifold (expected one; try a slightly "
                             "different size)");
    if (m_quality.optimize && angle < m_quality.min_dihedral_deg)
      throw Error(kWhere, 0, "minimum dihedral angle " + std::to_string(angle) + " degrees (expected at least " +
                                 std::to_string(m_quality.min_dihedral_deg) + "; try a slightly different size)");
  }

  const MeshQuality& quality() const { return m_quality; }
  // The seed of CGAL's random generators for the next refine / optimize.
  void set_seed(unsigned seed) { m_quality.seed = seed; }

 private:
  MeshQuality m_quality;
  Domain m_domain;
  double m_diagonal = 0, m_volume = 0;
};

struct Sample {
  double size;
  int vertices;
};

double deviation(int vertices, int target) { return std::abs(static_cast<double>(vertices) / target - 1.0); }

// Next cell size to try for `target` from the samples so far (all of the same surface and
// quality): interpolation in log-log between the tightest bracketing pair, else extrapolation
// with the local exponent of the nearest two samples. Returns 0 when the search is exhausted.
// The sample whose vertex count is nearest `target` (the first of equals; {0, 0} when none).
Sample closest_sample(const std::vector<Sample>& samples, int target) {
  Sample best{0, 0};
  for (const Sample& s : samples)
    if (best.vertices == 0 || deviation(s.vertices, target) < deviation(best.vertices, target)) best = s;
  return best;
}

double next_size(const std::vector<Sample>& samples, int target, double first_guess, double* exponent) {
  if (samples.empty()) return first_guess;
  const double lt = std::log(static_cast<double>(target));
  const Sample* fine = nullptr;    // too many vertices: size too small
  const Sample* coarse = nullptr;  // too few vertices: size too large
  for (const Sample& s : samples) {
    if (s.vertices > target && (!fine || s.size > fine->size)) fine = &s;
    if (s.vertices < target && (!coarse || s.size < coarse->size)) coarse = &s;
  }
  if (fine && coarse && fine->size < coarse->size) {
    const double la = std::log(fine->size), lb = std::log(coarse->size);
    if (lb - la < 1e-4) return 0;  // a jump in the count: nothing closer to find
    if (coarse->vertices < 4) return std::exp((la + lb) / 2);  // an empty mesh: bisect
    const double na = std::log(static_cast<double>(fine->vertices)), nb = std::log(static_cast<double>(coarse->vertices));
    double u = (na - lt) / (na - nb);
    u = std::clamp(u, 0.15, 0.85);  // safeguarded regula falsi: always shrink the bracket
    *exponent = (na - nb) / (lb - la);
    return std::exp(la + u * (lb - la));
  }
  // Not bracketed (or the count is not monotone in size): extrapolate from the nearest samples
  // that are meshes at all (a size too coarse to resolve the model gives an empty complex).
  std::vector<Sample> near;
  for (const Sample& s : samples)
    if (s.vertices >= 4) near.push_back(s);
  if (near.empty()) {
    const double smallest = std::min_element(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) {
                              return a.size < b.size;
                            })->size;
    return smallest / 4;
  }
  std::sort(near.begin(), near.end(), [&](const Sample& a, const Sample& b) {
    return std::abs(std::log(static_cast<double>(a.vertices)) - lt) <
           std::abs(std::log(static_cast<double>(b.vertices)) - lt);
  });
  double fitted = 0;
  if (near.size() >= 2 && near[0].size != near[1].size)
    fitted = std::log(static_cast<double>(near[0].vertices) / near[1].vertices) / std::log(near[1].size / near[0].size);
  const bool fit_ok = fitted > 0.3 && fitted < 4.0;
  const bool guess_tried = std::any_of(samples.begin(), samples.end(), [&](const Sample& s) { return s.size == first_guess; });
  const bool guess_allowed = (!fine || first_guess > fine->size) && (!coarse || first_guess < coarse->size);
  if (!fit_ok && !guess_tried && guess_allowed) return first_guess;  // nothing to extrapolate from yet
  // Near the floor set by protected features the count is flat in size: small p, big steps.
  const double p = fit_ok ? fitted : (near.size() >= 2 && fitted <= 0.3 && fitted >= 0 ? 1.0 : 3.0);
  *exponent = p;
  double factor = std::pow(static_cast<double>(near[0].vertices) / target, 1.0 / p);
  factor = std::clamp(factor, 0.25, 4.0);
  double size = near[0].size * factor;
  // Never step outside the bracket side we already know to be wrong.
  if (fine && size <= fine->size) size = fine->size * 1.3;
  if (coarse && size >= coarse->size) size = coarse->size / 1.3;
  return size;
}

// A retry of the optimization at a size `nudge` times the one found, with or without ODT
// smoothing first, with CGAL's generators seeded `seed_offset` above the base seed (the seed
// moves the initial surface points, which only a mesher without protected features uses).
struct Retry {
  double nudge;
  bool smooth;
  unsigned seed_offset;
};

// With protected features, the complexes of nearby sizes differ little: where the protecting balls
// of an organic model's small "sharp" edges (tusk tips, toes) leave a sliver, every nearby size keeps
// it (measured: CGAL's elephant at 3000 vertices, 2.4 degrees at 0.965..1.035 times the size and
// seeds 0..9). So only ODT and one nudge, then the search moves on to the mesher without features.
// The manifold mesher, the last resort, gets as few.
const std::vector<Retry> kShortRetries = {{1, true, 0}, {1.01, false, 0}, {1.01, true, 0}};
// Without features the seed matters (coarse complexes of thin parts are often pinched, and another
// size or seed is not); each ODT retry follows the plain one of its size and seed.
const std::vector<Retry> kPlainRetries = {
    {1, true, 0},      {1.01, false, 0}, {1.01, true, 0},  {0.99, false, 0}, {0.99, true, 0},
    {1, false, 1},     {1, true, 1},     {1, false, 2},    {1, true, 2},     {1.02, false, 3},
    {1.02, true, 3},   {0.98, false, 4}, {0.98, true, 4},  {1, false, 5},    {1, true, 5},
    {1.035, false, 6}, {1.035, true, 6}, {0.965, false, 7}, {0.965, true, 7}, {1, false, 8},
    {1, true, 8},      {1, false, 9},    {1, true, 9}};
// Retries of one search stop once the vertices of the optimized retries would exceed this: every
// retry at coarse densities (cheap), four at 10000 vertices. Counted, not timed: deterministic.
constexpr long long kRetryVertexBudget = 40000;

// The vertices at which a search's refinements stop (TargetOptions): counted, not timed.
std::size_t refine_budget(int target, const TargetOptions& options) {
  return std::max(options.min_refine_vertices,
                  options.refine_vertices_per_target * static_cast<std::size_t>(std::max(target, 1)));
}

// The message of an error of this file without its "tetrahedralize: " prefix.
std::string reason(const Error& e) {
  const std::string what = e.what(), prefix = std::string(kWhere) + ": ";
  return what.compare(0, prefix.size(), prefix) == 0 ? what.substr(prefix.size()) : what;
}

// One search for a target on one mesher, sharing `samples` (of that mesher) between densities.
TetMesh search_on(Mesher& mesher, int target, const TargetOptions& options, const std::vector<Retry>& retries,
                  std::vector<Sample>& samples, int& runs, double& exponent, double& size_found,
                  unsigned& seed_found) {
  // First guess: ~1 vertex per cell_size^3 of volume (Mesh_3 with radius-edge ratio 3).
  const double guess = options.initial_cell_size > 0
                           ? options.initial_cell_size
                           : std::min(mesher.diagonal() / 2, std::cbrt(mesher.enclosed_volume() / target));
  Complex best;
  Sample best_sample = closest_sample(samples, target);
  bool have_best_complex = false;
  std::string stopped;  // the first refinement stopped by its budget, if any
  while (runs < options.max_runs) {
    double size;
    if (best_sample.vertices != 0 && deviation(best_sample.vertices, target) <= options.aim) {
      if (have_best_complex) break;
      size = best_sample.size;  // found by an earlier search: rebuild its complex
    } else {
      size = next_size(samples, target, guess, &exponent);
      if (size <= 0) break;
      size = std::min(size, 2 * mesher.diagonal());
      if (std::any_of(samples.begin(), samples.end(), [&](const Sample& s) { return s.size == size; })) break;
    }
    Complex c3t3;
    ++runs;
    Sample s{size, 0};
    bool reached_budget = false;
    try {
      mesher.refine(size, c3t3, refine_budget(target, options));
      s.vertices = mesher.count(c3t3);
    } catch (const BudgetReached& e) {
      // At least this many: a sample that sends the search to coarser sizes, not a candidate.
      if (stopped.empty()) stopped = e.what();
      s.vertices = static_cast<int>(std::min<std::size_t>(e.vertices, std::numeric_limits<int>::max()));
      reached_budget = true;
    }
    if (std::none_of(samples.begin(), samples.end(), [&](const Sample& o) { return o.size == s.size; }))
      samples.push_back(s);
    if (reached_budget) continue;
    if (!have_best_complex || deviation(s.vertices, target) <= deviation(best_sample.vertices, target)) {
      best_sample = s;
      best.swap(c3t3);
      have_best_complex = true;
    }
  }
  if (!have_best_complex && !stopped.empty()) throw Error(stopped);
  if (!have_best_complex || deviation(best_sample.vertices, target) > options.tolerance)
    throw Error(kWhere, 0, "no cell size gives " + std::to_string(target) + " vertices within " +
                               std::to_string(static_cast<int>(std::lround(options.tolerance * 100))) +
                               "% (closest: " + std::to_string(best_sample.vertices) + " vertices at cell size " +
                               std::to_string(best_sample.size) + " after " + std::to_string(runs) + " runs" +
                               (stopped.empty() ? "" : "; " + reason(Error(stopped))) + ")");
  if (mesher.quality().optimize) mesher.optimize(best, false);
  double angle = 0;
  TetMesh mesh = mesher.finish(best, &angle);
  const unsigned base_seed = mesher.quality().seed;
  size_found = best_sample.size;
  seed_found = base_seed;
  // Perturb and exude cannot remove every sliver, and coarse complexes of curved models can have a
  // non-manifold boundary. ODT smoothing removes most slivers of curved models, and the complex
  // of a size a percent away or of another seed (other initial points) differs, so try
  // (deterministically) `retries` before giving up. Each ODT retry follows the plain one of its
  // size and seed, so tetrahedralize(size, seed) repeats the same steps and gives the same mesh.
  long long retried_vertices = 0;
  for (const Retry& retry : retries) {
    const bool bad = angle == kNotManifold || (mesher.quality().optimize && angle < mesher.quality().min_dihedral_deg);
    if (!bad) break;
    if (retry.smooth && (!mesher.quality().optimize || mesher.quality().odt_iterations <= 0)) continue;
    const double size = best_sample.size * retry.nudge;
    if (retried_vertices + best_sample.vertices > kRetryVertexBudget) break;
    mesher.set_seed(base_seed + retry.seed_offset);
    Complex c3t3;
    ++runs;
    try {
      mesher.refine(size, c3t3, refine_budget(target, options));
    } catch (const BudgetReached&) {
      continue;  // far above the target: not a candidate
    }
    const int count = mesher.count(c3t3);
    if (deviation(count, target) > options.tolerance) continue;
    retried_vertices += count;
    if (mesher.quality().optimize) mesher.optimize(c3t3, retry.smooth);
    double nudged_angle = 0;
    TetMesh nudged = mesher.finish(c3t3, &nudged_angle);
    if (nudged_angle > angle && deviation(static_cast<int>(nudged.vertices.size()), target) <= options.tolerance) {
      angle = nudged_angle;
      mesh = std::move(nudged);
      size_found = size;
      seed_found = base_seed + retry.seed_offset;
    }
  }
  mesher.set_seed(base_seed);
  mesher.require_quality(angle);
  return mesh;
}

// The search of search_on for the remeshing mesher: over the edge length given to Mesher::remesh of
// `base` (the protected complex at the coarsest size), on the final meshes' vertex counts, then a
// few nudged lengths if the closest misses the dihedral bound or a manifold boundary.
TetMesh search_remeshed(const Mesher& mesher, const Complex& base, int target, const TargetOptions& options,
                        std::vector<Sample>& samples, int& runs, double& exponent, double& length_found) {
  // ~1 vertex per (edge_length / 2)^3 of volume: measured on the shipped robot at 100 vertices.
  const double guess = 2 * std::cbrt(mesher.enclosed_volume() / target);
  Sample best_sample = closest_sample(samples, target);
  TetMesh best;
  double best_angle = kNotManifold;
  bool have_best = false;
  while (runs < options.max_runs) {
    double length;
    if (best_sample.vertices != 0 && deviation(best_sample.vertices, target) <= options.aim) {
      if (have_best) break;
      length = best_sample.size;  // found by an earlier search: remesh it again
    } else {
      length = next_size(samples, target, guess, &exponent);
      if (length <= 0) break;
      length = std::min(length, mesher.diagonal());
      if (std::any_of(samples.begin(), samples.end(), [&](const Sample& s) { return s.size == length; })) break;
    }
    double angle = 0;
    TetMesh mesh = mesher.remesh(base, length, &angle);
    ++runs;
    const Sample s{length, static_cast<int>(mesh.vertices.size())};
    if (std::none_of(samples.begin(), samples.end(), [&](const Sample& o) { return o.size == s.size; }))
      samples.push_back(s);
    if (!have_best || deviation(s.vertices, target) <= deviation(best_sample.vertices, target)) {
      best_sample = s;
      best = std::move(mesh);
      best_angle = angle;
      have_best = true;
    }
  }
  if (!have_best || deviation(best_sample.vertices, target) > options.tolerance)
    throw Error(kWhere, 0, "no edge length gives " + std::to_string(target) + " vertices within " +
                               std::to_string(static_cast<int>(std::lround(options.tolerance * 100))) +
                               "% (closest: " + std::to_string(best_sample.vertices) + " vertices at edge length " +
                               std::to_string(best_sample.size) + " after " + std::to_string(runs) + " runs)");
  length_found = best_sample.size;
  const MeshQuality& q = mesher.quality();
  for (const double nudge : {1.01, 0.99, 1.02, 0.98, 1.035, 0.965, 1.05, 0.95, 1.07, 0.93}) {
    if (best_angle != kNotManifold && (!q.optimize || best_angle >= q.min_dihedral_deg)) break;
    double angle = 0;
    TetMesh mesh = mesher.remesh(base, best_sample.size * nudge, &angle);
    ++runs;
    if (angle > best_angle && deviation(static_cast<int>(mesh.vertices.size()), target) <= options.tolerance) {
      best = std::move(mesh);
      best_angle = angle;
      length_found = best_sample.size * nudge;
    }
  }
  mesher.require_quality(best_angle);
  return best;
}

// The meshers of one surface (with and, made when first needed, without feature protection) and
// everything learnt about them, shared by the searches for several densities.
class Searcher {
 public:
  Searcher(const SurfaceMesh& surface, const MeshQuality& quality)
      : m_surface(surface), m_quality(quality), m_first(surface, quality) {}

  TetMesh run(int target, const TargetOptions& options, TargetReport* report) {
    const auto start = std::chrono::steady_clock::now();
    if (target < 4) throw Error(kWhere, 0, "target of " + std::to_string(target) + " vertices (expected at least 4)");
    int runs = 0;
    Mesher* mesher = &m_first;
    std::string failures;  // each mesher's reason, for the error when none passes
    if (m_quality.protect_features) {
      probe_floor(target, options, runs);
      failures = m_floor_failure;
      if (m_floor > target * (1 + options.tolerance)) mesher = &plain();
    }
    double exponent = 3, size = 0;
    unsigned seed = m_quality.seed;
    TetMesh mesh;
    // Meshers in order until one gives a mesh that passes: with protected features (if the target
    // allows them), without them (an organic model's "sharp" edges are tessellation artefacts whose
    // protecting balls keep slivers, and its volume needs no exact creases), then without them
    // asking Mesh_3 for a manifold boundary (where thin parts are about one cell thick, every
    // complex near the size can have a pinched boundary). A bounded number of refinements each.
    const auto attempt = [&](Mesher& m, std::vector<Sample>& s, const std::vector<Retry>& retries, const char* what) {
      int attempt_runs = 0;  // a search budget of its own
      try {
        mesh = search_on(m, target, options, retries, s, attempt_runs, exponent, size, seed);
        mesher = &m;
        runs += attempt_runs;
        return true;
      } catch (const Error& e) {
        runs += attempt_runs;
        failures += std::string(failures.empty() ? "" : "; ") + what + ": " + reason(e);
        return false;
      }
    };
    bool done = false;
    double remesh_length = 0;
    // A remeshed mesh that does not keep the volume exactly, held back to compare with the others.
    struct Held {
      TetMesh mesh;
      double exponent = 3, length = 0, volume_error = 0;
    };
    std::optional<Held> held;
    const auto volume_error = [&](const TetMesh& m) { return std::abs(volume(m) / m_first.enclosed_volume() - 1); };
    if (mesher != &m_first && m_floor_exact) {
      // The protected features need more vertices than the target allows: coarsen the protected
      // mesh of the coarsest size by remeshing, which keeps the sharp edges and flat patches with
      // fewer vertices. Only where that mesh keeps the volume exactly (a piecewise-flat model): on
      // curved parts the collapses cut chords and stall (CGAL's elephant: ~725 vertices for a
      // target of 100, with slivers), at the cost of another search. Should the remeshed mesh
      // still not keep the volume exactly, the meshers without features run too and the mesh
      // closer to the surface's volume is kept.
      int remesh_runs = 0;
      try {
        double length = 0;
        TetMesh remeshed = search_remeshed(m_first, m_floor_complex, target, options, m_remesh_samples, remesh_runs,
                                           exponent, length);
        if (volume_error(remeshed) <= kExactVolume) {
          mesh = std::move(remeshed);
          size = m_first.diagonal();
          remesh_length = length;
          mesher = &m_first;
          done = true;
        } else {
          const double error = volume_error(remeshed);
          held = Held{std::move(remeshed), exponent, length, error};
        }
      } catch (const Error& e) {
        failures += std::string(failures.empty() ? "" : "; ") + "remeshed: " + reason(e);
      }
      runs += remesh_runs;
    }
    if (!done && mesher == &m_first) {
      int first_runs = 0;
      try {
        mesh = search_on(m_first, target, options, m_quality.protect_features ? kShortRetries : kPlainRetries,
                         m_first_samples, first_runs, exponent, size, seed);
        done = true;
      } catch (const Error& e) {
        failures += std::string(failures.empty() ? "" : "; ") + (m_quality.protect_features ? "with features: " : "") +
                    reason(e);
      }
      runs += first_runs;
    }
    if (!done && m_quality.protect_features) done = attempt(plain(), m_plain_samples, kPlainRetries, "without features");
    if (!done && !m_quality.manifold) {
      if (!m_plain_manifold) {
        MeshQuality manifold = plain().quality();
        manifold.manifold = true;
        m_plain_manifold = std::make_unique<Mesher>(m_surface, manifold);
      }
      done = attempt(*m_plain_manifold, m_plain_manifold_samples, kShortRetries, "manifold");
    }
    if (held && (!done || volume_error(mesh) > held->volume_error)) {
      mesh = std::move(held->mesh);
      size = m_first.diagonal();
      seed = m_quality.seed;
      exponent = held->exponent;
      remesh_length = held->length;
      mesher = &m_first;
      done = true;
    }
    if (!done) throw Error(kWhere, 0, "no mesh passes after " + std::to_string(runs) + " refinements (" + failures + ")");
    const int vertices = static_cast<int>(mesh.vertices.size());
    if (deviation(vertices, target) > options.tolerance)
      throw Error(kWhere, 0, "optimization changed the vertex count to " + std::to_string(vertices) +
                                 " (target " + std::to_string(target) + ")");
    if (report) fill_report(*report, target, vertices, size, seed, *mesher, remesh_length, runs, exponent, start);
    return mesh;
  }

 private:
  // The fewest vertices the protected features allow (m_floor): the count at the coarsest size. A
  // probe stopped by its budget says only that the floor is above it: probed again, with a larger
  // budget, once a target may need more vertices. Adds its refinements to `runs`.
  void probe_floor(int target, const TargetOptions& options, int& runs) {
    if (m_floor < 0 || (m_floor_stopped && refine_budget(target, options) > m_floor_budget)) {
      m_floor_budget = refine_budget(target, options);
      m_floor_stopped = false;
      ++runs;
      try {
        m_first.refine(m_first.diagonal(), m_floor_complex, m_floor_budget);
        m_floor = m_first.count(m_floor_complex);
        m_first_samples.push_back({m_first.diagonal(), static_cast<int>(m_floor)});
        m_floor_exact = std::abs(volume(extract(m_floor_complex)) * m_first.copies() / m_first.enclosed_volume() -
                                 1) <= kExactVolume;
        m_floor_failure.clear();
      } catch (const Error& e) {
        // Stopped by the budget (probed again, with a larger one, once a target may need more
        // vertices) or failed outright (not probed again): the protected mesher is not used.
        m_floor_stopped = dynamic_cast<const BudgetReached*>(&e) != nullptr;
        m_floor = std::numeric_limits<long long>::max();
        m_floor_complex = Complex();
        m_floor_exact = false;
        m_floor_failure = "with features: " + reason(e);
      }
    }
  }

  static void fill_report(TargetReport& report, int target, int vertices, double size, unsigned seed,
                          const Mesher& mesher, double remesh_length, int runs, double exponent,
                          std::chrono::steady_clock::time_point start) {
    report.target_vertices = target;
    report.vertices = vertices;
    report.cell_size = size;
    report.seed = seed;
    report.cell_size_fraction = size / mesher.diagonal();
    report.features_protected = mesher.quality().protect_features;
    report.manifold = mesher.quality().manifold;
    report.remesh_edge_length = remesh_length;
    report.runs = runs;
    report.exponent = exponent;
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }

  // The mesher without feature protection (m_first itself when quality.protect_features is off).
  Mesher& plain() {
    if (!m_quality.protect_features) return m_first;
    if (!m_plain) {
      MeshQuality quality = m_quality;
      quality.protect_features = false;
      m_plain = std::make_unique<Mesher>(m_surface, quality);
    }
    return *m_plain;
  }

  const SurfaceMesh& m_surface;
  MeshQuality m_quality;
  Mesher m_first;
  std::unique_ptr<Mesher> m_plain, m_plain_manifold;
  std::vector<Sample> m_first_samples, m_plain_samples, m_plain_manifold_samples;
  std::vector<Sample> m_remesh_samples;  // edge lengths of the remeshing mesher
  long long m_floor = -1;          // vertices of the protected complex at the coarsest size (max: unknown)
  std::size_t m_floor_budget = 0;  // the refinement budget of its probe
  bool m_floor_stopped = false;    // the probe reached that budget: the floor is above it
  std::string m_floor_failure;     // why the probe gave no floor, for the errors
  Complex m_floor_complex;     // the protected complex at the coarsest size, which remeshing coarsens
  bool m_floor_exact = false;  // whether it keeps the surface's volume exactly (up to kExactVolume)
};

}  // namespace

std::vector<DensitySpec> default_densities() {
  return {{"low", 100}, {"medlow", 300}, {"med", 1000}, {"high", 3000}, {"max", 10000}};
}

TetMesh tetrahedralize(const SurfaceMesh& surface, double cell_size, const MeshQuality& quality) {
  require_closed(surface);
  Mesher mesher(surface, quality);
  Complex c3t3;
  mesher.refine(cell_size, c3t3);
  if (quality.remesh_edge_length > 0) {
    double angle = 0;
    TetMesh mesh = mesher.remesh(c3t3, quality.remesh_edge_length, &angle);
    mesher.require_quality(angle);
    return mesh;
  }
  if (quality.optimize) mesher.optimize(c3t3, false);
  double angle = 0;
  TetMesh mesh = mesher.finish(c3t3, &angle);
  if (quality.optimize && quality.odt_iterations > 0 && angle < quality.min_dihedral_deg) {
    mesher.refine(cell_size, c3t3);  // retry with ODT smoothing (same size: same complex)
    mesher.optimize(c3t3, true);
    double smoothed_angle = 0;
    TetMesh smoothed = mesher.finish(c3t3, &smoothed_angle);
    if (smoothed_angle > angle) {
      angle = smoothed_angle;
      mesh = std::move(smoothed);
    }
  }
  mesher.require_quality(angle);
  return mesh;
}

TetMesh tetrahedralize_to_target(const SurfaceMesh& surface, int target_vertices, const MeshQuality& quality,
                                 const TargetOptions& options, TargetReport* report) {
  require_closed(surface);
  Searcher searcher(surface, quality);
  return searcher.run(target_vertices, options, report);
}

std::vector<TetMesh> tetrahedralize_densities(const SurfaceMesh& surface, const std::vector<DensitySpec>& densities,
                                              const MeshQuality& quality, const TargetOptions& options,
                                              std::vector<TargetReport>* reports) {
  require_closed(surface);
  Searcher searcher(surface, quality);
  std::vector<TetMesh> meshes;
  if (reports) reports->clear();
  // A density that does not mesh does not stop the others: the error names the first that failed
  // and the density nearest to it (in vertices) that meshes, if any.
  std::vector<size_t> failed;  // indices into densities
  std::string first_failure;
  for (const DensitySpec& d : densities) {
    TargetReport report;
    try {
      meshes.push_back(searcher.run(d.target_vertices, options, &report));
    } catch (const Error& e) {
      if (failed.empty()) first_failure = e.what();
      failed.push_back(meshes.size());
      meshes.emplace_back();
    }
    if (reports) reports->push_back(report);
  }
  if (failed.empty()) return meshes;
  const DensitySpec* first = &densities[failed[0]];
  const DensitySpec* nearest = nullptr;
  for (size_t i = 0; i < densities.size(); ++i) {
    if (std::find(failed.begin(), failed.end(), i) != failed.end()) continue;
    const auto distance = [&](const DensitySpec& d) { return std::abs(std::log(double(d.target_vertices) / first->target_vertices)); };
    if (!nearest || distance(densities[i]) < distance(*nearest)) nearest = &densities[i];
  }
  std::string failing;
  for (size_t i = 1; i < failed.size(); ++i) failing += (failing.empty() ? "" : ", ") + densities[failed[i]].name;
  throw Error(std::string("density ") + first->name + " (" + std::to_string(first->target_vertices) +
              " vertices) does not mesh: " + first_failure +
              (failed.size() > 1 ? "; nor does " + failing : "") +
              (nearest ? "; the nearest density that meshes is " + nearest->name + " (" +
                             std::to_string(nearest->target_vertices) +
                             " vertices): give " + first->name + " a count nearer " + nearest->name + "'s, or leave it out"
                       : "; no density meshes"));
}

SurfaceMesh checked_boundary(const TetMesh& mesh, const std::string& name, std::vector<int>* surface_to_tet) {
  SurfaceMesh surface = boundary_surface(mesh, surface_to_tet);
  check_surface(surface, name + " (boundary of the tet mesh)", ImportLimits{}, false);
  return surface;
}

bool surface_self_intersects(const SurfaceMesh& surface) {
  const CgalSurface mesh = to_cgal(surface);
  return CGAL::Polygon_mesh_processing::does_self_intersect(mesh);
}

}  // namespace softgait::author
