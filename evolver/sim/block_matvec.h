#pragma once
// Internal: the damping solve's matrix-vector product y = (M + dt C) x on 3x3 blocks (the caller
// applies the contact projection). Not a public header: it includes Bullet.
#include <LinearMath/btAlignedObjectArray.h>
#include <LinearMath/btVector3.h>

#include <array>
#include <vector>

namespace softgait::evolve::detail {

/// Rows of a block matrix on a node adjacency: row i's blocks are k in [offsets[i], offsets[i+1]),
/// block k multiplying x[adjacency[k]], each 3x3 row-major.
struct BlockRows {
  const int* offsets;
  const int* adjacency;
  const std::array<double, 9>* blocks;
  int rows;
};

/// y_i = m_i x_i + dt sum_k B_k x_adj[k] (no projection). Both code paths below do the same
/// floating-point operations in the same order, so they give the same bits; the AVX one is used
/// where the CPU has AVX.
class MassDampingProduct {
 public:
  /// Re-reads the blocks: call it after every change to them and before apply(). The AVX path
  /// works on a copy taken here, the portable one on the blocks themselves.
  void update(const BlockRows& rows);
  void apply(const double* mass, double dt, const btAlignedObjectArray<btVector3>& x,
             btAlignedObjectArray<btVector3>& y, bool allow_simd = true) const;
  /// True when apply() can take the AVX path on this CPU.
  static bool simd_available();

 private:
  BlockRows m_rows{};
  std::vector<double> m_columns;  ///< per block its three columns, each padded to 4 doubles
};

}  // namespace softgait::evolve::detail
