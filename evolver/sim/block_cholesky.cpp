#include "block_cholesky.h"

#include "simd.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace softgait::evolve::detail {
namespace {

// The factor keeps its blocks column-major with each column padded to 4 doubles (entry (i, j) at
// 4 j + i), so that a column is one 4-wide vector. Both code paths below do the same multiplies,
// adds and divides in the same order, so they give the same bits; this file is compiled with
// -ffp-contract=off (evolver/CMakeLists.txt), so neither is fused into multiply-adds.
constexpr int kStride = 12;

// d -= a b^T: column j of d loses (a_0 b_j0 + a_1 b_j1) + a_2 b_j2, a_k being a's columns.
void update_portable(double* d, const double* a, const double* b) {
  double r[kStride];
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) r[4 * j + i] = a[i] * b[j] + a[4 + i] * b[4 + j] + a[8 + i] * b[8 + j];
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) d[4 * j + i] -= r[4 * j + i];
}

// a = a d^-T (d lower triangular): solves x d^T = a, column by column.
void right_solve_portable(double* a, const double* d) {
  for (int i = 0; i < 3; ++i) {
    a[i] = a[i] / d[0];
    a[4 + i] = (a[4 + i] - a[i] * d[1]) / d[5];
    a[8 + i] = (a[8 + i] - a[i] * d[2] - a[4 + i] * d[6]) / d[10];
  }
}

bool pivot_factor(const double* a, double* l);

// The numeric factorisation's column loop, portable or AVX (the same operations in the same order).
// For column k: factor its pivot, solve its blocks against it, then for each block t (rows r_t)
// apply L(r_s, r_t) -= L_s L_t^T for s >= t. `dest` lists those destinations in that order (a
// negative entry -1 - o is offset o into the pivots). Each destination receives one update per
// column, so the order within a column does not change any sum: L_t's entries are broadcast once
// per t and reused for every s.
bool factor_columns_portable(int n, const int* col, const int* dest, double* l, double* dg) {
  for (int k = 0; k < n; ++k) {
    double pivot[kStride];
    if (!pivot_factor(dg + kStride * k, pivot)) return false;
    std::copy(pivot, pivot + kStride, dg + kStride * k);
    for (int s = col[k]; s < col[k + 1]; ++s) right_solve_portable(l + kStride * s, pivot);
    for (int t = col[k]; t < col[k + 1]; ++t)
      for (int s = t; s < col[k + 1]; ++s, ++dest) {
        const int d = *dest;
        update_portable(d >= 0 ? l + d : dg + (-1 - d), l + kStride * s, l + kStride * t);
      }
  }
  return true;
}

#ifdef SOFTGAIT_HAVE_AVX_PATH
using simd::load;
using simd::store;
using simd::v4d;

__attribute__((target("avx"))) bool factor_columns_avx(int n, const int* col, const int* dest, double* l,
                                                        double* dg) {
  for (int k = 0; k < n; ++k) {
    double pivot[kStride];
    if (!pivot_factor(dg + kStride * k, pivot)) return false;
    std::copy(pivot, pivot + kStride, dg + kStride * k);
    const double p0 = pivot[0], p1 = pivot[1], p2 = pivot[2], p5 = pivot[5], p6 = pivot[6], p10 = pivot[10];
    for (int s = col[k]; s < col[k + 1]; ++s) {
      // right_solve_portable's operations, a column of the block per vector
      double* a = l + kStride * s;
      const v4d c0 = load(a) / p0;
      const v4d c1 = (load(a + 4) - c0 * p1) / p5;
      const v4d c2 = (load(a + 8) - c0 * p2 - c1 * p6) / p10;
      store(a, c0);
      store(a + 4, c1);
      store(a + 8, c2);
    }
    for (int t = col[k]; t < col[k + 1]; ++t) {
      const double* b = l + kStride * t;
      const double b0 = b[0], b1 = b[1], b2 = b[2], b4 = b[4], b5 = b[5], b6 = b[6], b8 = b[8], b9 = b[9],
                   b10 = b[10];
      for (int s = t; s < col[k + 1]; ++s, ++dest) {
        // update_portable's operations: column j of d loses (a_0 b_j0 + a_1 b_j1) + a_2 b_j2
        const double* a = l + kStride * s;
        const int o = *dest;
        double* d = o >= 0 ? l + o : dg + (-1 - o);
        const v4d a0 = load(a), a1 = load(a + 4), a2 = load(a + 8);
        store(d, load(d) - ((a0 * b0 + a1 * b4) + a2 * b8));
        store(d + 4, load(d + 4) - ((a0 * b1 + a1 * b5) + a2 * b9));
        store(d + 8, load(d + 8) - ((a0 * b2 + a1 * b6) + a2 * b10));
      }
    }
  }
  return true;
}

// BlockCholesky::solve's two sweeps with a node's three values in one vector (work: 4 doubles per
// position, lane 3 unused): the forward sweep subtracts L_s v as (c_0 v_0 + c_1 v_1) + c_2 v_2 from
// L_s's columns c, the backward one L_s^T w as (r_0 w_0 + r_1 w_1) + r_2 w_2 from its rows r, the
// portable code's operations in its order. The rows are the columns transposed in registers, so
// that both sweeps stream the one factor (a transposed copy would double what the solves read;
// docs/performance.md).
__attribute__((target("avx"))) void solve_sweeps_avx(int n, const int* col, const int* rows, const double* l,
                                                     const double* dg, double* work) {
  for (int k = 0; k < n; ++k) {
    const double* d = dg + kStride * k;
    double* v = work + 4 * k;
    v[0] = v[0] / d[0];
    v[1] = (v[1] - d[1] * v[0]) / d[5];
    v[2] = (v[2] - d[2] * v[0] - d[6] * v[1]) / d[10];
    const double v0 = v[0], v1 = v[1], v2 = v[2];
    for (int s = col[k]; s < col[k + 1]; ++s) {
      const double* c = l + kStride * s;
      double* w = work + 4 * rows[s];
      store(w, load(w) - ((load(c) * v0 + load(c + 4) * v1) + load(c + 8) * v2));
    }
  }
  typedef long long v4i __attribute__((vector_size(32)));
  for (int k = n - 1; k >= 0; --k) {
    double* v = work + 4 * k;
    v4d acc = load(v);
    for (int s = col[k]; s < col[k + 1]; ++s) {
      const double* c = l + kStride * s;
      const double* w = work + 4 * rows[s];
      const v4d c0 = load(c), c1 = load(c + 4), c2 = load(c + 8);
      // r_j = (c0[j], c1[j], c2[j], c2[3]), by lo = (c0[0], c1[0], c0[2], c1[2]), hi the odd lanes
      const v4d lo = __builtin_shuffle(c0, c1, v4i{0, 4, 2, 6}), hi = __builtin_shuffle(c0, c1, v4i{1, 5, 3, 7});
      const v4d r0 = __builtin_shuffle(lo, c2, v4i{0, 1, 4, 7}), r1 = __builtin_shuffle(hi, c2, v4i{0, 1, 5, 7}),
                r2 = __builtin_shuffle(lo, c2, v4i{2, 3, 6, 7});
      acc = acc - ((r0 * w[0] + r1 * w[1]) + r2 * w[2]);
    }
    store(v, acc);
    const double* d = dg + kStride * k;
    v[2] = v[2] / d[10];
    v[1] = (v[1] - d[6] * v[2]) / d[5];
    v[0] = (v[0] - d[1] * v[1] - d[2] * v[2]) / d[0];
  }
}

#endif

// Lower Cholesky factor of a symmetric 3x3 pivot (its lower triangle read), both padded column-
// major; false if the pivot is not positive definite.
bool pivot_factor(const double* a, double* l) {
  std::fill(l, l + kStride, 0.0);
  if (!(a[0] > 0)) return false;
  l[0] = std::sqrt(a[0]);
  l[1] = a[1] / l[0];
  l[2] = a[2] / l[0];
  const double l11s = a[5] - l[1] * l[1];
  if (!(l11s > 0)) return false;
  l[5] = std::sqrt(l11s);
  l[6] = (a[6] - l[2] * l[1]) / l[5];
  const double l22s = a[10] - l[2] * l[2] - l[6] * l[6];
  if (!(l22s > 0)) return false;
  l[10] = std::sqrt(l22s);
  return true;
}

// A row-major input block into the padded column-major layout.
void put(double* dst, const Block& b) {
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) dst[4 * j + i] = b[3 * i + j];
    dst[4 * j + 3] = 0.0;
  }
}

}  // namespace

void BlockCholesky::analyze(int nodes, const int* offsets, const int* adjacency) {
  m_n = nodes;
  // Approximate minimum degree on the node graph (Eigen's AMD): order[k] is the k-th node eliminated.
  Eigen::SparseMatrix<double> pattern(nodes, nodes);
  std::vector<Eigen::Triplet<double>> entries;
  for (int i = 0; i < nodes; ++i)
    for (int k = offsets[i]; k < offsets[i + 1]; ++k) entries.emplace_back(i, adjacency[k], 1.0);
  pattern.setFromTriplets(entries.begin(), entries.end());
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
  Eigen::AMDOrdering<int> amd;
  amd(pattern, pinv);
  m_order.assign(pinv.indices().data(), pinv.indices().data() + nodes);
  m_pos.assign(nodes, 0);
  for (int k = 0; k < nodes; ++k) m_pos[m_order[k]] = k;

  // Symbolic elimination in that order: column k's rows are k's later neighbours in the filled graph.
  std::vector<std::vector<int>> later(nodes);
  for (int i = 0; i < nodes; ++i)
    for (int k = offsets[i]; k < offsets[i + 1]; ++k) {
      const int pi = m_pos[i], pj = m_pos[adjacency[k]];
      if (pi > pj) later[pj].push_back(pi);
    }
  m_col.assign(nodes + 1, 0);
  m_rows.clear();
  for (int k = 0; k < nodes; ++k) {
    std::vector<int>& rows = later[k];
    std::sort(rows.begin(), rows.end());
    rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
    m_col[k] = static_cast<int>(m_rows.size());
    m_rows.insert(m_rows.end(), rows.begin(), rows.end());
    // Eliminating k joins its later neighbours into a clique: column rows[0] inherits the rest.
    if (!rows.empty()) later[rows[0]].insert(later[rows[0]].end(), rows.begin() + 1, rows.end());
  }
  m_col[nodes] = static_cast<int>(m_rows.size());
  // Where each input block goes: slot of L, -1 - p for the diagonal of position p, else ignored.
  const int entries_count = offsets[nodes];
  m_source.assign(entries_count, kIgnored);
  for (int i = 0; i < nodes; ++i)
    for (int k = offsets[i]; k < offsets[i + 1]; ++k) {
      const int pi = m_pos[i], pj = m_pos[adjacency[k]];
      if (pi == pj) m_source[k] = -1 - pi;
      else if (pi > pj) m_source[k] = checked_slot(pi, pj);
    }
  m_updates = 0;
  for (int k = 0; k < nodes; ++k) {
    const long c = m_col[k + 1] - m_col[k];
    m_updates += c * (c + 1) / 2;
  }
  m_update_dest.clear();
  m_planned = false;
}

void BlockCholesky::plan() {
  // The updates of each column: for its slots t and s >= t (rows r_s >= r_t), L(r_s, r_t) -= L_s L_t^T,
  // destinations kept as offsets into m_l (a diagonal destination in m_d is marked negative).
  for (int k = 0; k < m_n; ++k)
    for (int t = m_col[k]; t < m_col[k + 1]; ++t)
      for (int s = t; s < m_col[k + 1]; ++s)
        m_update_dest.push_back(s == t ? -1 - kStride * m_rows[t] : kStride * checked_slot(m_rows[s], m_rows[t]));
  m_l.assign(kStride * m_rows.size(), 0.0);
  m_d.assign(kStride * static_cast<size_t>(m_n), 0.0);
  std::vector<char> filled(m_rows.size(), 0);
  for (const int s : m_source)
    if (s >= 0) filled[static_cast<size_t>(s)] = 1;
  m_fill_slots.clear();
  for (size_t s = 0; s < filled.size(); ++s)
    if (!filled[s]) m_fill_slots.push_back(static_cast<int>(s));
  m_planned = true;
}

int BlockCholesky::checked_slot(int row, int col) const {
  // The symbolic elimination puts every such block in the pattern; a miss would be a bug there,
  // and -1 would alias a pivot's code below.
  const int s = slot(row, col);
  if (s < 0) throw std::logic_error("BlockCholesky: block (" + std::to_string(row) + ", " + std::to_string(col) + ") missing from the pattern");
  return s;
}

int BlockCholesky::slot(int row, int col) const {
  const auto b = m_rows.begin() + m_col[col], e = m_rows.begin() + m_col[col + 1];
  const auto it = std::lower_bound(b, e, row);
  return (it != e && *it == row) ? static_cast<int>(it - m_rows.begin()) : -1;
}

bool BlockCholesky::factor(const std::vector<Block>& a, bool allow_simd) {
  for (size_t k = 0; k < m_source.size(); ++k) set_input(static_cast<int>(k), a[k]);
  return factor_inputs(allow_simd);
}

void BlockCholesky::set_input(int k, const Block& block) {
  if (!m_planned) plan();
  const int s = m_source[static_cast<size_t>(k)];
  if (s >= 0) put(&m_l[kStride * static_cast<size_t>(s)], block);
  else if (s != kIgnored) put(&m_d[kStride * static_cast<size_t>(-1 - s)], block);
}

bool BlockCholesky::factor_inputs(bool allow_simd) {
  if (!m_planned) plan();
  // Every pivot and every slot an input fills has been overwritten; only the fill-in starts at 0.
  for (const int s : m_fill_slots) std::fill_n(&m_l[kStride * static_cast<size_t>(s)], kStride, 0.0);
  const int* dest = m_update_dest.data();
  m_simd = allow_simd && simd::avx_available();
  m_factored = false;
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (m_simd) {
    if (!factor_columns_avx(m_n, m_col.data(), dest, m_l.data(), m_d.data())) return false;
    m_factored = true;
    return true;
  }
#endif
  m_factored = factor_columns_portable(m_n, m_col.data(), dest, m_l.data(), m_d.data());
  return m_factored;
}

void BlockCholesky::solve(const std::vector<double>& b, std::vector<double>& x) const {
  // A failed factorisation leaves the factor half overwritten: nothing to solve with.
  if (!m_factored) throw std::logic_error("BlockCholesky::solve: the last factorisation failed or none was made");
  // y = L^-1 P b, then z = L^-T y, x = P^T z; work in elimination positions.
#ifdef SOFTGAIT_HAVE_AVX_PATH
  if (m_simd) {
    std::vector<double>& w = m_work;
    w.assign(4 * static_cast<size_t>(m_n), 0.0);
    for (int k = 0; k < m_n; ++k)
      for (int c = 0; c < 3; ++c) w[4 * static_cast<size_t>(k) + c] = b[3 * static_cast<size_t>(m_order[k]) + c];
    solve_sweeps_avx(m_n, m_col.data(), m_rows.data(), m_l.data(), m_d.data(), w.data());
    x.resize(3 * static_cast<size_t>(m_n));
    for (int k = 0; k < m_n; ++k)
      for (int c = 0; c < 3; ++c) x[3 * static_cast<size_t>(m_order[k]) + c] = w[4 * static_cast<size_t>(k) + c];
    return;
  }
#endif
  std::vector<double>& y = m_work;
  y.resize(3 * static_cast<size_t>(m_n));
  for (int k = 0; k < m_n; ++k)
    for (int c = 0; c < 3; ++c) y[3 * k + c] = b[3 * static_cast<size_t>(m_order[k]) + c];
  for (int k = 0; k < m_n; ++k) {
    const double* d = &m_d[kStride * static_cast<size_t>(k)];
    double* v = &y[3 * k];
    v[0] = v[0] / d[0];
    v[1] = (v[1] - d[1] * v[0]) / d[5];
    v[2] = (v[2] - d[2] * v[0] - d[6] * v[1]) / d[10];
    for (int s = m_col[k]; s < m_col[k + 1]; ++s) {
      const double* l = &m_l[kStride * static_cast<size_t>(s)];
      double* w = &y[3 * m_rows[s]];
      w[0] -= l[0] * v[0] + l[4] * v[1] + l[8] * v[2];
      w[1] -= l[1] * v[0] + l[5] * v[1] + l[9] * v[2];
      w[2] -= l[2] * v[0] + l[6] * v[1] + l[10] * v[2];
    }
  }
  for (int k = m_n - 1; k >= 0; --k) {
    double* v = &y[3 * k];
    for (int s = m_col[k]; s < m_col[k + 1]; ++s) {
      const double* l = &m_l[kStride * static_cast<size_t>(s)];
      const double* w = &y[3 * m_rows[s]];
      v[0] -= l[0] * w[0] + l[1] * w[1] + l[2] * w[2];
      v[1] -= l[4] * w[0] + l[5] * w[1] + l[6] * w[2];
      v[2] -= l[8] * w[0] + l[9] * w[1] + l[10] * w[2];
    }
    const double* d = &m_d[kStride * static_cast<size_t>(k)];
    v[2] = v[2] / d[10];
    v[1] = (v[1] - d[6] * v[2]) / d[5];
    v[0] = (v[0] - d[1] * v[1] - d[2] * v[2]) / d[0];
  }
  x.resize(y.size());
  for (int k = 0; k < m_n; ++k)
    for (int c = 0; c < 3; ++c) x[3 * static_cast<size_t>(m_order[k]) + c] = y[3 * k + c];
}

bool BlockCholesky::simd_available() { return simd::avx_available(); }

}  // namespace softgait::evolve::detail
