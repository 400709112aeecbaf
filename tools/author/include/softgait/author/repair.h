#pragma once
/// Making a model that does not bound a volume usable (`softgait-author tetra/build --repair`):
/// minimal repairs, or a wrap around it, each reported and measured against what was read.
#include <string>
#include <vector>

#include "softgait/geometry.h"

namespace softgait::author {

enum class RepairMode {
  Off,   ///< refuse a surface that does not bound a volume (import.h's checks)
  Fix,   ///< minimal repairs of a surface that fails them; a surface that passes is left as it is
  Wrap,  ///< CGAL's 3D alpha wrap: a closed manifold surface around any input, soups included
};
/// "off", "fix", "wrap"; and back (none for another name).
std::string to_string(RepairMode mode);
bool repair_mode_named(const std::string& name, RepairMode* mode);

struct RepairOptions {
  RepairMode mode = RepairMode::Off;
  int max_hole_edges = 500;     ///< Fix: fill holes with at most this many boundary edges
  double wrap_alpha = 0.02;     ///< Wrap: the ball that may not pass through the wrap, / bounding-box diagonal
  double wrap_offset = 0.002;   ///< Wrap: the wrap's distance from the input, / bounding-box diagonal
  /// The most the repaired surface may lie from what was read (two-sided Hausdorff distance /
  /// bounding-box diagonal); a negative value: 0.01 for Fix, 0.05 for Wrap.
  double max_deviation = -1;
  double max_seconds = 1800;    ///< wall time for the repair, which runs in a child process
};

/// What a repair did, and how far it moved the surface.
struct RepairReport {
  std::string mode;                  ///< to_string(RepairMode)
  std::vector<std::string> actions;  ///< one line per kind of change; empty when none was needed
  double hausdorff_ratio = 0;        ///< repaired vs read, two-sided, / bounding-box diagonal
  /// The repaired surface's volume over the one read, less 1; NaN when what was read encloses none
  /// (it is open, or not one surface).
  double volume_change = 0;
  bool changed() const { return !actions.empty(); }
};

/// The surface as `options.mode` makes it from `read` (a welded triangle surface as the importer
/// read it, possibly open, non-manifold or self-intersecting), and what was done in `report`.
/// Throws Error(`name: ...`) when the result still fails import.h's checks (naming the check and
/// suggesting --repair wrap) or deviates more than options.max_deviation (naming the measure).
SurfaceMesh repair_surface(const SurfaceMesh& read, const RepairOptions& options, const std::string& name,
                           RepairReport* report);

}  // namespace softgait::author
