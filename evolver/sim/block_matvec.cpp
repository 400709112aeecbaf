#include "block_matvec.h"

#include "simd.h"

#include <cstring>

namespace softgait::evolve::detail {
namespace {

// Row i's s = sum_k B_k x_adj[k], accumulated block by block, each block's row r as
// (b_r0 x + b_r1 y) + b_r2 z. Baseline x86-64 (SSE2) code.
inline void row_sum_portable(const BlockRows& rows, int i, const btAlignedObjectArray<btVector3>& x, double s[3]) {
  double sx = 0, sy = 0, sz = 0;
  for (int k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) {
    const auto& b = rows.blocks[k];
    const btVector3& v = x[rows.adjacency[k]];
    sx += b[at(0, 0)] * v.getX() + b[at(0, 1)] * v.getY() + b[at(0, 2)] * v.getZ();
    sy += b[at(1, 0)] * v.getX() + b[at(1, 1)] * v.getY() + b[at(1, 2)] * v.getZ();
    sz += b[at(2, 0)] * v.getX() + b[at(2, 1)] * v.getY() + b[at(2, 2)] * v.getZ();
  }
  s[0] = sx;
  s[1] = sy;
  s[2] = sz;
}

// y_i = m_i x_i + dt s_i.
void apply_portable(const BlockRows& rows, const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
                    btAlignedObjectArray<btVector3>& y) {
  for (int i = 0; i < rows.rows; ++i) {
    double s[3];
    row_sum_portable(rows, i, x, s);
    const btVector3& xi = x[i];
    y[i].setValue(mass[i] * xi.getX() + dt * s[0], mass[i] * xi.getY() + dt * s[1], mass[i] * xi.getZ() + dt * s[2]);
  }
}

#ifdef SOFTGAIT_HAVE_AVX_PATH
using simd::v4d;
// The same sums with the three rows in the lanes of one 4-wide vector (lane 3 is padding): a
// separate multiply and add per operation, as above, so every lane rounds exactly like the
// portable code. This file is compiled with -ffp-contract=off (evolver/CMakeLists.txt), so neither
// path is fused into multiply-adds even when the build enables FMA.

__attribute__((target("avx"))) inline v4d row_sum_avx(const BlockRows& rows, int i,
                                                       const btAlignedObjectArray<btVector3>& x) {
  v4d s = {0, 0, 0, 0};
  for (int k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) {
    const double* c = rows.blocks[k].data();
    const v4d c0 = simd::load(c), c1 = simd::load(c + 4), c2 = simd::load(c + 8);
    const btVector3& v = x[rows.adjacency[k]];
    v4d t = c0 * v.getX();
    t = t + c1 * v.getY();
    t = t + c2 * v.getZ();
    s = s + t;
  }
  return s;
}

__attribute__((target("avx"))) void apply_avx(const BlockRows& rows, const double* mass, double dt,
                                              const btAlignedObjectArray<btVector3>& x,
                                              btAlignedObjectArray<btVector3>& y) {
  for (int i = 0; i < rows.rows; ++i) {
    const v4d s = row_sum_avx(rows, i, x);
    const btVector3& xi = x[i];
    y[i].setValue(mass[i] * xi.getX() + dt * s[0], mass[i] * xi.getY() + dt * s[1], mass[i] * xi.getZ() + dt * s[2]);
  }
}

__attribute__((target("avx"))) void subtract_scaled_avx(const BlockRows& rows, double scale,
                                                        const btAlignedObjectArray<btVector3>& x,
                                                        btAlignedObjectArray<btVector3>& df) {
  for (int i = 0; i < rows.rows; ++i) {
    const v4d s = row_sum_avx(rows, i, x);
    df[i].setValue(df[i].getX() - scale * s[0], df[i].getY() - scale * s[1], df[i].getZ() - scale * s[2]);
  }
}
#endif

}  // namespace

bool MassDampingProduct::simd_available() { return simd::avx_available(); }

void MassDampingProduct::apply(const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
                               btAlignedObjectArray<btVector3>& y, bool allow_simd) const {
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (allow_simd && simd_available()) {
    apply_avx(m_rows, mass, dt, x, y);
    return;
  }
#endif
  (void)allow_simd;
  apply_portable(m_rows, mass, dt, x, y);
}

void subtract_scaled_product(const BlockRows& rows, double scale, const btAlignedObjectArray<btVector3>& x,
                             btAlignedObjectArray<btVector3>& df, bool allow_simd) {
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (allow_simd && MassDampingProduct::simd_available()) {
    subtract_scaled_avx(rows, scale, x, df);
    return;
  }
#endif
  (void)allow_simd;
  for (int i = 0; i < rows.rows; ++i) {
    double s[3];
    row_sum_portable(rows, i, x, s);
    df[i].setValue(df[i].getX() - scale * s[0], df[i].getY() - scale * s[1], df[i].getZ() - scale * s[2]);
  }
}

}  // namespace softgait::evolve::detail
