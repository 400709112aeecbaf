#pragma once
// The surface distances the author measures (a density's shape against the model, a repair against
// what was read): their arithmetic and sample spacing, one for both. Internal to softgait::author;
// includes CGAL.
#include <CGAL/Simple_cartesian.h>

namespace softgait::author::distance_measure {

// Plain double arithmetic: the distances are a measurement, and where the two surfaces coincide
// (a density whose boundary lies on the model, a repair away from what it changed) the exact
// fallback of a filtered kernel would decide every box test (Mpzf).
using Kernel = CGAL::Simple_cartesian<double>;

// Grid spacing of the samples, as a fraction of the model's bounding-box diagonal: fine against the
// 3% bounds, and about 10^5 samples on the shipped robot.
inline constexpr double kSampleSpacing = 1.0 / 400;

}  // namespace softgait::author::distance_measure
