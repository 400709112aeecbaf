#include "softgait/author/calibration.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/CholmodSupport>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <mutex>
#include <new>
#include <string>
#include <utility>

#include "softgait/author/mirror.h"
#include "softgait/error.h"
#include "softgait/formats.h"
#include "softgait/neo_hookean.h"
#include "softgait/parallel.h"

namespace softgait::author {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// True when every vertex is reachable from vertex 0 through tets.
bool connected(const TetMesh& mesh) {
  std::vector<int> parent(mesh.vertices.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto root = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (const auto& t : mesh.tets)
    for (int a = 1; a < 4; ++a) parent[root(t[a])] = root(t[0]);
  for (size_t i = 1; i < parent.size(); ++i)
    if (root(static_cast<int>(i)) != root(0)) return false;
  return true;
}

// The evolver's stable Neo-Hookean solid (softgait/neo_hookean.h, its moduli those whose small
// strains have Young's modulus 1 and Poisson ratio nu), integrated over the mesh as the evolver
// integrates it (softgait/elasticity.h), on the free body. A muscle term is added by MuscleStatics;
// the elastic energy's gradient is the evolver's elastic force.
//
// The energy is a sum over elements: an element is a deformation gradient F = sum_j x_j g_j^T that
// is linear in the positions of its nodes, with a weight w (a volume) and a NeoHookeanTerm.
// Elasticity::Tet: one element per tet (its volume, the whole energy). Elasticity::NodalBlend: per
// tet its blend_per_tet term; per node n, on its volume-averaged F_n = sum_{t ∋ n} V_t F_t / (4 V_n)
// and V_n = sum_{t ∋ n} V_t / 4, its blend_per_node term.
class NeoHookeanStatics {
 public:
  NeoHookeanStatics(const TetMesh& mesh, double nu, Elasticity elasticity) {
    const NeoHookeanModuli moduli =
        stable_neo_hookean_moduli(1.0 / (2.0 * (1.0 + nu)), nu / ((1.0 + nu) * (1.0 - 2.0 * nu)));
    const bool nodal = elasticity == Elasticity::NodalBlend;
    const double a = kNodalDeviatoricFraction;
    m_terms[0] = nodal ? NeoHookeanTerm::blend_per_tet(moduli, a) : NeoHookeanTerm::whole(moduli);
    m_terms[1] = NeoHookeanTerm::blend_per_node(moduli, a);
    std::vector<double> node_volume(mesh.vertices.size(), 0.0);
    std::vector<std::vector<std::pair<int, Eigen::RowVector3d>>> node_terms(nodal ? mesh.vertices.size() : 0);
    for (const auto& tet : mesh.tets) {
      Eigen::Matrix3d dm;
      for (int c = 0; c < 3; ++c) {
        const Vec3 e = mesh.vertices[tet[c + 1]] - mesh.vertices[tet[0]];
        dm.col(c) << e.x, e.y, e.z;
      }
      const Eigen::Matrix3d inv = dm.inverse();
      Element el;
      el.grad.resize(4, 3);  // rows: shape-function gradients of the tet's four nodes
      el.grad.bottomRows<3>() = inv;
      el.grad.row(0) = -inv.colwise().sum();
      const double volume = dm.determinant() / 6.0;
      el.nodes.assign(tet.begin(), tet.end());
      el.weight = volume;
      if (nodal)
        for (int k = 0; k < 4; ++k) {
          node_volume[tet[k]] += volume / 4.0;
          for (int b = 0; b < 4; ++b) node_terms[tet[k]].emplace_back(tet[b], volume / 4.0 * el.grad.row(b));
        }
      m_elements.push_back(std::move(el));
    }
    for (size_t n = 0; n < node_terms.size(); ++n) {
      if (!(node_volume[n] > 0)) continue;
      auto& terms = node_terms[n];
      std::sort(terms.begin(), terms.end(), [](const auto& p, const auto& q) { return p.first < q.first; });
      Element el;
      for (const auto& [node, g] : terms)
        if (el.nodes.empty() || el.nodes.back() != node) el.nodes.push_back(node);
      el.grad = Eigen::MatrixX3d::Zero(static_cast<Eigen::Index>(el.nodes.size()), 3);
      size_t row = 0;
      for (const auto& [node, g] : terms) {
        while (el.nodes[row] != node) ++row;
        el.grad.row(static_cast<Eigen::Index>(row)) += g / node_volume[n];
      }
      el.weight = node_volume[n];
      el.at_node = true;
      m_elements.push_back(std::move(el));
    }
  }

  // Energy of the elastic body at x (3 per node), zero at rest, or +inf where an element is inverted.
  double elastic_energy(const Eigen::VectorXd& x) const {
    double e = 0;
    for (const Element& el : m_elements) {
      const Eigen::Matrix3d f = deformation(x, el);
      if (!(f.determinant() > 0)) return std::numeric_limits<double>::infinity();
      Vec3Of<double> fc[3];
      columns(f, fc);
      e += el.weight * neo_hookean_energy(m_terms[el.at_node], fc);
    }
    return e;
  }

  // Adds the elastic energy's gradient to `gradient` and the lower triangle of its Hessian to
  // `entries` (3 dofs per node, node-major).
  void add_derivatives(const Eigen::VectorXd& x, Eigen::VectorXd& gradient, std::vector<Eigen::Triplet<double>>& entries) const {
    for (const Element& el : m_elements) {
      const NeoHookeanTerm& term = m_terms[el.at_node];
      const auto& g = el.grad;
      const auto m = static_cast<Eigen::Index>(el.nodes.size());
      Vec3Of<double> f[3], pc[3];
      columns(deformation(x, el), f);
      neo_hookean_stress(term, f, pc);
      const Eigen::Matrix3d p = matrix(pc);
      for (Eigen::Index r = 0; r < m; ++r) gradient.segment<3>(3 * el.nodes[r]) += el.weight * p * g.row(r).transpose();
      // Hessian column by column: the change of every node's gradient for a unit move of node b along q.
      for (Eigen::Index b = 0; b < m; ++b)
        for (int q = 0; q < 3; ++q) {
          Vec3Of<double> df[3], dpc[3];
          columns(Eigen::Vector3d::Unit(q) * g.row(b), df);
          neo_hookean_stress_differential(term, f, df, dpc);
          const Eigen::Matrix3d dp = matrix(dpc);
          const int col = 3 * el.nodes[b] + q;
          for (Eigen::Index a = 0; a < m; ++a) {
            if (3 * el.nodes[a] + 2 < col) continue;
            const Eigen::Vector3d h = el.weight * dp * g.row(a).transpose();
            for (int r = 0; r < 3; ++r)
              if (3 * el.nodes[a] + r >= col) entries.emplace_back(3 * el.nodes[a] + r, col, h(r));
          }
        }
    }
  }

 private:
  struct Element {
    std::vector<int> nodes;
    Eigen::MatrixX3d grad;  // F = sum_r x_{nodes[r]} grad.row(r)
    double weight = 0;
    bool at_node = false;  // m_terms[at_node] is its term
  };

  static Eigen::Matrix3d deformation(const Eigen::VectorXd& x, const Element& el) {
    if (el.nodes.size() == 4) {  // a tet (or a node in one tet): the fixed-size product
      Eigen::Matrix<double, 3, 4> xs;
      for (int a = 0; a < 4; ++a) xs.col(a) = x.segment<3>(3 * el.nodes[a]);
      return xs * Eigen::Matrix<double, 4, 3>(el.grad);
    }
    Eigen::Matrix3d f = Eigen::Matrix3d::Zero();
    for (size_t r = 0; r < el.nodes.size(); ++r)
      f += x.segment<3>(3 * el.nodes[r]) * el.grad.row(static_cast<Eigen::Index>(r));
    return f;
  }
  static void columns(const Eigen::Matrix3d& m, Vec3Of<double> c[3]) {
    for (int j = 0; j < 3; ++j) c[j] = {m(0, j), m(1, j), m(2, j)};
  }
  static Eigen::Matrix3d matrix(const Vec3Of<double> c[3]) {
    Eigen::Matrix3d m;
    for (int j = 0; j < 3; ++j) m.col(j) << c[j].x, c[j].y, c[j].z;
    return m;
  }

  NeoHookeanTerm m_terms[2];  // per tet, per node
  std::vector<Element> m_elements;
};

// One half of the displacements of a mesh that is its own mirror image across a plane (mirror_map):
// those the mirror leaves as they are (symmetric) or reverses (antisymmetric). The stiffness of
// such a mesh does not couple the halves, so a static solve splits into one per half, each with
// about half the unknowns (and, a sparse factorisation's work growing about as the square of
// them, about a quarter of its work). An orthonormal basis Q of
// the half: per vertex pair (i, its image j > i) and direction c, (e_ic +- e_j R e_c) / sqrt(2)
// (R the reflection); per vertex on the plane, the two directions in it (symmetric) or its normal
// (antisymmetric).
class HalfBasis {
 public:
  HalfBasis(const std::vector<int>& image, const Plane& plane, bool symmetric) : m_of_dof(3 * image.size()) {
    const Vec3 n = plane.normal / norm(plane.normal);
    // Tangents of the plane: the axis least along n crossed with n, and n crossed with that (for an
    // axis-aligned plane, two axes exactly).
    Vec3 axis{1, 0, 0};
    if (std::abs(n.y) < std::abs(n.x)) axis = {0, 1, 0};
    if (std::abs(n.z) < std::min(std::abs(n.x), std::abs(n.y))) axis = {0, 0, 1};
    Vec3 t1 = cross(n, axis);
    t1 = t1 / norm(t1);
    const Vec3 t2 = cross(n, t1);
    const double nv[3] = {n.x, n.y, n.z};
    const double r = 1.0 / std::sqrt(2.0);
    for (size_t i = 0; i < image.size(); ++i) {
      const int j = image[i];
      if (j == static_cast<int>(i)) {
        const std::array<Vec3, 2> tangents{t1, t2};
        const size_t count = symmetric ? 2 : 1;
        for (size_t c = 0; c < count; ++c) {
          const Vec3 d = symmetric ? tangents[c] : n;
          add(3 * i + 0, d.x);
          add(3 * i + 1, d.y);
          add(3 * i + 2, d.z);
          ++m_columns;
        }
        continue;
      }
      if (j < static_cast<int>(i)) continue;  // the pair's columns were added at i = its image
      for (int c = 0; c < 3; ++c) {
        add(3 * i + c, r);
        for (int row = 0; row < 3; ++row) {  // R e_c = e_c - 2 n n_c
          const double reflected = (row == c ? 1.0 : 0.0) - 2.0 * nv[row] * nv[c];
          add(3 * static_cast<size_t>(j) + row, (symmetric ? r : -r) * reflected);
        }
        ++m_columns;
      }
    }
  }

  int columns() const { return m_columns; }

  // The lower triangle of Q^T K Q from K's. Q is orthonormal, so a uniform shift of K's diagonal
  // stays one.
  SparseMatrix restricted(const SparseMatrix& lower) const {
    std::vector<Eigen::Triplet<double>> out;
    out.reserve(static_cast<size_t>(lower.nonZeros()));
    for (Eigen::Index col = 0; col < lower.outerSize(); ++col)
      for (SparseMatrix::InnerIterator e(lower, col); e; ++e) {
        if (e.row() < e.col()) continue;
        const auto& rows = m_of_dof[static_cast<size_t>(e.row())];
        const auto& cols = m_of_dof[static_cast<size_t>(e.col())];
        const bool diagonal = e.row() == e.col();
        for (const auto& [a, qa] : rows)
          for (const auto& [b, qb] : cols) {
            const double v = qa * e.value() * qb;
            // An off-diagonal entry of K stands for itself and its transpose: on Q^T K Q's diagonal
            // both land, off it the one below the diagonal.
            if (a > b)
              out.emplace_back(a, b, v);
            else if (a < b) {
              if (!diagonal) out.emplace_back(b, a, v);
            } else
              out.emplace_back(a, a, diagonal ? v : 2.0 * v);
          }
      }
    SparseMatrix k(m_columns, m_columns);
    k.setFromTriplets(out.begin(), out.end());
    return k;
  }

  // Q^T f.
  Eigen::VectorXd restricted(const Eigen::VectorXd& f) const {
    Eigen::VectorXd out = Eigen::VectorXd::Zero(m_columns);
    for (size_t p = 0; p < m_of_dof.size(); ++p)
      for (const auto& [a, q] : m_of_dof[p]) out(a) += q * f(static_cast<Eigen::Index>(p));
    return out;
  }

 private:
  void add(size_t dof, double coefficient) {
    if (coefficient != 0) m_of_dof[dof].emplace_back(m_columns, coefficient);
  }
  std::vector<std::vector<std::pair<int, double>>> m_of_dof;  // per dof of the whole: (column, Q entry)
  int m_columns = 0;
};

// Lower triangle of the linear-elastic stiffness matrix at E = 1 (3 dofs per node, node-major): the
// Hessian at rest of NeoHookeanStatics, whose small-strain moduli are linear elasticity's. It is
// linear in the Lame parameters (lame_blend).
SparseMatrix elastic_lower(const TetMesh& mesh, double nu, Elasticity elasticity) {
  for (size_t t = 0; t < mesh.tets.size(); ++t) {
    const auto& tet = mesh.tets[t];
    const Vec3 x0 = mesh.vertices[tet[0]];
    const double det = dot(mesh.vertices[tet[1]] - x0, cross(mesh.vertices[tet[2]] - x0, mesh.vertices[tet[3]] - x0));
    if (!(det > 0))
      throw Error("muscle calibration: tet " + std::to_string(t) + " has volume " + std::to_string(det / 6) +
                  " (expected positive)");
  }
  const auto n = static_cast<Eigen::Index>(3 * mesh.vertices.size());
  Eigen::VectorXd rest(n), gradient = Eigen::VectorXd::Zero(n);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) rest.segment<3>(3 * i) << mesh.vertices[i].x, mesh.vertices[i].y, mesh.vertices[i].z;
  std::vector<Eigen::Triplet<double>> entries;
  NeoHookeanStatics(mesh, nu, elasticity).add_derivatives(rest, gradient, entries);
  SparseMatrix k(n, n);
  k.setFromTriplets(entries.begin(), entries.end());
  return k;
}

// `k` plus a uniform diagonal shift far below every elastic eigenvalue that makes the free body's
// matrix definite. A self-equilibrated load has no rigid-mode part, so with the shift its solution
// has none either and its elastic part is scaled by lambda / (lambda + shift) per mode: 1 to within
// 1e-9 here.
SparseMatrix shifted(SparseMatrix k) {
  const double shift = 1e-10 * k.diagonal().maxCoeff();
  for (Eigen::Index d = 0; d < k.rows(); ++d) k.coeffRef(d, d) += shift;
  return k;
}

// The stiffness at Poisson ratio nu (E = 1) as a * (the one at nu0) + b * (the one at nu1): at rest
// the energy's Hessian is linear in the shear modulus and Lame's lambda, each term's moduli being
// linear in them (softgait/neo_hookean.h), so one assembly at each of two ratios gives every other.
std::pair<double, double> lame_blend(double nu, double nu0, double nu1) {
  auto shear = [](double v) { return 1.0 / (2.0 * (1.0 + v)); };
  auto lambda = [](double v) { return v / ((1.0 + v) * (1.0 - 2.0 * v)); };
  const double det = shear(nu0) * lambda(nu1) - shear(nu1) * lambda(nu0);
  return {(shear(nu) * lambda(nu1) - shear(nu1) * lambda(nu)) / det,
          (shear(nu0) * lambda(nu) - shear(nu) * lambda(nu0)) / det};
}

// CHOLMOD's Cholesky factorisation LL^T (a matrix that is not positive definite fails it). On
// the densest meshes, whose factor under Elasticity::NodalBlend holds tens of millions of entries,
// its supernodal kernels (dense, on ATLAS's BLAS) take a fraction of a simplicial factorisation's
// time; below kSupernodalUnknowns (the Newton solves on `low` and `medlow` of the shipped robot)
// the simplicial one is faster.
using Cholesky = Eigen::CholmodDecomposition<SparseMatrix, Eigen::Lower>;
constexpr Eigen::Index kSupernodalUnknowns = 2000;

// CHOLMOD's ordering may call METIS, which keeps its random state in a global (reseeded on each
// call): one analysis at a time keeps the ordering, and so the bits, independent of the threads.
void analyze_alone(Cholesky& llt, const SparseMatrix& k) {
  static std::mutex analysis;
  const std::lock_guard<std::mutex> lock(analysis);
  llt.setMode(k.rows() >= kSupernodalUnknowns ? Eigen::CholmodSupernodalLLt : Eigen::CholmodSimplicialLLt);
  llt.cholmod().print = 0;  // a failure is reported by the caller, as an Error
  llt.analyzePattern(k);
}

// Static equilibria of one mesh's muscles, one muscle pulling at a time (NeoHookeanStatics).
class MuscleStatics {
 public:
  MuscleStatics(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu, Elasticity elasticity)
      : m_statics(mesh, nu, elasticity), m_rest(3 * mesh.vertices.size()) {
    for (size_t i = 0; i < mesh.vertices.size(); ++i) m_rest.segment<3>(3 * i) << mesh.vertices[i].x, mesh.vertices[i].y, mesh.vertices[i].z;
    const std::vector<double> volumes = lumped_volumes(mesh);
    for (const Muscle& m : muscles) m_ends.push_back(muscle_ends(mesh.vertices, volumes, m, kMuscleRadius));
    m_names.reserve(muscles.size());
    for (const Muscle& m : muscles) m_names.push_back(m.name);
    m_size = bounding_box(mesh.vertices).diagonal();
  }

  const std::string& name(size_t k) const { return m_names[k]; }

  // Relative shortening of muscle k's end-centroid distance at equilibrium under a pull of `load`
  // (N at Young's modulus 1). `x` is the start (the rest shape when empty) and receives the
  // equilibrium, so a search over loads can start each solve from the last one.
  double contraction(size_t k, double load, Eigen::VectorXd& x) {
    if (x.size() == 0) x = m_rest;
    const double rest = length(k, m_rest);
    const auto n = static_cast<Eigen::Index>(m_rest.size());
    std::vector<Eigen::Triplet<double>> entries;
    for (int it = 0; it < kMaxNewtonIterations; ++it) {
      Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
      entries.clear();
      m_statics.add_derivatives(x, g, entries);
      add_muscle_derivatives(k, load, x, g, entries);
      double largest = 0;
      for (const auto& e : entries)
        if (e.row() == e.col()) largest = std::max(largest, std::abs(e.value()));
      const size_t unshifted = entries.size();
      // The free body's energy is flat along rigid motions: a tiny uniform shift makes the Newton
      // matrix definite at a minimum without changing its elastic steps. Where the matrix is not
      // definite (away from the minimum, or at a saddle), a larger shift (Levenberg-Marquardt).
      Eigen::VectorXd dx;
      bool definite = false;
      double shift = 1e-9 * largest;
      for (int tries = 0; tries < 6 && !definite; ++tries, shift *= 100.0) {
        entries.resize(unshifted);
        for (Eigen::Index d = 0; d < n; ++d) entries.emplace_back(d, d, shift);
        Eigen::SparseMatrix<double> h(n, n);
        h.setFromTriplets(entries.begin(), entries.end());
        if (m_pattern_of != k) {
          analyze_alone(m_llt, h);  // the muscle's own terms make each muscle's pattern its own
          m_pattern_of = k;
        }
        if (m_llt.cholmod().status == CHOLMOD_OUT_OF_MEMORY) throw std::bad_alloc();
        m_llt.factorize(h);  // not definite: info() is NumericalIssue
        if (m_llt.cholmod().status == CHOLMOD_OUT_OF_MEMORY) throw std::bad_alloc();
        definite = m_llt.info() == Eigen::Success;
        if (definite) {
          dx = -m_llt.solve(g);
          // Converged, at a minimum: the forces balance to 1e-12 of the pull, or to 1e-14 of the
          // elastic force of a unit strain (near rest the rounding of the stress, a difference of
          // two terms of the order of the modulus, leaves about 1e-17). A step length would not do:
          // the rounding's rigid-motion part, divided by the shift, moves the body about 1e-10 m.
          if (tries == 0 && g.lpNorm<Eigen::Infinity>() <= 1e-12 * load + 1e-14 * largest * m_size)
            return (rest - length(k, x)) / rest;
        }
      }
      if (!definite) dx = -g / largest;
      if (!dx.allFinite()) break;
      // Close to the minimum the energy's decrease is below its rounding: take Newton's step.
      double t = 1.0;
      if (!(definite && dx.lpNorm<Eigen::Infinity>() < 1e-7 * m_size)) {
        const double e0 = energy(k, load, x), slope = g.dot(dx);
        int halving = 0;
        for (; halving < 50 && !(energy(k, load, x + t * dx) <= e0 + 1e-4 * t * slope); ++halving) t *= 0.5;
        if (halving == 50) break;
      }
      x += t * dx;
    }
    throw Error("muscle calibration: the static solve of muscle \"" + m_names[k] + "\" did not converge (does the body buckle " +
                "under it? a smaller \"match_strength\" in the spec's muscles or --match-strength matches at a weaker pull; " +
                "\"calibration\": \"linear\" or --calibration linear skips the nonlinear solve)");
  }

 private:
  static constexpr int kMaxNewtonIterations = 200;

  Eigen::Vector3d centroid(size_t k, int e, const Eigen::VectorXd& x) const {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    const MuscleEnd& end = m_ends[k][e];
    for (size_t j = 0; j < end.nodes.size(); ++j) c += end.weights[j] * x.segment<3>(3 * end.nodes[j]);
    return c;
  }
  double length(size_t k, const Eigen::VectorXd& x) const { return (centroid(k, 1, x) - centroid(k, 0, x)).norm(); }
  double energy(size_t k, double load, const Eigen::VectorXd& x) const {
    return m_statics.elastic_energy(x) + load * length(k, x);
  }
  // The muscle term load * |c1 - c0|: its gradient, and the lower triangle of its Hessian
  // load / |c1 - c0| (I - u u^T) s_i w_i s_j w_j over the end nodes (s = -1 on end 0, +1 on end 1).
  void add_muscle_derivatives(size_t k, double load, const Eigen::VectorXd& x, Eigen::VectorXd& g,
                              std::vector<Eigen::Triplet<double>>& entries) const {
    const Eigen::Vector3d d = centroid(k, 1, x) - centroid(k, 0, x);
    const double len = d.norm();
    const Eigen::Vector3d u = d / len;
    const Eigen::Matrix3d p = load / len * (Eigen::Matrix3d::Identity() - u * u.transpose());
    std::vector<std::pair<int, double>> nodes;  // node, signed weight
    for (int e = 0; e < 2; ++e) {
      const MuscleEnd& end = m_ends[k][e];
      for (size_t j = 0; j < end.nodes.size(); ++j) nodes.emplace_back(end.nodes[j], (e == 0 ? -1.0 : 1.0) * end.weights[j]);
    }
    for (const auto& [i, wi] : nodes) {
      g.segment<3>(3 * i) += wi * load * u;
      for (const auto& [j, wj] : nodes)
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c)
            if (3 * i + r >= 3 * j + c) entries.emplace_back(3 * i + r, 3 * j + c, wi * wj * p(r, c));
    }
  }

  NeoHookeanStatics m_statics;
  Eigen::VectorXd m_rest;
  std::vector<std::array<MuscleEnd, 2>> m_ends;
  std::vector<std::string> m_names;
  double m_size = 1;
  Cholesky m_llt;
  size_t m_pattern_of = static_cast<size_t>(-1);  // the muscle whose pattern m_llt has analysed
};

}  // namespace

std::optional<CalibrationMethod> calibration_method(const std::string& name) {
  if (name == "nonlinear") return CalibrationMethod::Nonlinear;
  if (name == "linear") return CalibrationMethod::Linear;
  return std::nullopt;
}

std::vector<double> muscle_contraction(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu,
                                       const std::vector<double>& load, Elasticity elasticity) {
  if (load.size() != muscles.size()) throw Error("muscle calibration: expected one load per muscle");
  MuscleStatics statics(mesh, muscles, nu, elasticity);
  std::vector<double> out;
  for (size_t k = 0; k < muscles.size(); ++k) {
    Eigen::VectorXd x;
    out.push_back(statics.contraction(k, load[k], x));
  }
  return out;
}

namespace {

// A muscle's unit pull on a mesh: its ends (muscle_ends), +u on end 0 and -u on end 1 by weight (u
// from end 0's centroid to end 1's), and the distance between the two centroids. One per muscle
// and mesh, whatever the Poisson ratio or half.
struct UnitPull {
  std::array<MuscleEnd, 2> ends;
  Eigen::VectorXd force;
  double length = 0;
};

std::vector<UnitPull> unit_pulls(const TetMesh& mesh, const std::vector<Muscle>& muscles) {
  const std::vector<double> volumes = lumped_volumes(mesh);
  std::vector<UnitPull> out;
  for (const Muscle& m : muscles) {
    UnitPull pull;
    pull.ends = muscle_ends(mesh.vertices, volumes, m, kMuscleRadius);
    const auto& ends = pull.ends;
    const Vec3 c0 = end_centroid(ends[0], mesh.vertices), c1 = end_centroid(ends[1], mesh.vertices);
    pull.length = norm(c1 - c0);
    if (!(pull.length > 0)) throw Error("muscle calibration: muscle \"" + m.name + "\" has two ends with the same centre");
    const Vec3 u = (c1 - c0) / pull.length;
    pull.force = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(3 * mesh.vertices.size()));
    for (int e = 0; e < 2; ++e)
      for (size_t j = 0; j < ends[e].nodes.size(); ++j) {
        const double s = (e == 0 ? 1.0 : -1.0) * ends[e].weights[j];
        const int v = ends[e].nodes[j];
        pull.force(3 * v) += s * u.x;
        pull.force(3 * v + 1) += s * u.y;
        pull.force(3 * v + 2) += s * u.z;
      }
    out.push_back(std::move(pull));
  }
  return out;
}

// Per muscle f^T K^-1 f of its unit pull f (the shortening of its end centroids' distance at the
// static equilibrium, times nothing: the strain is this over the length), on the whole mesh or,
// with `half`, on that half of a mirror-symmetric mesh's displacements (the two halves' sum is the
// whole's).
// `stiffness`: the mesh's shifted elastic_lower.
std::vector<double> pull_work(const std::vector<UnitPull>& pulls, const std::vector<Muscle>& muscles, double nu,
                              const SparseMatrix& stiffness, const HalfBasis* half) {
  const SparseMatrix restricted = half ? half->restricted(stiffness) : SparseMatrix();
  const SparseMatrix& k = half ? restricted : stiffness;
  Cholesky llt;
  // CHOLMOD reports running out of memory in its status (and leaves no factor to use).
  auto check_memory = [&] {
    if (llt.cholmod().status == CHOLMOD_OUT_OF_MEMORY) throw std::bad_alloc();
  };
  analyze_alone(llt, k);
  check_memory();
  const bool analysed = llt.cholmod().status >= CHOLMOD_OK;
  if (analysed) {
    llt.factorize(k);
    check_memory();
  }
  if (!analysed || llt.cholmod().status < CHOLMOD_OK || llt.info() != Eigen::Success)
    throw Error("muscle calibration: the stiffness matrix at Poisson ratio " + format_double(nu) + " could not be factored");
  std::vector<double> out;
  out.reserve(muscles.size());
  for (size_t m = 0; m < muscles.size(); ++m) {
    const Eigen::VectorXd f = half ? half->restricted(pulls[m].force) : pulls[m].force;
    const Eigen::VectorXd x = llt.solve(f);
    check_memory();
    if (llt.info() != Eigen::Success)
      throw Error("muscle calibration: the static solve of muscle \"" + muscles[m].name + "\" failed at Poisson ratio " +
                  format_double(nu));
    out.push_back(f.dot(x));
  }
  return out;
}

// elastic_lower of a mesh the calibration accepts: not larger than kMaxCalibrationVertices, one
// connected piece.
SparseMatrix checked_elastic(const TetMesh& mesh, double nu, Elasticity elasticity) {
  if (mesh.vertices.size() > static_cast<size_t>(kMaxCalibrationVertices))
    throw Error("muscle calibration: the mesh has " + std::to_string(mesh.vertices.size()) +
                " vertices (expected at most " + std::to_string(kMaxCalibrationVertices) +
                ": its static solve grows about as vertices^2.2; use fewer vertices for this density)");
  // In pieces, a load across two of them has no static solution (it would read as a huge strain).
  if (!connected(mesh)) throw Error("muscle calibration: the mesh is not one connected piece (expected one body)");
  return elastic_lower(mesh, nu, elasticity);
}

// The static strains of `muscles` from their pull_work (summed over the halves).
std::vector<double> strains(const std::vector<UnitPull>& pulls, const std::vector<Muscle>& muscles,
                            const std::vector<double>& work) {
  std::vector<double> out;
  for (size_t m = 0; m < muscles.size(); ++m) {
    const double strain = work[m] / pulls[m].length;
    if (!(strain > 0) || !std::isfinite(strain))
      throw Error("muscle calibration: muscle \"" + muscles[m].name + "\" does not shorten under its own pull (static strain " +
                  std::to_string(strain) + ")");
    out.push_back(strain);
  }
  return out;
}

}  // namespace

std::vector<double> muscle_compliance(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu,
                                      Elasticity elasticity, const std::optional<Plane>& mirror) {
  const SparseMatrix k = shifted(checked_elastic(mesh, nu, elasticity));
  const std::optional<std::vector<int>> image = mirror ? mirror_map(mesh.vertices, *mirror) : std::nullopt;
  const std::vector<UnitPull> pulls = unit_pulls(mesh, muscles);
  if (!image) return strains(pulls, muscles, pull_work(pulls, muscles, nu, k, nullptr));
  std::vector<double> work(muscles.size(), 0.0);
  for (const bool symmetric : {true, false}) {
    const HalfBasis half(*image, *mirror, symmetric);
    const std::vector<double> part = pull_work(pulls, muscles, nu, k, &half);
    for (size_t m = 0; m < work.size(); ++m) work[m] += part[m];
  }
  return strains(pulls, muscles, work);
}

namespace {

// Runs task(0) .. task(count - 1) on up to `threads` threads (0: every usable CPU), the lower
// numbers first (softgait/parallel.h). A task's exception becomes an Error prefixed with where(t);
// the first failing task's wins, so the message does not depend on the number of threads.
void run_tasks(size_t count, int threads, const std::function<void(size_t)>& task,
               const std::function<std::string(size_t)>& where) {
  parallel_for(count, threads, [&](size_t t) {
    try {
      task(t);
    } catch (const std::bad_alloc&) {
      throw Error(where(t) + "out of memory in the static solve (expected fewer vertices)");
    } catch (const std::exception& e) {
      const std::string what = e.what(), prefix = "muscle calibration: ";
      throw Error(where(t) + (what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what));
    }
  });
}

// Relative accuracy of a matched contraction; the static solves are accurate to about 1e-9.
constexpr double kMatchTolerance = 1e-6;

// Finds the scale s at which muscle k contracts `target` on `statics` under s * load, from the
// guess s0 (the linear calibration's), by the secant method.
double matching_scale(MuscleStatics& statics, size_t k, double load, double target, double s0,
                      const std::string& match_name) {
  auto fail = [&] {
    throw Error("muscle calibration: muscle \"" + statics.name(k) + "\": no load found that contracts it by " +
                format_double(target) + " (its contraction on \"" + match_name +
                "\"; --calibration linear or \"calibration\": \"linear\" skips the nonlinear match)");
  };
  // Each new scale stays within a factor of 2 of the last (a contraction grows with the load).
  auto guarded = [](double next, double last) { return std::isfinite(next) ? std::clamp(next, 0.5 * last, 2.0 * last) : last; };
  Eigen::VectorXd x;
  double c0 = statics.contraction(k, s0 * load, x);
  if (!(c0 > 0)) fail();
  double s1 = guarded(s0 * target / c0, s0);
  for (int it = 0; it < 30; ++it) {
    const double c1 = statics.contraction(k, s1 * load, x);
    if (!(c1 > 0)) fail();
    if (std::abs(c1 / target - 1.0) < kMatchTolerance) return s1;
    const double secant = c1 != c0 ? s1 - (c1 - target) * (s1 - s0) / (c1 - c0) : s1 * target / c1;
    const double s2 = guarded(secant > 0 ? secant : s1 * target / c1, s1);
    s0 = s1;
    c0 = c1;
    s1 = s2;
  }
  fail();
  return s1;
}

}  // namespace

namespace {

// Per muscle (its unit_pulls on a mesh), the first muscle whose ends are its ends' mirror images
// under `image` (mirror_map), node for node with equal weights (either end first): by symmetry it
// has the same scales. Itself when there is none.
std::vector<size_t> mirror_originals(const std::vector<UnitPull>& pulls, const std::vector<int>& image) {
  auto mirrored = [&](const MuscleEnd& a) {
    std::vector<std::pair<int, double>> out;
    for (size_t j = 0; j < a.nodes.size(); ++j) out.emplace_back(image[static_cast<size_t>(a.nodes[j])], a.weights[j]);
    std::sort(out.begin(), out.end());
    return out;
  };
  auto same = [](const std::vector<std::pair<int, double>>& a, const MuscleEnd& b) {
    if (a.size() != b.nodes.size()) return false;
    for (size_t j = 0; j < a.size(); ++j)
      if (a[j].first != b.nodes[j] || !(std::abs(a[j].second - b.weights[j]) <= 1e-12)) return false;
    return true;
  };
  std::vector<size_t> out(pulls.size());
  for (size_t k = 0; k < pulls.size(); ++k) {
    out[k] = k;
    const auto& ends = pulls[k].ends;
    for (size_t j = 0; j < k && out[k] == k; ++j) {
      if (out[j] != j) continue;
      const auto e0 = mirrored(pulls[j].ends[0]), e1 = mirrored(pulls[j].ends[1]);
      if ((same(e0, ends[0]) && same(e1, ends[1])) || (same(e0, ends[1]) && same(e1, ends[0]))) out[k] = j;
    }
  }
  return out;
}

}  // namespace

std::optional<MuscleCalibration> calibrate_muscles(std::vector<Density>& densities, int threads,
                                                  CalibrationMethod method, Elasticity elasticity,
                                                  std::optional<double> strength, const std::optional<Plane>& mirror) {
  const double match_strength = strength ? *strength : default_match_strength(elasticity);
  if (!(match_strength > 0) || !std::isfinite(match_strength))
    throw Error("muscle calibration: match strength " + format_double(match_strength) + " (expected a positive number)");
  if (densities.empty() || densities.front().muscles.empty()) return std::nullopt;
  const size_t nm = densities.front().muscles.size();
  for (const Density& d : densities) {
    if (d.muscles.size() != nm) throw Error("muscle calibration: density \"" + d.name + "\" has a different number of muscles");
    for (size_t k = 0; k < nm; ++k)
      if (d.muscles[k].name != densities.front().muscles[k].name)
        throw Error("muscle calibration: density \"" + d.name + "\" has its muscles in a different order");
  }
  // The reference: the density with the most vertices (the first of them on a tie).
  const size_t nd = densities.size(), nn = kCalibrationPoissonRatios.size();
  size_t ref = 0;
  for (size_t d = 1; d < nd; ++d)
    if (densities[d].tet.vertices.size() > densities[ref].tet.vertices.size()) ref = d;
  MuscleCalibration record;
  record.method = method == CalibrationMethod::Linear ? "linear" : "nonlinear";
  record.reference = densities[ref].name;
  record.elasticity = elasticity;
  auto where = [&](size_t d, size_t n) {
    return "muscle calibration of density \"" + densities[d].name + "\" at Poisson ratio " +
           format_double(kCalibrationPoissonRatios[n]) + ": ";
  };
  // Linear, in two rounds of tasks: per density the stiffness at the first two Poisson ratios
  // (the others are their lame_blend), then the solves per density, Poisson ratio and half (the
  // whole mesh where it has none), the reference's (the most costly) first in both. The halves'
  // work is summed in their order.
  static_assert(kCalibrationPoissonRatios.size() >= 2);
  std::vector<size_t> by_cost;  // densities, the reference first
  for (size_t o = 0; o < nd; ++o) by_cost.push_back(o == 0 ? ref : (o <= ref ? o - 1 : o));
  std::vector<SparseMatrix> base(nd * 2);
  run_tasks(
      nd * 2, threads,
      [&](size_t t) {
        const size_t d = by_cost[t / 2], n = t % 2;
        base[d * 2 + n] = checked_elastic(densities[d].tet, kCalibrationPoissonRatios[n], elasticity);
      },
      [&](size_t t) { return where(by_cost[t / 2], t % 2); });
  // Per density its muscles' unit pulls and, where it is its own mirror image across `mirror`, its
  // halves and per muscle the one whose scales it takes (mirror_originals; itself if none).
  std::vector<std::vector<UnitPull>> pulls(nd);
  run_tasks(
      nd, threads, [&](size_t d) { pulls[d] = unit_pulls(densities[d].tet, densities[d].muscles); },
      [&](size_t d) { return where(d, 0); });
  std::vector<std::vector<size_t>> original(nd, std::vector<size_t>(nm));
  std::vector<std::vector<HalfBasis>> halves(nd);
  for (size_t d = 0; d < nd; ++d) {
    for (size_t k = 0; k < nm; ++k) original[d][k] = k;
    const std::optional<std::vector<int>> image = mirror ? mirror_map(densities[d].tet.vertices, *mirror) : std::nullopt;
    if (!image) continue;
    original[d] = mirror_originals(pulls[d], *image);
    for (const bool symmetric : {true, false}) halves[d].emplace_back(*image, *mirror, symmetric);
  }
  auto stiffness = [&](size_t d, size_t n) {
    if (n < 2) return shifted(base[d * 2 + n]);
    const auto [a, b] = lame_blend(kCalibrationPoissonRatios[n], kCalibrationPoissonRatios[0], kCalibrationPoissonRatios[1]);
    return shifted(a * base[d * 2] + b * base[d * 2 + 1]);
  };
  struct Part {
    size_t density, ratio, half;  // half: an index into halves[density], or 0 for the whole mesh
  };
  std::vector<Part> parts;
  for (const size_t d : by_cost)
    for (size_t n = 0; n < nn; ++n)
      for (size_t h = 0; h < std::max<size_t>(1, halves[d].size()); ++h) parts.push_back({d, n, h});
  std::vector<std::vector<double>> work(parts.size());
  run_tasks(
      parts.size(), threads,
      [&](size_t t) {
        const Part& p = parts[t];
        const Density& d = densities[p.density];
        const HalfBasis* half = halves[p.density].empty() ? nullptr : &halves[p.density][p.half];
        work[t] = pull_work(pulls[p.density], d.muscles, kCalibrationPoissonRatios[p.ratio], stiffness(p.density, p.ratio), half);
      },
      [&](size_t t) { return where(parts[t].density, parts[t].ratio); });
  base = {};
  std::vector<std::vector<double>> summed(nd * nn, std::vector<double>(nm, 0.0)), compliance(nd * nn);
  for (size_t t = 0; t < parts.size(); ++t)
    for (size_t k = 0; k < nm; ++k) summed[parts[t].density * nn + parts[t].ratio][k] += work[t][k];
  run_tasks(
      nd * nn, threads,
      [&](size_t t) { compliance[t] = strains(pulls[t / nn], densities[t / nn].muscles, summed[t]); },
      [&](size_t t) { return where(t / nn, t % nn); });
  for (size_t d = 0; d < nd; ++d)
    for (size_t k = 0; k < nm; ++k)
      for (size_t n = 0; n < nn; ++n)
        densities[d].muscles[k].strength_scale[n] =
            d == ref ? 1.0 : compliance[ref * nn + n][k] / compliance[d * nn + n][k];
  // A mirrored muscle takes its original's scales: equal but for rounding, and so a gait and its
  // mirror image pull with mirrored forces to the last bit.
  auto copy_mirrored = [&] {
    for (size_t d = 0; d < nd; ++d)
      for (size_t k = 0; k < nm; ++k)
        if (original[d][k] != k) densities[d].muscles[k].strength_scale = densities[d].muscles[original[d][k]].strength_scale;
  };
  copy_mirrored();
  if (method == CalibrationMethod::Linear) return record;

  // Nonlinear: the densest mesh the static solve affords is matched to the densest mesh linearly
  // (above); every coarser one is matched to it at the default muscle strength. A mirrored muscle
  // is not solved: it takes its original's scales.
  size_t match = nd;
  for (size_t d = 0; d < nd; ++d)
    if (densities[d].tet.vertices.size() <= static_cast<size_t>(kMaxNonlinearCalibrationVertices) &&
        (match == nd || densities[d].tet.vertices.size() > densities[match].tet.vertices.size()))
      match = d;
  if (match == nd) return record;
  std::vector<size_t> coarser;
  for (size_t d = 0; d < nd; ++d)
    if (densities[d].tet.vertices.size() < densities[match].tet.vertices.size()) coarser.push_back(d);
  if (coarser.empty()) return record;
  const double load = match_strength * kMuscleReferenceArea;  // N at Young's modulus 1
  std::vector<size_t> solved;  // the match mesh's muscles that are their own originals
  for (size_t k = 0; k < nm; ++k)
    if (original[match][k] == k) solved.push_back(k);
  std::vector<double> target(nn * nm);
  run_tasks(
      nn * solved.size(), threads,
      [&](size_t t) {
        const size_t n = t / solved.size(), k = solved[t % solved.size()];
        MuscleStatics statics(densities[match].tet, {densities[match].muscles[k]}, kCalibrationPoissonRatios[n], elasticity);
        Eigen::VectorXd x;
        target[n * nm + k] = statics.contraction(0, densities[match].muscles[k].strength_scale[n] * load, x);
      },
      [&](size_t t) { return where(match, t / solved.size()); });
  std::vector<std::array<double, 3>> scale(coarser.size() * nm);
  run_tasks(
      coarser.size() * nn, threads,
      [&](size_t t) {
        const size_t c = t / nn, n = t % nn;
        Density& d = densities[coarser[c]];
        MuscleStatics statics(d.tet, d.muscles, kCalibrationPoissonRatios[n], elasticity);
        for (size_t k = 0; k < nm; ++k) {
          if (original[coarser[c]][k] != k) continue;
          scale[c * nm + k][n] = matching_scale(statics, k, load, target[n * nm + original[match][k]],
                                                d.muscles[k].strength_scale[n], densities[match].name);
        }
      },
      [&](size_t t) { return where(coarser[t / nn], t % nn); });
  for (size_t c = 0; c < coarser.size(); ++c)
    for (size_t k = 0; k < nm; ++k)
      if (original[coarser[c]][k] == k) densities[coarser[c]].muscles[k].strength_scale = scale[c * nm + k];
  copy_mirrored();
  record.match = densities[match].name;
  record.matched_strength = match_strength;
  return record;
}

}  // namespace softgait::author
