#pragma once
/// Placing muscles: resolving a spec's endpoints to model positions, mirroring them across the
/// symmetry plane onto the surface (Embree ray casts), and snapping them to every density.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "softgait/author/spec.h"
#include "softgait/bundle.h"
#include "softgait/geometry.h"
#include "softgait/muscle.h"

namespace softgait::author {

/// Ray and closest-point queries on a triangle surface. Rays go through Embree; hit points are
/// recomputed in double precision on the hit triangle.
class SurfaceQuery {
 public:
  explicit SurfaceQuery(const SurfaceMesh& surface);
  ~SurfaceQuery();
  SurfaceQuery(const SurfaceQuery&) = delete;
  SurfaceQuery& operator=(const SurfaceQuery&) = delete;

  struct Hit {
    Vec3 point{};
    Vec3 normal{};   ///< unit outward normal of the face hit
    int face = -1;
    double distance = 0;  ///< from the query point (closest) or along the ray
  };
  /// Closest point of the surface to p.
  Hit closest(Vec3 p) const;
  /// First hit of the ray origin + t·direction (direction normalised inside), 0 < t <= t_max.
  std::optional<Hit> ray(Vec3 origin, Vec3 direction, double t_max) const;
  const SurfaceMesh& surface() const { return m_surface; }

 private:
  struct Impl;
  const SurfaceMesh& m_surface;
  std::unique_ptr<Impl> m_impl;
};

/// The mirror image of surface point p across `plane`, put back on the surface: reflect p, then
/// cast a ray from just outside the reflected point along the mirrored outward normal back into
/// the surface (the naive ray toward the plane may pass through the body), falling back to the
/// closest surface point. `probe` is how far outside the ray starts. A p farther than `probe`
/// from the surface is an interior point and is reflected exactly.
Vec3 mirror_point(const SurfaceQuery& query, const Plane& plane, Vec3 p, double probe);

/// The left-right symmetry plane of a model found from its bounding box: of the three planes
/// through the box centre normal to x, y and z, the one that maps the surface closest onto itself.
Plane find_symmetry_plane(const SurfaceMesh& surface);

/// A muscle of the spec resolved to model positions (before snapping to any density).
struct ResolvedMuscle {
  std::string name;
  std::array<Vec3, 2> anchors{};
  std::string mirror_of;  ///< for a mirrored muscle, the name of its original
};

/// Resolve every spec muscle to anchor positions and add the mirrored ones (each after its
/// original). Vertex endpoints are looked up in `densities` (name, tet mesh); `model` is the
/// source surface the mirror is cast onto. With `exact_mirror` (a model that is its own mirror
/// image: a mirrored mesh, Manifest::mirrored_mesh), a mirrored anchor is the exact reflection,
/// not a ray cast (Embree's, in single precision, moves it by ~1e-9 of the model's size).
std::vector<ResolvedMuscle> resolve_muscles(const MuscleSpec& spec, const SurfaceMesh& model, const Plane& plane,
                                            const std::vector<const Density*>& densities,
                                            const std::string& spec_file, bool exact_mirror = false);

/// The resolved muscles snapped to one density (surface vertices only, if asked). Throws Error
/// naming the density if two muscles end up joining the same pair of vertices.
std::vector<Muscle> snap_muscles(const std::vector<ResolvedMuscle>& muscles, const TetMesh& mesh, bool surface_only,
                                 const std::string& density_name);

/// Largest distance between a muscle's anchors and the vertices it was snapped to, per muscle.
std::vector<double> snap_errors(const std::vector<Muscle>& muscles, const TetMesh& mesh);

}  // namespace softgait::author
