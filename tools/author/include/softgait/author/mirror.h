#pragma once
/// Mirror-symmetric tet meshes: the half of a surface on one side of its symmetry plane, and a tet
/// mesh of that half completed by its mirror image. A body meshed this way is its own mirror image
/// at every density, so a gait and its left-right swap move it alike (docs/design.md, "One robot at
/// every density").
#include <optional>
#include <string>
#include <vector>

#include "softgait/geometry.h"

namespace softgait::author {

/// The closed surface of the part of `surface` (closed, outward) on the negative side of `plane`
/// (opposite its normal), capped on the plane (CGAL's corefinement clip). Throws Error if the plane
/// misses the body or the clipped part is not a closed 2-manifold.
SurfaceMesh half_surface(const SurfaceMesh& surface, const Plane& plane);

/// A point within this fraction of its set's bounding-box diagonal of the plane lies on it.
inline constexpr double kOnPlaneTolerance = 1e-9;

/// Per point of `points`, 1 where it lies on `plane` (kOnPlaneTolerance), else 0.
std::vector<char> on_plane(const std::vector<Vec3>& points, const Plane& plane);

/// `half` (a tet mesh of a half_surface) and its mirror image across `plane`, sharing the vertices
/// on the plane (on_plane): they are moved onto it first. Canonical order (canonical_tet_mesh).
/// If `half` reaches across the plane or a tet of it lies flat on the plane, throws Error naming
/// the vertex or tet; with `problem`, says so there instead and returns the union all the same (a
/// mesh with the mirrored vertex count, for the size search to count).
TetMesh mirrored_tet_mesh(const TetMesh& half, const Plane& plane, std::string* problem = nullptr);

/// Per vertex of `vertices`, the index of its mirror image across `plane` (itself for a vertex on
/// the plane), each image within kOnPlaneTolerance of the diagonal of where plane.reflect() puts
/// it; none when a vertex has no image or two share one (not a mirror-symmetric set).
std::optional<std::vector<int>> mirror_map(const std::vector<Vec3>& vertices, const Plane& plane);

/// `mesh` with its vertices in lexicographic position order, each tet positively oriented and
/// rotated (by an even permutation) to start at its smallest index, and the tets sorted: equal
/// meshes give equal bytes whatever order they were made in. Drops vertices of no tet.
TetMesh canonical_tet_mesh(const TetMesh& mesh);

}  // namespace softgait::author
