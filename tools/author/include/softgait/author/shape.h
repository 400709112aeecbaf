#pragma once
/// How faithfully a density's tet mesh keeps the shape of the source surface: its volume and the
/// two-sided Hausdorff distance between the two surfaces, and the bounds `build` and `tetra` hold.
#include <string>

#include "softgait/bundle.h"
#include "softgait/geometry.h"

namespace softgait::author {

/// Bounds on a density's shape: |volume ratio - 1| <= volume and Hausdorff distance <= hausdorff
/// times the source's bounding-box diagonal (both fractions).
struct ShapeTolerance {
  double volume = 0.03;
  double hausdorff = 0.03;
};

/// Volume of `boundary` over that of `source` (both closed, outward), and the two-sided Hausdorff
/// distance between them over the source's bounding-box diagonal. The distance is approximated
/// (CGAL) on a deterministic grid of sample points spaced 1/400 of that diagonal on each surface,
/// plus their vertices and edges.
DensityShape measure_shape(const SurfaceMesh& source, const SurfaceMesh& boundary);

/// Empty if `shape` is within `tolerance`, else each measure that is not, with its value and bound:
/// "volume ratio 0.8420 (expected 1 ± 0.03), Hausdorff distance 4.10% of the bounding-box
/// diagonal (expected at most 3%)".
std::string shape_violation(const DensityShape& shape, const ShapeTolerance& tolerance);

}  // namespace softgait::author
