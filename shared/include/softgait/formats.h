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
/// Legacy VTK unstructured grid (ASCII, cell type 10) for ParaView; muscles as extra line cells.
std::string format_vtk(const TetMesh& mesh, const std::vector<Muscle>& muscles = {});

/// Shortest text that reads back as exactly `value`.
std::string format_double(double value);

}  // namespace softgait
