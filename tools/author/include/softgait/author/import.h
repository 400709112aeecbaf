#pragma once
/// Importing a user's model (.obj, .off, .stl, .ply, or any other format assimp reads) as a
/// validated, closed, outward-oriented triangle surface: the only kind of surface that may reach
/// the tetrahedralizer.
#include <string>

#include "softgait/author/repair.h"
#include "softgait/geometry.h"

namespace softgait::author {

/// Caps that keep a hostile or broken model file from exhausting memory or time.
struct ImportLimits {
  long long max_file_bytes = 256LL << 20;
  long long max_vertices = 2'000'000;  ///< before welding (assimp counts face corners)
  long long max_faces = 4'000'000;
  double max_abs_coordinate = 1e6;     ///< every |x|, |y|, |z| must be below this
  double max_import_seconds = 300;     ///< wall time for assimp's reader (it runs in a child process)
};

/// Read the model at `path` and return it as one welded triangle surface (#V x 3 positions,
/// #F x 3 indices, counter-clockwise seen from outside), every mesh of the file merged with its
/// node transform. Only `path` itself is opened (an .obj's .mtl is ignored). Polygons are
/// triangulated by assimp; points and lines are rejected. Coordinates pass through assimp's
/// single precision. A consistently inward-oriented surface is flipped. Throws Error
/// (`path: what is wrong (what was expected)`) for anything check_surface rejects and for files
/// that are missing, directories, empty, too large or unreadable. assimp reads the file in a
/// forked child process, so a crash or a hang inside assimp is such an error too.
///
/// With `repair` Fix or Wrap, a surface that fails those checks (or, for Wrap, any surface) is
/// repaired from what assimp read (repair.h) and `report` says what was done; Fix leaves a surface
/// that passes them exactly as it is. A file that cannot be read is an error under every mode.
SurfaceMesh import_model(const std::string& path, const ImportLimits& limits = {}, const RepairOptions& repair = {},
                         RepairReport* report = nullptr);

/// Check that `surface` bounds a volume: at least one triangle, indices in range, finite
/// coordinates below the limit, every vertex used, no zero-area triangle, closed (each edge in
/// exactly two faces), edge- and vertex-manifold, consistently and outward oriented (positive
/// enclosed volume), one connected part and, when `self_intersection`, no two triangles
/// intersecting. Throws Error(`name: ...`) naming the first problem found.
void check_surface(const SurfaceMesh& surface, const std::string& name, const ImportLimits& limits = {},
                   bool self_intersection = true);

/// True when two triangles of `surface` intersect other than along their shared edges or vertices
/// (CGAL's Polygon_mesh_processing::does_self_intersect). `surface` must have indices in range.
bool surface_self_intersects(const SurfaceMesh& surface);

}  // namespace softgait::author
