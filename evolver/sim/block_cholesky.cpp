#include "block_cholesky.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>

namespace softgait::evolve::detail {
namespace {

// d -= a b^T for 3x3 row-major blocks (a and b read into registers first: they may be d).
inline void sub_abt(Block& d, const Block& a_in, const Block& b_in) {
  const Block a = a_in, b = b_in;
  Block r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[3 * i + j] = a[3 * i] * b[3 * j] + a[3 * i + 1] * b[3 * j + 1] + a[3 * i + 2] * b[3 * j + 2];
  for (int q = 0; q < 9; ++q) d[q] -= r[q];
}

// Lower Cholesky factor of a symmetric 3x3 block (its lower triangle read); false if not SPD.
inline bool chol3(const Block& a, Block& l) {
  l.fill(0.0);
  const double l00s = a[0];
  if (!(l00s > 0)) return false;
  l[0] = std::sqrt(l00s);
  l[3] = a[3] / l[0];
  l[6] = a[6] / l[0];
  const double l11s = a[4] - l[3] * l[3];
  if (!(l11s > 0)) return false;
  l[4] = std::sqrt(l11s);
  l[7] = (a[7] - l[6] * l[3]) / l[4];
  const double l22s = a[8] - l[6] * l[6] - l[7] * l[7];
  if (!(l22s > 0)) return false;
  l[8] = std::sqrt(l22s);
  return true;
}

// x = a d^-T in place (d lower triangular): solves x d^T = a row by row.
inline void right_solve_lt(Block& a, const Block& d) {
  for (int i = 0; i < 3; ++i) {
    double* r = &a[3 * i];
    r[0] = r[0] / d[0];
    r[1] = (r[1] - r[0] * d[3]) / d[4];
    r[2] = (r[2] - r[0] * d[6] - r[1] * d[7]) / d[8];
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
      else if (pi > pj) m_source[k] = slot(pi, pj);
    }
  m_updates = 0;
  for (int k = 0; k < nodes; ++k) {
    const long c = m_col[k + 1] - m_col[k];
    m_updates += c * (c + 1) / 2;
  }
  m_update_start.clear();
  m_update_dest.clear();
  m_update_a.clear();
  m_update_b.clear();
}

void BlockCholesky::plan() {
  // The updates of each column: for its slots s >= t (rows r_s >= r_t), L(r_s, r_t) -= L_s L_t^T.
  m_update_start.assign(m_n + 1, 0);
  for (int k = 0; k < m_n; ++k) {
    m_update_start[k] = static_cast<int>(m_update_dest.size());
    for (int t = m_col[k]; t < m_col[k + 1]; ++t)
      for (int s = t; s < m_col[k + 1]; ++s) {
        m_update_dest.push_back(s == t ? -1 - m_rows[t] : slot(m_rows[s], m_rows[t]));
        m_update_a.push_back(s);
        m_update_b.push_back(t);
      }
  }
  m_update_start[m_n] = static_cast<int>(m_update_dest.size());
  m_l.assign(m_rows.size(), Block{});
  m_d.assign(m_n, Block{});
}

int BlockCholesky::slot(int row, int col) const {
  const auto b = m_rows.begin() + m_col[col], e = m_rows.begin() + m_col[col + 1];
  const auto it = std::lower_bound(b, e, row);
  return (it != e && *it == row) ? static_cast<int>(it - m_rows.begin()) : -1;
}

bool BlockCholesky::factor(const std::vector<Block>& a) {
  if (m_update_start.empty()) plan();
  for (Block& b : m_l) b.fill(0.0);
  for (Block& b : m_d) b.fill(0.0);
  for (size_t k = 0; k < m_source.size(); ++k) {
    const int s = m_source[k];
    if (s >= 0) m_l[s] = a[k];
    else if (s != kIgnored) m_d[-1 - s] = a[k];
  }
  for (int k = 0; k < m_n; ++k) {
    Block pivot;
    if (!chol3(m_d[k], pivot)) return false;
    m_d[k] = pivot;
    for (int s = m_col[k]; s < m_col[k + 1]; ++s) right_solve_lt(m_l[s], pivot);
    for (int u = m_update_start[k]; u < m_update_start[k + 1]; ++u) {
      const int dest = m_update_dest[u];
      sub_abt(dest >= 0 ? m_l[dest] : m_d[-1 - dest], m_l[m_update_a[u]], m_l[m_update_b[u]]);
    }
  }
  return true;
}

void BlockCholesky::solve(const std::vector<double>& b, std::vector<double>& x) const {
  // y = L^-1 P b, then z = L^-T y, x = P^T z; work in elimination positions.
  std::vector<double> y(3 * static_cast<size_t>(m_n));
  for (int k = 0; k < m_n; ++k)
    for (int c = 0; c < 3; ++c) y[3 * k + c] = b[3 * static_cast<size_t>(m_order[k]) + c];
  for (int k = 0; k < m_n; ++k) {
    const Block& d = m_d[k];
    double* v = &y[3 * k];
    v[0] = v[0] / d[0];
    v[1] = (v[1] - d[3] * v[0]) / d[4];
    v[2] = (v[2] - d[6] * v[0] - d[7] * v[1]) / d[8];
    for (int s = m_col[k]; s < m_col[k + 1]; ++s) {
      const Block& l = m_l[s];
      double* w = &y[3 * m_rows[s]];
      w[0] -= l[0] * v[0] + l[1] * v[1] + l[2] * v[2];
      w[1] -= l[3] * v[0] + l[4] * v[1] + l[5] * v[2];
      w[2] -= l[6] * v[0] + l[7] * v[1] + l[8] * v[2];
    }
  }
  for (int k = m_n - 1; k >= 0; --k) {
    double* v = &y[3 * k];
    for (int s = m_col[k]; s < m_col[k + 1]; ++s) {
      const Block& l = m_l[s];
      const double* w = &y[3 * m_rows[s]];
      v[0] -= l[0] * w[0] + l[3] * w[1] + l[6] * w[2];
      v[1] -= l[1] * w[0] + l[4] * w[1] + l[7] * w[2];
      v[2] -= l[2] * w[0] + l[5] * w[1] + l[8] * w[2];
    }
    const Block& d = m_d[k];
    v[2] = v[2] / d[8];
    v[1] = (v[1] - d[7] * v[2]) / d[4];
    v[0] = (v[0] - d[3] * v[1] - d[6] * v[2]) / d[0];
  }
  x.resize(y.size());
  for (int k = 0; k < m_n; ++k)
    for (int c = 0; c < 3; ++c) x[3 * static_cast<size_t>(m_order[k]) + c] = y[3 * k + c];
}

}  // namespace softgait::evolve::detail
