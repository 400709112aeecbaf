#pragma once
// Internal: the damping solve's matrix-vector product y = (M + dt C) x on 3x3 blocks (the caller
// applies the contact projection). Not a public header: it includes Bullet.
#include <LinearMath/btAlignedObjectArray.h>
#include <LinearMath/btVector3.h>

#include <array>
#include <vector>

namespace softgait::evolve::detail {

/// A 3x3 block stored column-major with each column padded to 4 doubles (entry (r, c) at at(r, c);
/// the padding entries 3, 7 and 11 hold 0), so that a column is one 4-wide vector.
using PaddedBlock = std::array<double, 12>;
constexpr int at(int r, int c) { return 4 * c + r; }

/// Rows of a block matrix on a node adjacency: row i's blocks are k in [offsets[i], offsets[i+1]),
/// block k multiplying x[adjacency[k]].
struct BlockRows {
  const int* offsets;
  const int* adjacency;
  const PaddedBlock* blocks;
  int rows;
};

/// df_i -= scale * sum_k B_k x_adj[k]: the damping force's differential. The same sums as
/// MassDampingProduct's, on either path (the same bits).
void subtract_scaled_product(const BlockRows& rows, double scale, const btAlignedObjectArray<btVector3>& x,
                             btAlignedObjectArray<btVector3>& df, bool allow_simd = true);

/// y_i = m_i x_i + dt sum_k B_k x_adj[k] (no projection). Both code paths below do the same
/// floating-point operations in the same order, so they give the same bits; the AVX one is used
/// where the CPU has AVX.
class MassDampingProduct {
 public:
  /// The blocks apply() multiplies with (read in place, at every apply()).
  void update(const BlockRows& rows) { m_rows = rows; }
  void apply(const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
             btAlignedObjectArray<btVector3>& y, bool allow_simd = true) const;
  /// True when apply() can take the AVX path on this CPU.
  static bool simd_available();

 private:
  BlockRows m_rows{};
};

}  // namespace softgait::evolve::detail
