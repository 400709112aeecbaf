#include "block_matvec.h"

#include "simd.h"

#include <cstring>

namespace softgait::evolve::detail {
namespace {

// Row i: s = sum_k B_k x_adj[k] accumulated block by block, each block's row r as
// (b_r0 x + b_r1 y) + b_r2 z; then y_i = m_i x_i + dt s. Baseline x86-64 (SSE2) code.
void apply_portable(const BlockRows& rows, const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
                    btAlignedObjectArray<btVector3>& y) {
  for (int i = 0; i < rows.rows; ++i) {
    double sx = 0, sy = 0, sz = 0;
    for (int k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) {
      const auto& b = rows.blocks[k];
      const btVector3& v = x[rows.adjacency[k]];
      sx += b[0] * v.getX() + b[1] * v.getY() + b[2] * v.getZ();
      sy += b[3] * v.getX() + b[4] * v.getY() + b[5] * v.getZ();
      sz += b[6] * v.getX() + b[7] * v.getY() + b[8] * v.getZ();
    }
    const btVector3& xi = x[i];
    y[i].setValue(mass[i] * xi.getX() + dt * sx, mass[i] * xi.getY() + dt * sy, mass[i] * xi.getZ() + dt * sz);
  }
}

#ifdef SOFTGAIT_HAVE_AVX_PATH
using simd::v4d;
// The same sums with the three rows in the lanes of one 4-wide vector (lane 3 is padding): a
// separate multiply and add per operation, as above, so every lane rounds exactly like the
// portable code. This file is compiled with -ffp-contract=off (evolver/CMakeLists.txt), so neither
// path is fused into multiply-adds even when the build enables FMA.

__attribute__((target("avx"))) void apply_avx(const BlockRows& rows, const double* columns, const double* mass,
                                              double dt, const btAlignedObjectArray<btVector3>& x,
                                              btAlignedObjectArray<btVector3>& y) {
  for (int i = 0; i < rows.rows; ++i) {
    v4d s = {0, 0, 0, 0};
    for (int k = rows.offsets[i]; k < rows.offsets[i + 1]; ++k) {
      const double* c = columns + 12 * k;
      const v4d c0 = simd::load(c), c1 = simd::load(c + 4), c2 = simd::load(c + 8);
      const btVector3& v = x[rows.adjacency[k]];
      v4d t = c0 * v.getX();
      t = t + c1 * v.getY();
      t = t + c2 * v.getZ();
      s = s + t;
    }
    const btVector3& xi = x[i];
    y[i].setValue(mass[i] * xi.getX() + dt * s[0], mass[i] * xi.getY() + dt * s[1], mass[i] * xi.getZ() + dt * s[2]);
  }
}
#endif

}  // namespace

bool MassDampingProduct::simd_available() {
#ifdef SOFTGAIT_HAVE_AVX_PATH
  return simd::avx_available();
#else
  return false;
#endif
}

void MassDampingProduct::update(const BlockRows& rows) {
  m_rows = rows;
  if (!simd_available()) return;
  const int blocks = rows.rows > 0 ? rows.offsets[rows.rows] : 0;
  m_columns.resize(12 * static_cast<size_t>(blocks));
  for (int k = 0; k < blocks; ++k) {
    const auto& b = rows.blocks[k];
    double* c = m_columns.data() + 12 * k;
    for (int col = 0; col < 3; ++col) {
      c[4 * col + 0] = b[col];
      c[4 * col + 1] = b[3 + col];
      c[4 * col + 2] = b[6 + col];
      c[4 * col + 3] = 0.0;
    }
  }
}

void MassDampingProduct::apply(const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
                               btAlignedObjectArray<btVector3>& y, bool allow_simd) const {
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (allow_simd && simd_available()) {
    apply_avx(m_rows, m_columns.data(), mass, dt, x, y);
    return;
  }
#endif
  (void)allow_simd;
  apply_portable(m_rows, mass, dt, x, y);
}

}  // namespace softgait::evolve::detail
