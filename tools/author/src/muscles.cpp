#include "softgait/author/muscles.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "softgait/error.h"

namespace softgait::author {

namespace {

// Closest point of triangle (a, b, c) to p (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closest_on_triangle(Vec3 p, Vec3 a, Vec3 b, Vec3 c) {
  Vec3 ab = b - a, ac = c - a, ap = p - a;
  double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  Vec3 bp = p - b;
  double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  Vec3 cp = p - c;
  double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

Vec3 face_normal(const SurfaceMesh& s, int f) {
  const auto& t = s.faces[static_cast<size_t>(f)];
  Vec3 n = cross(s.vertices[t[1]] - s.vertices[t[0]], s.vertices[t[2]] - s.vertices[t[0]]);
  double len = norm(n);
  return len > 0 ? n / len : Vec3{};
}

Vec3 reflect_direction(const Plane& plane, Vec3 d) { return d - plane.normal * (2.0 * dot(plane.normal, d)); }

}  // namespace

struct SurfaceQuery::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

SurfaceQuery::SurfaceQuery(const SurfaceMesh& surface) : m_surface(surface), m_impl(std::make_unique<Impl>()) {
  if (surface.faces.empty()) throw Error("surface query: the surface has no triangles");
  // One thread: Embree's build is then deterministic and does not compete with the caller.
  m_impl->device = rtcNewDevice("threads=1");
  if (!m_impl->device) throw Error("Embree: cannot create a device");
  m_impl->scene = rtcNewScene(m_impl->device);
  RTCGeometry geom = rtcNewGeometry(m_impl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                        3 * sizeof(float), surface.vertices.size()));
  auto* f = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                           3 * sizeof(unsigned), surface.faces.size()));
  if (!v || !f) {
    rtcReleaseGeometry(geom);
    throw Error("Embree: cannot allocate the surface buffers");
  }
  for (size_t i = 0; i < surface.vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) v[3 * i + static_cast<size_t>(k)] = static_cast<float>(surface.vertices[i][k]);
  for (size_t i = 0; i < surface.faces.size(); ++i)
    for (int k = 0; k < 3; ++k) f[3 * i + static_cast<size_t>(k)] = static_cast<unsigned>(surface.faces[i][static_cast<size_t>(k)]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(m_impl->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(m_impl->scene);
}

SurfaceQuery::~SurfaceQuery() = default;

SurfaceQuery::Hit SurfaceQuery::closest(Vec3 p) const {
  Hit best;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < m_surface.faces.size(); ++i) {
    const auto& t = m_surface.faces[i];
    Vec3 q = closest_on_triangle(p, m_surface.vertices[t[0]], m_surface.vertices[t[1]], m_surface.vertices[t[2]]);
    double d2 = dot(q - p, q - p);
    if (d2 < best_d2) {
      best_d2 = d2;
      best.point = q;
      best.face = static_cast<int>(i);
    }
  }
  best.normal = face_normal(m_surface, best.face);
  best.distance = std::sqrt(best_d2);
  return best;
}

std::optional<SurfaceQuery::Hit> SurfaceQuery::ray(Vec3 origin, Vec3 direction, double t_max) const {
  double len = norm(direction);
  if (!(len > 0)) return std::nullopt;
  direction = direction / len;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  rh.ray.org_x = static_cast<float>(origin.x);
  rh.ray.org_y = static_cast<float>(origin.y);
  rh.ray.org_z = static_cast<float>(origin.z);
  rh.ray.dir_x = static_cast<float>(direction.x);
  rh.ray.dir_y = static_cast<float>(direction.y);
  rh.ray.dir_z = static_cast<float>(direction.z);
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = static_cast<float>(t_max);
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(m_impl->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  Hit hit;
  hit.face = static_cast<int>(rh.hit.primID);
  hit.normal = face_normal(m_surface, hit.face);
  // Intersect the ray with the hit triangle's plane in double precision.
  const auto& t = m_surface.faces[static_cast<size_t>(hit.face)];
  double denom = dot(hit.normal, direction);
  double s = rh.ray.tfar;
  if (std::abs(denom) > 1e-12) s = dot(hit.normal, m_surface.vertices[t[0]] - origin) / denom;
  hit.point = origin + direction * s;
  hit.distance = s;
  return hit;
}

Vec3 mirror_point(const SurfaceQuery& query, const Plane& plane, Vec3 p, double probe) {
  SurfaceQuery::Hit at = query.closest(p);
  Vec3 r = plane.reflect(p);
  if (at.distance > probe) return r;  // an interior point: its mirror image is exact
  Vec3 n = reflect_direction(plane, at.normal);
  if (auto hit = query.ray(r + n * probe, n * -1.0, 2.0 * probe)) return hit->point;
  return query.closest(r).point;
}

Plane find_symmetry_plane(const SurfaceMesh& surface) {
  if (surface.faces.empty()) throw Error("cannot find a symmetry plane of an empty surface");
  Box3 box = bounding_box(surface.vertices);
  Vec3 c = box.centre();
  SurfaceQuery query(surface);
  // Score each candidate by the mean distance of reflected (sampled) vertices to the surface.
  const size_t n = surface.vertices.size();
  const size_t step = std::max<size_t>(1, n / 400);
  Plane best;
  double best_score = std::numeric_limits<double>::infinity();
  for (int axis : {2, 0, 1}) {
    Plane plane;
    plane.normal = Vec3{};
    plane.normal[axis] = 1.0;
    plane.offset = c[axis];
    double sum = 0;
    size_t count = 0;
    for (size_t i = 0; i < n; i += step, ++count) sum += query.closest(plane.reflect(surface.vertices[i])).distance;
    double score = sum / static_cast<double>(count);
    // Prefer z, then x, then y on ties (a model's lateral axis is usually z or x).
    if (score < best_score - 1e-12 * box.diagonal()) {
      best_score = score;
      best = plane;
    }
  }
  return best;
}

std::vector<ResolvedMuscle> resolve_muscles(const MuscleSpec& spec, const SurfaceMesh& model, const Plane& plane,
                                            const std::vector<const Density*>& densities,
                                            const std::string& spec_file, bool exact_mirror) {
  auto position = [&](const EndpointSpec& e, const std::string& where) -> Vec3 {
    if (e.position) return *e.position;
    for (const Density* d : densities) {
      if (d->name != e.density) continue;
      if (e.vertex < 0 || e.vertex >= static_cast<int>(d->tet.vertices.size()))
        throw Error(spec_file, 0, where + ": vertex " + std::to_string(e.vertex) + " out of range (density \"" +
                                      d->name + "\" has " + std::to_string(d->tet.vertices.size()) + " vertices)");
      return d->tet.vertices[static_cast<size_t>(e.vertex)];
    }
    throw Error(spec_file, 0, where + ": no density \"" + e.density + "\"");
  };
  std::unique_ptr<SurfaceQuery> query;
  const double probe = 0.02 * bounding_box(model.vertices).diagonal();
  std::vector<ResolvedMuscle> out;
  for (size_t i = 0; i < spec.list.size(); ++i) {
    const MuscleSpecEntry& e = spec.list[i];
    const std::string where = "muscles.list[" + std::to_string(i) + "]";
    ResolvedMuscle m;
    m.name = e.name;
    m.anchors = {position(e.a, where + ".a"), position(e.b, where + ".b")};
    out.push_back(m);
    if (!e.mirror) continue;
    if (!query && !exact_mirror) query = std::make_unique<SurfaceQuery>(model);
    ResolvedMuscle r;
    r.name = e.name.substr(0, e.name.size() - spec.mirror_from.size()) + spec.mirror_to;
    r.mirror_of = e.name;
    for (size_t k = 0; k < 2; ++k)
      r.anchors[k] = exact_mirror ? plane.reflect(m.anchors[k]) : mirror_point(*query, plane, m.anchors[k], probe);
    out.push_back(r);
  }
  return out;
}

std::vector<Muscle> snap_muscles(const std::vector<ResolvedMuscle>& muscles, const TetMesh& mesh, bool surface_only,
                                 const std::string& density_name) {
  std::vector<Muscle> in;
  for (const ResolvedMuscle& r : muscles) in.push_back(Muscle{r.name, {0, 0}, r.anchors});
  std::vector<int> candidates;
  if (surface_only) candidates = boundary_vertices(mesh);
  std::vector<Muscle> out = remap_muscles(in, mesh, candidates);
  std::map<std::pair<int, int>, std::string> seen;
  for (const Muscle& m : out) {
    std::pair<int, int> key{std::min(m.vertices[0], m.vertices[1]), std::max(m.vertices[0], m.vertices[1])};
    auto [it, inserted] = seen.emplace(key, m.name);
    if (!inserted)
      throw Error("density \"" + density_name + "\": muscles \"" + it->second + "\" and \"" + m.name +
                  "\" snap to the same two vertices (" + std::to_string(key.first) + ", " +
                  std::to_string(key.second) + "); use a finer density or move their endpoints apart");
  }
  return out;
}

std::vector<double> snap_errors(const std::vector<Muscle>& muscles, const TetMesh& mesh) {
  std::vector<double> out;
  for (const Muscle& m : muscles)
    out.push_back(std::max(norm(mesh.vertices[static_cast<size_t>(m.vertices[0])] - m.anchors[0]),
                           norm(mesh.vertices[static_cast<size_t>(m.vertices[1])] - m.anchors[1])));
  return out;
}

}  // namespace softgait::author
