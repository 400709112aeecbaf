#pragma once
/// Readers and writers of the bundle's per-density files (see docs/formats.md). Readers validate
/// everything and throw Error("file:line: ..."); writers write a temporary file and rename it.
#include <string>
#include <vector>

#include "softgait/geometry.h"
#include "softgait/muscle.h"

namespace softgait {

/// Caps that keep a hostile file from exhausting memory.
struct ReadLimits {
  long long max_file_bytes = 512LL << 20;
  long long max_vertices = 5'000'000;
  long long max_elements = 30'000'000;
};

/// Text of a `.tet` file (format `softgait-tet 1`).
std::string format_tet(const TetMesh& mesh);
/// Parse `.tet` text; `file` names it in errors.
TetMesh parse_tet(const std::string& text, const std::string& file, const ReadLimits& limits = {});
TetMesh read_tet(const std::string& path, const ReadLimits& limits = {});
void write_tet(const std::string& path, const TetMesh& mesh);

/// Text of a `.muscles.txt` file (format `softgait-muscles 2`).
std::string format_muscles(const std::vector<Muscle>& muscles);
/// Parse `.muscles.txt` text; indices are checked against `vertex_count`.
std::vector<Muscle> parse_muscles(const std::string& text, const std::string& file, long long vertex_count);
std::vector<Muscle> read_muscles(const std::string& path, long long vertex_count);
void write_muscles(const std::string& path, const std::vector<Muscle>& muscles);

/// Text of a Wavefront `.obj` with `v` and `f` lines only (1-based indices).
std::string format_obj(const SurfaceMesh& mesh);
/// Parse the subset of `.obj` that format_obj writes (v, f with 3 indices, comments); strict.
SurfaceMesh parse_obj(const std::string& text, const std::string& file, const ReadLimits& limits = {});
SurfaceMesh read_obj(const std::string& path, const ReadLimits& limits = {});
void write_obj(const std::string& path, const SurfaceMesh& mesh);

/// TetGen `.node` and `.ele` texts (0-based, no attributes), for interop.
std::string format_tetgen_node(const TetMesh& mesh);
std::string format_tetgen_ele(const TetMesh& mesh);
/// Legacy VTK unstructured grid (ASCII, cell type 10) for ParaView; muscles as extra line cells
/// (type 3) after the tets, with the cell scalars `is_muscle` (0/1) and `muscle_index` (the
/// muscle's place in `muscles`, -1 for a tet).
std::string format_vtk(const TetMesh& mesh, const std::vector<Muscle>& muscles = {});

/// Data a VTK XML unstructured grid (format_vtu) carries besides its cells: named vectors per
/// point and named scalars per cell (tets first, then the muscle lines).
struct VtkData {
  std::vector<std::pair<std::string, std::vector<Vec3>>> point_vectors;
  std::vector<std::pair<std::string, std::vector<double>>> cell_scalars;
};
/// A `.vtu` (VTK XML UnstructuredGrid, ASCII) of `mesh`'s tets at `positions` (one per vertex) and
/// `muscles` as line cells after them, with `muscle_index` (as in format_vtk) and `data`. Throws
/// Error when a data array has the wrong length.
std::string format_vtu(const std::vector<Vec3>& positions, const TetMesh& mesh, const std::vector<Muscle>& muscles,
                       const VtkData& data);
/// The names of the VTK files' muscle_index values: `muscle_index,name,vertex_a,vertex_b`, a row a
/// muscle (a CSV beside the VTK files: meshio reads no string arrays).
std::string format_vtk_muscle_names(const std::vector<Muscle>& muscles);
/// A `.pvd` collection: one DataSet per (time in s, file relative to the .pvd), a ParaView time series.
std::string format_pvd(const std::vector<std::pair<double, std::string>>& frames);

/// Shortest text that reads back as exactly `value`.
std::string format_double(double value);

}  // namespace softgait
