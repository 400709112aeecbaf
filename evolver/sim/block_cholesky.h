#pragma once
// Internal: a direct solve of the damping system on 3x3 blocks. Not a public header.
#include <array>
#include <cstddef>
#include <vector>

namespace softgait::evolve::detail {

using Block = std::array<double, 9>;  ///< 3x3, row-major

/// Cholesky factorisation L L^T of a symmetric positive definite block matrix on a fixed node
/// adjacency (compressed rows, every node its own neighbour, symmetric pattern), in a
/// fill-reducing node order computed once. The factor's pattern, and the order of every floating-
/// point operation, depend on the adjacency alone, so equal inputs give equal bits.
class BlockCholesky {
 public:
  /// Order the nodes (approximate minimum degree) and lay out the factor's pattern.
  void analyze(int nodes, const int* offsets, const int* adjacency);
  bool analyzed() const { return m_n > 0; }
  /// Blocks of the factor below the diagonal (the fill).
  long factor_blocks() const { return static_cast<long>(m_rows.size()); }
  /// 3x3 block updates (L_ij -= L_ik L_jk^T) of one factorisation: its cost.
  long factor_updates() const { return m_updates; }

  /// Factor A, given in the adjacency's layout (a[k] is the block of row i, column adjacency[k],
  /// for k in [offsets[i], offsets[i+1])); only the diagonal and the blocks whose row comes after
  /// the column in the elimination order are read (A is symmetric). Returns false when A is not
  /// positive definite (a pivot block is not).
  bool factor(const std::vector<Block>& a, bool allow_simd = true);
  /// The same in two parts, without an input array: set_input(k, a_k) for every k that reads(),
  /// then factor_inputs(). Blocks not read are ignored.
  void set_input(int k, const Block& block);
  bool factor_inputs(bool allow_simd = true);
  /// Whether factor() reads block k of the adjacency's layout (the diagonal, and the blocks below
  /// it in the elimination order); the others need not be filled in.
  bool reads(int k) const { return m_source[static_cast<std::size_t>(k)] != kIgnored; }
  /// x = A^-1 b for the last factor(), node vectors of 3 doubles each; throws std::logic_error
  /// when that factor() failed (or none was made).
  void solve(const std::vector<double>& b, std::vector<double>& x) const;
  /// True when factor() takes its AVX path on this CPU (the same bits as the portable one).
  static bool simd_available();

 private:
  void plan();  // the update lists, before the first factor()
  int slot(int row, int col) const;  // index in m_rows of (row, col), -1 if not in the pattern
  int checked_slot(int row, int col) const;  // slot(), throwing std::logic_error where it is -1

  static constexpr int kIgnored = -(1 << 30);
  long m_updates = 0;
  int m_n = 0;
  std::vector<int> m_order;   ///< elimination position -> node
  std::vector<int> m_pos;     ///< node -> elimination position
  std::vector<int> m_col;     ///< per position the start of its column in m_rows
  std::vector<int> m_rows;    ///< rows (positions) below the diagonal, ascending per column
  std::vector<int> m_source;  ///< per adjacency entry: the factor slot it fills, -1 if none
  // The destinations of one factorisation's Schur updates, in the order plan() describes, as
  // offsets into m_l (a negative destination -1 - o is offset o into m_d, a pivot).
  std::vector<int> m_update_dest;
  std::vector<int> m_fill_slots;  ///< slots of L no input block fills (zeroed before each factor)
  bool m_planned = false;
  std::vector<double> m_l;    ///< off-diagonal blocks of L (by slot), 12 doubles each (the .cpp's layout)
  std::vector<double> m_d;    ///< lower Cholesky factors of the pivots (by position), likewise
  bool m_simd = false;        ///< the last factor() took the AVX path, and solve() does
  bool m_factored = false;    ///< the last factor() succeeded
  mutable std::vector<double> m_work;  ///< solve()'s vector in elimination order (kept, not reallocated)
};

}  // namespace softgait::evolve::detail
