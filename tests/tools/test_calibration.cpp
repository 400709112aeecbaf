// Muscle strength calibration: the static linear-elastic strain of a muscle, and scales that make
// every density strain like the densest one.
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <optional>
#include <string>

#include "softgait/author/calibration.h"
#include "softgait/author/mirror.h"
#include "softgait/error.h"
#include "../shared/test_meshes.h"

using namespace softgait;
using namespace softgait::author;

namespace {

TetMesh box_mesh(double lx, double ly, double lz, std::array<int, 3> n) { return test::grid_box({lx, ly, lz}, n); }

// A muscle along the bar's axis between points near its two end faces, snapped to the nearest vertices.
std::vector<Muscle> axial_muscle(const TetMesh& mesh, double length) {
  Muscle m;
  m.name = "axial";
  m.anchors = {Vec3{0.0, 0.05, 0.05}, Vec3{length, 0.05, 0.05}};
  return remap_muscles({m}, mesh);
}

// A 1 x 0.2 x 0.2 m bar that is its own mirror image across z = 0.1: a mesh of its half below
// that plane and the half's mirror image.
Plane bar_plane() {
  Plane plane;
  plane.normal = {0, 0, 1};
  plane.offset = 0.1;
  return plane;
}
TetMesh mirrored_bar(std::array<int, 3> half_cells) { return mirrored_tet_mesh(box_mesh(1.0, 0.2, 0.1, half_cells), bar_plane()); }

// An axial muscle on the plane, a diagonal one across the bar and the diagonal's mirror image.
std::vector<Muscle> bar_muscles(const TetMesh& mesh) {
  Muscle axial, diagonal, image;
  axial.name = "axial";
  axial.anchors = {Vec3{0.0, 0.1, 0.1}, Vec3{1.0, 0.1, 0.1}};
  diagonal.name = "diagonal_l";
  diagonal.anchors = {Vec3{0.1, 0.0, 0.0}, Vec3{0.9, 0.2, 0.2}};
  image.name = "diagonal_r";
  image.anchors = {Vec3{0.1, 0.0, 0.2}, Vec3{0.9, 0.2, 0.0}};
  return remap_muscles({axial, diagonal, image}, mesh);
}

}  // namespace

// mirror_map pairs each vertex with its image (itself on the plane); a mesh that is not its own
// mirror image has none.
TEST(Calibration, MirrorMapPairsEachVertexWithItsImage) {
  const TetMesh bar = mirrored_bar({4, 2, 1});
  const std::optional<std::vector<int>> image = mirror_map(bar.vertices, bar_plane());
  ASSERT_TRUE(image.has_value());
  int fixed = 0;
  for (size_t i = 0; i < bar.vertices.size(); ++i) {
    const int j = (*image)[i];
    EXPECT_EQ((*image)[static_cast<size_t>(j)], static_cast<int>(i));
    const Vec3 p = bar.vertices[i], q = bar.vertices[static_cast<size_t>(j)];
    EXPECT_NEAR(norm(bar_plane().reflect(p) - q), 0.0, 1e-12);
    fixed += j == static_cast<int>(i);
  }
  EXPECT_EQ(fixed, 5 * 3);  // the 5 x 3 vertices on the plane z = 0.1
  TetMesh moved = bar;
  moved.vertices[0].x += 1e-3;
  EXPECT_FALSE(mirror_map(moved.vertices, bar_plane()).has_value());
  EXPECT_FALSE(mirror_map(box_mesh(1.0, 0.2, 0.2, {4, 2, 2}).vertices, Plane{{0, 0, 1}, 0.05}).has_value());
}

// On a mirror-symmetric mesh the static solve in the symmetric and antisymmetric halves gives the
// whole mesh's strains, for a muscle on the plane and for one across it, under either formulation.
TEST(Calibration, AMirroredMeshSolvedInHalvesStrainsAsTheWhole) {
  const TetMesh bar = mirrored_bar({8, 2, 2});
  const std::vector<Muscle> muscles = bar_muscles(bar);
  for (const Elasticity e : {Elasticity::Tet, Elasticity::NodalBlend})
    for (const double nu : kCalibrationPoissonRatios) {
      const std::vector<double> whole = muscle_compliance(bar, muscles, nu, e);
      const std::vector<double> halves = muscle_compliance(bar, muscles, nu, e, bar_plane());
      for (size_t k = 0; k < muscles.size(); ++k)
        EXPECT_NEAR(halves[k] / whole[k], 1.0, 1e-12) << to_string(e) << " " << muscles[k].name << " at nu " << nu;
      EXPECT_NEAR(whole[2] / whole[1], 1.0, 1e-9) << to_string(e);  // a muscle and its image strain alike
    }
}

// Calibrating mirrored meshes with their plane: the scales of a calibration without it (to the
// static solves' accuracy), a mirrored muscle's bit for bit its original's, and at the third
// Poisson ratio, whose stiffness is blended from the first two's, the ratio of the compliances
// assembled at that ratio.
TEST(Calibration, MirroredMeshesCalibrateAsWholeOnesAndMirroredMusclesAlike) {
  const std::array<std::array<int, 3>, 3> grids{{{4, 1, 1}, {8, 2, 1}, {16, 3, 2}}};
  std::vector<Density> ds(grids.size());
  for (size_t i = 0; i < ds.size(); ++i) {
    ds[i].name = "bar" + std::to_string(i);
    ds[i].tet = mirrored_bar(grids[i]);
    ds[i].muscles = bar_muscles(ds[i].tet);
  }
  for (const CalibrationMethod method : {CalibrationMethod::Linear, CalibrationMethod::Nonlinear}) {
    std::vector<Density> halves = ds, whole = ds;
    calibrate_muscles(halves, 2, method, Elasticity::NodalBlend, kDefaultMuscleStrength, bar_plane());
    calibrate_muscles(whole, 2, method, Elasticity::NodalBlend, kDefaultMuscleStrength);
    const double tolerance = method == CalibrationMethod::Linear ? 1e-10 : 1e-5;  // the secant search's
    for (size_t d = 0; d < ds.size(); ++d)
      for (size_t k = 0; k < 3; ++k)
        for (size_t n = 0; n < kCalibrationPoissonRatios.size(); ++n)
          EXPECT_NEAR(halves[d].muscles[k].strength_scale[n] / whole[d].muscles[k].strength_scale[n], 1.0, tolerance)
              << ds[d].name << " " << ds[d].muscles[k].name << " " << n;
    for (const Density& d : halves) EXPECT_EQ(d.muscles[2].strength_scale, d.muscles[1].strength_scale) << d.name;
    if (method != CalibrationMethod::Linear) continue;
    const double nu = kCalibrationPoissonRatios[2];
    const std::vector<double> fine = muscle_compliance(ds[2].tet, ds[2].muscles, nu, Elasticity::NodalBlend);
    const std::vector<double> coarse = muscle_compliance(ds[0].tet, ds[0].muscles, nu, Elasticity::NodalBlend);
    for (size_t k = 0; k < 2; ++k) EXPECT_NEAR(halves[0].muscles[k].strength_scale[2] / (fine[k] / coarse[k]), 1.0, 1e-10) << k;
  }
}

// CHOLMOD's dense kernels come from ATLAS's BLAS, linked by path, whatever libblas.so.3 Debian's
// alternatives select: a bundle's bits do not depend on the BLAS a machine has installed.
TEST(Calibration, CholmodCallsAtlasBlas) {
  void* dgemm = dlsym(RTLD_DEFAULT, "dgemm_");
  ASSERT_NE(dgemm, nullptr);
  Dl_info info;
  ASSERT_NE(dladdr(dgemm, &info), 0);
  EXPECT_NE(std::string(info.dli_fname).find("/atlas/"), std::string::npos) << info.dli_fname;
}

// A 2 m bar of 0.1 x 0.1 m pulled together from its two ends: between the ends' force regions it is
// under uniform compression, strain F / (E A) = 100 per newton at E = 1 with nu = 0 (no lateral
// coupling); the end regions (0.15 m of 2 m at each end) make the measured strain a little smaller.
// Either elastic formulation: both represent a uniform strain exactly.
TEST(Calibration, BarStrainsAsFOverEA) {
  const TetMesh bar = box_mesh(2.0, 0.1, 0.1, {40, 2, 2});
  for (const Elasticity e : {Elasticity::Tet, Elasticity::NodalBlend}) {
    const std::vector<double> c = muscle_compliance(bar, axial_muscle(bar, 2.0), 0.0, e);
    ASSERT_EQ(c.size(), 1u);
    EXPECT_NEAR(c[0], 100.0, 10.0) << to_string(e);
    EXPECT_LT(c[0], 100.0) << to_string(e);
    // A larger Poisson ratio at the same Young's modulus changes little for a free bar in compression.
    EXPECT_NEAR(muscle_compliance(bar, axial_muscle(bar, 2.0), 0.3, e)[0] / c[0], 1.0, 0.1) << to_string(e);
  }
}

// Linear tets represent a uniform strain exactly: a coarse bar strains like a fine one, so its
// scale is near 1; the densest mesh's is exactly 1, and an identical mesh's too. The result does not
// depend on the number of threads.
TEST(Calibration, ScalesMatchTheDensestMesh) {
  std::vector<Density> ds(3);
  ds[0].name = "coarse";
  ds[0].tet = box_mesh(2.0, 0.1, 0.1, {10, 1, 1});
  ds[1].name = "same";
  ds[1].tet = box_mesh(2.0, 0.1, 0.1, {40, 2, 2});
  ds[2].name = "fine";
  ds[2].tet = ds[1].tet;
  for (Density& d : ds) d.muscles = axial_muscle(d.tet, 2.0);
  std::vector<Density> two = ds;
  calibrate_muscles(ds, 1, CalibrationMethod::Linear);
  calibrate_muscles(two, 2, CalibrationMethod::Linear);
  for (size_t n = 0; n < kCalibrationPoissonRatios.size(); ++n) {
    EXPECT_EQ(ds[2].muscles[0].strength_scale[n], 1.0);
    EXPECT_EQ(ds[1].muscles[0].strength_scale[n], 1.0);
    EXPECT_NEAR(ds[0].muscles[0].strength_scale[n], 1.0, 0.15) << n;
    EXPECT_NE(ds[0].muscles[0].strength_scale[n], 1.0);
    EXPECT_EQ(two[0].muscles[0].strength_scale[n], ds[0].muscles[0].strength_scale[n]);
  }
}

// The nonlinear static solve: at a small pull it is the linear compliance times the load; at the
// default strength, on a stubby bar (a slender one buckles), the stable Neo-Hookean bar in
// compression shortens more than the linear estimate where it is compressible. Measured: 4.72% /
// 4.40% / 3.34% against 3.93% / 3.88% / 3.35% linear at nu 0 / 0.25 / 0.45.
TEST(Calibration, StaticContractionIsLinearAtSmallLoads) {
  const TetMesh bar = box_mesh(1.0, 0.2, 0.2, {10, 2, 2});
  const std::vector<Muscle> m = axial_muscle(bar, 1.0);
  for (const Elasticity e : {Elasticity::Tet, Elasticity::NodalBlend})
    for (double nu : {0.0, 0.25, 0.45}) {
      const std::string what = to_string(e) + " at nu " + std::to_string(nu);
      const double linear = muscle_compliance(bar, m, nu, e)[0];
      EXPECT_NEAR(muscle_contraction(bar, m, nu, {1e-6}, e)[0] / (1e-6 * linear), 1.0, 1e-3) << what;
      const double load = kDefaultMuscleStrength * kMuscleReferenceArea;
      const double strong = muscle_contraction(bar, m, nu, {load}, e)[0];
      EXPECT_GT(strong, 0.02) << what;
      if (nu < 0.3) {
        EXPECT_GT(strong, 1.1 * load * linear) << what;
      }
    }
}

// Nonlinear calibration on four bars and two muscles (an axial and a diagonal one): the densest
// (over kMaxNonlinearCalibrationVertices) keeps 1, the match mesh (the densest up to that) its
// linear scale, and each coarser mesh gets the scale at which its static contraction at the default
// strength equals the match mesh's at its scale, which differs from the linear one. The result does
// not depend on the number of threads. (Four bars: 4 s.)
TEST(Calibration, NonlinearScalesMatchTheContractionOfTheMatchMesh) {
  const std::array<std::array<int, 3>, 4> grids{{{4, 1, 1}, {8, 2, 2}, {16, 3, 3}, {40, 6, 6}}};
  std::vector<Density> ds(grids.size());
  for (size_t i = 0; i < ds.size(); ++i) {
    ds[i].name = "bar" + std::to_string(i);
    ds[i].tet = box_mesh(1.0, 0.2, 0.2, grids[i]);
    Muscle axial, diagonal;
    axial.name = "axial";
    axial.anchors = {Vec3{0.0, 0.1, 0.1}, Vec3{1.0, 0.1, 0.1}};
    diagonal.name = "diagonal";
    diagonal.anchors = {Vec3{0.1, 0.0, 0.0}, Vec3{0.9, 0.2, 0.2}};
    ds[i].muscles = remap_muscles({axial, diagonal}, ds[i].tet);
  }
  ASSERT_GT(ds[3].tet.vertices.size(), static_cast<size_t>(kMaxNonlinearCalibrationVertices));
  ASSERT_LE(ds[2].tet.vertices.size(), static_cast<size_t>(kMaxNonlinearCalibrationVertices));
  const std::vector<Density> bars = ds;
  for (const Elasticity e : {Elasticity::Tet, Elasticity::NodalBlend}) {
  ds = bars;
  std::vector<Density> linear = ds, two = ds;
  const std::optional<MuscleCalibration> record = calibrate_muscles(ds, 1, CalibrationMethod::Nonlinear, e, kDefaultMuscleStrength);
  ASSERT_TRUE(record.has_value());
  EXPECT_EQ(record->elasticity, e);
  EXPECT_EQ(record->matched_strength, kDefaultMuscleStrength);
  calibrate_muscles(two, 2, CalibrationMethod::Nonlinear, e, kDefaultMuscleStrength);
  calibrate_muscles(linear, 1, CalibrationMethod::Linear, e);
  const double load = kDefaultMuscleStrength * kMuscleReferenceArea;
  std::array<double, 2> departure{0.0, 0.0};  // largest relative difference from the linear scale, per coarse bar
  for (size_t n = 0; n < kCalibrationPoissonRatios.size(); ++n) {
    const double nu = kCalibrationPoissonRatios[n];
    for (size_t k = 0; k < 2; ++k) {
      const std::string what = to_string(e) + " " + ds[0].muscles[k].name + " at nu " + std::to_string(nu);
      EXPECT_EQ(ds[3].muscles[k].strength_scale[n], 1.0) << what;
      const double match_scale = ds[2].muscles[k].strength_scale[n];
      EXPECT_EQ(match_scale, linear[2].muscles[k].strength_scale[n]) << what;
      EXPECT_NE(match_scale, 1.0) << what;
      const double target = muscle_contraction(ds[2].tet, {ds[2].muscles[k]}, nu, {match_scale * load}, e)[0];
      EXPECT_GT(target, 0.01) << what;
      for (size_t c = 0; c < 2; ++c) {
        const double s = ds[c].muscles[k].strength_scale[n];
        EXPECT_NEAR(muscle_contraction(ds[c].tet, {ds[c].muscles[k]}, nu, {s * load}, e)[0] / target, 1.0, 1e-5) << what << " " << c;
        departure[c] = std::max(departure[c], std::abs(s / linear[c].muscles[k].strength_scale[n] - 1.0));
        EXPECT_EQ(two[c].muscles[k].strength_scale[n], s) << what << " " << c;
      }
    }
  }
  // At these bars' 3-4% strain the meshes differ little; the diagonal muscle's scales move most
  // (measured: 3.1% and 2.3% at nu 0).
  for (size_t c = 0; c < 2; ++c) EXPECT_GT(departure[c], 0.01) << to_string(e) << " bar" << c;
  }
}

// Densities must carry the same muscles in the same order.
TEST(Calibration, MismatchedMusclesAreAnError) {
  std::vector<Density> ds(2);
  ds[0].name = "a";
  ds[1].name = "b";
  for (Density& d : ds) {
    d.tet = box_mesh(2.0, 0.1, 0.1, {10, 1, 1});
    d.muscles = axial_muscle(d.tet, 2.0);
  }
  ds[1].muscles[0].name = "other";
  try {
    calibrate_muscles(ds);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("density \"b\" has its muscles in a different order"), std::string::npos) << e.what();
  }
}

// A mesh in two pieces has no static solution for a load across them: an error naming the density.
TEST(Calibration, APiecewiseMeshIsAnError) {
  std::vector<Density> ds(1);
  ds[0].name = "split";
  TetMesh a = box_mesh(1.0, 0.1, 0.1, {5, 1, 1});
  const TetMesh b = box_mesh(1.0, 0.1, 0.1, {5, 1, 1});
  const int offset = static_cast<int>(a.vertices.size());
  for (Vec3 v : b.vertices) a.vertices.push_back(v + Vec3{1.5, 0, 0});
  for (auto t : b.tets) a.tets.push_back({t[0] + offset, t[1] + offset, t[2] + offset, t[3] + offset});
  ds[0].tet = a;
  ds[0].muscles = axial_muscle(a, 2.5);
  try {
    calibrate_muscles(ds);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("muscle calibration of density \"split\" at Poisson ratio 0: the mesh is not one connected piece"),
              std::string::npos)
        << e.what();
  }
}
