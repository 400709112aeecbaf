#pragma once
/// Tetrahedral meshing of a validated surface (CGAL Mesh_3 with sharp-feature protection), at a
/// given size or at a target vertex count. Same input and settings give a byte-identical mesh.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "softgait/geometry.h"

namespace softgait::author {

/// A named mesh density of a bundle and the vertex count it aims at.
struct DensitySpec {
  std::string name;
  int target_vertices = 0;
};
/// The five shipped densities: low 100, medlow 300, med 1000, high 3000, max 10000.
std::vector<DensitySpec> default_densities();

/// Mesh criteria, relative to the size parameter `cell_size` (a length in model units).
struct MeshQuality {
  double facet_angle_deg = 25;          ///< lower bound on surface triangle angles
  double facet_distance_ratio = 0.1;    ///< surface approximation error / cell_size
  double cell_radius_edge_ratio = 3;    ///< upper bound on tet circumradius / shortest edge
  bool protect_features = true;         ///< keep sharp edges and corners (see tetrahedralize_to_target)
  double feature_angle_deg = 60;        ///< edges sharper than this are protected as features
  double sliver_bound_deg = 12;         ///< perturb and exude aim at dihedral angles above this
  int perturb_moves_per_vertex = 20;    ///< perturbation budget (deterministic, unlike a time
                                        ///< limit); 0: no perturbation
  int exude_pumps_per_vertex = 20;      ///< exudation budget, likewise; 0: no exudation
  double min_dihedral_deg = 10;         ///< tetrahedralize throws if the result is worse
  bool optimize = true;                 ///< run perturb + exude (off: raw refinement, for searches)
  int odt_iterations = 30;              ///< ODT smoothing iterations before perturb + exude when a
                                        ///< first optimization misses min_dihedral_deg (0: never)
  unsigned seed = 0;                    ///< seed of CGAL's random generators
  bool manifold = false;                ///< Mesh_3's manifold option: refine until the boundary is
                                        ///< manifold (more vertices where thin parts touch)
  std::optional<Plane> mirror_plane;    ///< a half model's cut, to be mirrored (mirror.h): boundary
                                        ///< slivers touching it are kept, so the halves still meet
  double remesh_edge_length = 0;        ///< tetrahedralize only: > 0 coarsens the refined mesh (no
                                        ///< perturb/exude) by CGAL's tetrahedral remeshing towards
                                        ///< edges of this length, keeping flat patches and sharp edges
};

/// Tet mesh of the volume bounded by `surface` (closed, outward: see check_surface) with tets of
/// circumradius <= cell_size and feature edges of length <= cell_size; boundary slivers are peeled
/// off where the boundary stays manifold, and if the result misses min_dihedral_deg it is redone
/// with ODT smoothing. Returns #V x 3 positions (only vertices of tets, in
/// lexicographic position order) and #T x 4 positively oriented tets (sorted). Throws Error if
/// the surface is not closed, the complex is empty, the result misses min_dihedral_deg or its
/// boundary is not a closed 2-manifold.
TetMesh tetrahedralize(const SurfaceMesh& surface, double cell_size, const MeshQuality& quality = {});

/// Settings of the search for a cell size that gives a target vertex count.
struct TargetOptions {
  double tolerance = 0.2;         ///< accepted relative deviation from the target (±20%)
  double aim = 0.06;              ///< the search stops early once within this deviation
  int max_runs = 14;              ///< search refinements at most (each without perturb/exude)
  double initial_cell_size = 0;   ///< first guess (0: estimated from the enclosed volume)
  /// A refinement stops, and its mesher fails, once its triangulation holds this many vertices
  /// per target vertex (and at least min_refine_vertices): far more than any size the search tries
  /// needs, reached in seconds where a part of the model is much thinner than the cells (the shell
  /// a wrap makes of an open surface), which are otherwise refined until the memory runs out.
  std::size_t refine_vertices_per_target = 50;
  std::size_t min_refine_vertices = 50000;
};

/// What tetrahedralize_to_target found.
struct TargetReport {
  int target_vertices = 0;
  int vertices = 0;               ///< of the returned mesh
  double cell_size = 0;           ///< tetrahedralize(surface, cell_size, quality with seed =
                                  ///< seed, protect_features = features_protected) gives the same mesh
  unsigned seed = 0;              ///< quality.seed, or another one a retry used (see below)
  bool manifold = false;          ///< true where the search needed quality.manifold (reproduces likewise)
  double remesh_edge_length = 0;  ///< > 0 where the mesh is the protected one at cell_size coarsened by
                                  ///< remeshing (quality.remesh_edge_length = this reproduces it)
  double cell_size_fraction = 0;  ///< cell_size / bounding-box diagonal of the surface
  bool features_protected = true; ///< false where the sharp edges need too many vertices or keep slivers
  int runs = 0;                   ///< refinements run (probe of the feature floor, search steps and
                                  ///< nudged retries), each without perturb/exude
  double exponent = 3;            ///< fitted local exponent p of vertices ∝ cell_size^-p
  double seconds = 0;             ///< wall time of the whole call
};

/// Tet mesh whose vertex count is within options.tolerance of `target_vertices`: a secant /
/// bisection search on log(cell_size) over raw refinements, then one optimization of the closest
/// (if that misses min_dihedral_deg or has a non-manifold boundary, ODT smoothing, nearby sizes and
/// other seeds are tried, a bounded number of them). The meshers are tried in turn until one
/// passes: with protected sharp edges; where they alone need more vertices than the target allows
/// and the protected mesh of the coarsest size keeps the volume exactly (a piecewise-flat model),
/// instead that mesh coarsened by remeshing (searched on the edge length; kept outright if it
/// keeps the volume exactly, else only if no later mesher comes closer to the volume); without
/// them (an organic model's few "sharp" edges keep slivers); and without them with quality.manifold. Throws Error (one line, naming each mesher's failure) if none passes.
TetMesh tetrahedralize_to_target(const SurfaceMesh& surface, int target_vertices,
                                 const MeshQuality& quality = {}, const TargetOptions& options = {},
                                 TargetReport* report = nullptr);

/// Meshes for several densities (coarse to fine): like tetrahedralize_to_target for each, each
/// search starting from the power law fitted on the previous ones. `reports` gets one per density.
std::vector<TetMesh> tetrahedralize_densities(const SurfaceMesh& surface, const std::vector<DensitySpec>& densities,
                                              const MeshQuality& quality = {}, const TargetOptions& options = {},
                                              std::vector<TargetReport>* reports = nullptr);

/// Boundary of `mesh` (the faces of exactly one tet, outward, via boundary_surface) after checking
/// that it is a closed, edge-manifold surface; `surface_to_tet` receives #Vs tet-vertex indices.
/// Throws Error naming `name` otherwise.
SurfaceMesh checked_boundary(const TetMesh& mesh, const std::string& name,
                             std::vector<int>* surface_to_tet = nullptr);

}  // namespace softgait::author
