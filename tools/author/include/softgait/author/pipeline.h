#pragma once
/// The authoring tool's commands as library functions (the CLI only parses arguments).
#include <optional>
#include <functional>
#include <string>
#include <vector>

#include "softgait/author/spec.h"
#include "softgait/author/tetrahedralize.h"
#include "softgait/author/repair.h"
#include "softgait/bundle.h"

namespace softgait::author {

/// What one density came out as.
struct DensityReport {
  std::string name;
  int target_vertices = 0;     ///< 0 when the density was not meshed by this command
  long long vertices = 0, tets = 0, surface_faces = 0, muscles = 0;
  double min_dihedral_deg = 0;
  double volume = 0;           ///< sum of tet volumes, m³
  double volume_ratio = 0;     ///< tet volume / source surface volume (0 when unknown)
  double hausdorff_ratio = -1; ///< Hausdorff distance to the source surface / its bounding-box
                               ///< diagonal (-1 when unknown: a bundle written before commit 611a44c)
  double max_snap_error = 0;   ///< largest muscle-anchor-to-vertex distance, m
  double mean_snap_error = 0;
  double seconds = 0;          ///< meshing time
};

struct BuildReport {
  std::string bundle;
  Plane symmetry{};
  bool symmetry_found = false;  ///< true when the plane was found from the model, not given
  bool mirrored_mesh = false;   ///< the densities are a half meshed and mirrored (Manifest::mirrored_mesh)
  double model_asymmetry = -1;  ///< Hausdorff distance between the model and its mirror image over its
                                ///< bounding-box diagonal (-1: not measured, as by info)
  int muscles = 0;
  std::optional<MuscleCalibration> calibration;  ///< how the muscles' strengths were calibrated
  std::optional<ModelRepair> repair;  ///< what was done to the model before meshing (none: used as read)
  std::vector<DensityReport> densities;
  std::vector<std::string> previews;  ///< files written inside the bundle
  int kept_previews = 0;  ///< files of previews/ kept from before (muscles --no-previews)
  double seconds = 0;
};

struct BuildOptions {
  bool previews = true;       ///< render previews/ into the bundle
  /// What to do with a model that does not bound a volume (repair.h); the CLI's default is Fix.
  RepairOptions repair;
  bool accept_shape = false;  ///< write densities outside the shape tolerance instead of failing
  /// Auto: mirror (mesh half the model and its mirror image, mirror.h, so that every density is
  /// its own mirror image) when the model is its own mirror image within kSymmetricModel, else mesh
  /// it whole. Mirror: always (the shape check judges the result). Whole: never.
  enum class MeshSymmetry { Auto, Mirror, Whole } mesh_symmetry = MeshSymmetry::Auto;
  /// Wall time for meshing every density, which runs in a child process: CGAL's mesher aborts on
  /// some surfaces (an assertion, a segfault), and a crash or an overrun is then an error naming the model.
  double max_mesh_seconds = 1800;
  /// Receives a line as each long step begins (`meshing 5 densities`, `calibrating muscle strengths`, ...).
  std::function<void(const std::string&)> progress;
};

/// A model within this fraction of its bounding-box diagonal of its mirror image (the Hausdorff
/// distance) counts as symmetric: equal up to the rounding of its file's coordinates.
inline constexpr double kSymmetricModel = 1e-4;

/// `softgait-author build`: import the spec's model, mesh every density, measure its shape against
/// the model (recorded in the manifest; a density outside spec.shape_tolerance is an error unless
/// options.accept_shape), place and mirror the muscles, render previews, and write the bundle to
/// `out_dir` (atomically).
BuildReport build_bundle(const AuthorSpec& spec, const std::string& spec_file, const std::string& out_dir,
                         const BuildOptions& options = {});

/// `softgait-author tetra`: a bundle without muscles from any model file (the default shape tolerance).
BuildReport tetra_bundle(const std::string& model, const std::vector<DensitySpec>& densities,
                         const std::string& out_dir, const BuildOptions& options = {});

/// `softgait-author muscles`: (re)place the spec's muscles on every density of a bundle and rewrite it.
BuildReport place_bundle_muscles(const std::string& bundle_dir, const AuthorSpec& spec, const std::string& spec_file,
                                 const BuildOptions& options = {});

/// `softgait-author info`: per-density statistics of a bundle, read and validated.
BuildReport bundle_info(const std::string& bundle_dir);

/// One line per density, aligned, for a terminal; and the same as JSON text.
std::string format_report(const BuildReport& report);
std::string format_report_json(const BuildReport& report);

/// `softgait-author export`: one density as TetGen (.node + .ele beside `out_base`), VTK (`out_base`
/// is the .vtk file) — `format` is "tetgen" or "vtk". Returns the files written.
std::vector<std::string> export_density(const std::string& bundle_dir, const std::string& density,
                                        const std::string& format, const std::string& out_base);

}  // namespace softgait::author
