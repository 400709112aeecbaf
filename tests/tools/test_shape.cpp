// Shape fidelity: known answers for the volume ratio and the two-sided Hausdorff distance, and the
// messages of the bounds.
#include "softgait/author/shape.h"

#include <gtest/gtest.h>

#include <cmath>

namespace softgait::author {
namespace {

// Axis-aligned cube of side `side` centred on the origin, outward.
SurfaceMesh cube(double side) {
  SurfaceMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.push_back({side * ((i & 1) - 0.5), side * (((i >> 1) & 1) - 0.5), side * (((i >> 2) & 1) - 0.5)});
  m.faces = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
             {2, 6, 7}, {2, 7, 3}, {1, 3, 7}, {1, 7, 5}, {0, 4, 6}, {0, 6, 2}};
  return m;
}

TEST(Shape, ASurfaceMatchesItself) {
  const DensityShape s = measure_shape(cube(2), cube(2));
  EXPECT_DOUBLE_EQ(s.volume_ratio, 1.0);
  EXPECT_LT(s.hausdorff_ratio, 1e-12);
  EXPECT_EQ(shape_violation(s, {}), "");
}

TEST(Shape, ScaledCube) {
  // A cube 1.1 times as large around the same centre: volume 1.331, and the farthest points of the
  // larger one (its corners) lie sqrt(3) * 0.05 from the smaller one, 5% of its diagonal sqrt(3).
  const DensityShape s = measure_shape(cube(1), cube(1.1));
  EXPECT_NEAR(s.volume_ratio, 1.331, 1e-12);
  EXPECT_NEAR(s.hausdorff_ratio, 0.05, 1e-9);
  // Both directions count: the smaller one inside the larger gives the same distance.
  EXPECT_NEAR(measure_shape(cube(1.1), cube(1)).hausdorff_ratio, 0.05 / 1.1, 1e-9);
  EXPECT_EQ(shape_violation(s, {}),
            "volume ratio 1.3310 (expected 1 ± 0.03), Hausdorff distance 5.00% of the bounding-box diagonal "
            "(expected at most 3%)");
  EXPECT_EQ(shape_violation(s, {0.5, 0.03}),
            "Hausdorff distance 5.00% of the bounding-box diagonal (expected at most 3%)");
  EXPECT_EQ(shape_violation(s, {0.5, 0.06}), "");
}

TEST(Shape, Deterministic) {
  const DensityShape a = measure_shape(cube(1), cube(1.07)), b = measure_shape(cube(1), cube(1.07));
  EXPECT_EQ(a.hausdorff_ratio, b.hausdorff_ratio);
  EXPECT_EQ(a.volume_ratio, b.volume_ratio);
}

}  // namespace
}  // namespace softgait::author
