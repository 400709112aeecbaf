#include "softgait/author/calibration.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <string>
#include <new>
#include <system_error>
#include <thread>

#include "softgait/error.h"
#include "softgait/formats.h"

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

// Lower triangle of the linear-elastic stiffness matrix (3 dofs per node, node-major) at E = 1,
// plus a uniform diagonal shift far below every elastic eigenvalue that makes the free body's
// matrix definite. A self-equilibrated load has no rigid-mode part, so with the shift its solution
// has none either and its elastic part is scaled by lambda / (lambda + shift) per mode: 1 to
// within 1e-9 here.
SparseMatrix stiffness_lower(const TetMesh& mesh, double nu) {
  const double mu = 1.0 / (2.0 * (1.0 + nu));
  const double lambda = nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(mesh.tets.size() * 78 + 3 * mesh.vertices.size());
  std::vector<double> diagonal(3 * mesh.vertices.size(), 0.0);
  for (size_t t = 0; t < mesh.tets.size(); ++t) {
    const auto& tet = mesh.tets[t];
    const Vec3 x0 = mesh.vertices[tet[0]], e1 = mesh.vertices[tet[1]] - x0, e2 = mesh.vertices[tet[2]] - x0,
               e3 = mesh.vertices[tet[3]] - x0;
    const double det = dot(e1, cross(e2, e3));
    if (!(det > 0))
      throw Error("muscle calibration: tet " + std::to_string(t) + " has volume " + std::to_string(det / 6) +
                  " (expected positive)");
    const double volume = det / 6.0;
    // Shape-function gradients: rows of the inverse edge matrix, and minus their sum.
    Eigen::Vector3d g[4];
    const Vec3 r1 = cross(e2, e3) / det, r2 = cross(e3, e1) / det, r3 = cross(e1, e2) / det;
    g[1] = {r1.x, r1.y, r1.z};
    g[2] = {r2.x, r2.y, r2.z};
    g[3] = {r3.x, r3.y, r3.z};
    g[0] = -(g[1] + g[2] + g[3]);
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) {
        const int i = tet[a], j = tet[b];
        if (i < j) continue;  // lower triangle of node blocks; the diagonal block's upper part is skipped below
        const Eigen::Matrix3d k = volume * (lambda * g[a] * g[b].transpose() + mu * g[b] * g[a].transpose() +
                                            mu * g[a].dot(g[b]) * Eigen::Matrix3d::Identity());
        for (int p = 0; p < 3; ++p)
          for (int q = 0; q < 3; ++q) {
            const int row = 3 * i + p, col = 3 * j + q;
            if (row < col) continue;
            entries.emplace_back(row, col, k(p, q));
            if (row == col) diagonal[row] += k(p, q);
          }
      }
  }
  const double shift = 1e-10 * *std::max_element(diagonal.begin(), diagonal.end());
  for (size_t d = 0; d < diagonal.size(); ++d) entries.emplace_back(static_cast<int>(d), static_cast<int>(d), shift);
  const auto n = static_cast<Eigen::Index>(3 * mesh.vertices.size());
  SparseMatrix k(n, n);
  k.setFromTriplets(entries.begin(), entries.end());
  return k;
}

}  // namespace

std::vector<double> muscle_compliance(const TetMesh& mesh, const std::vector<Muscle>& muscles, double nu) {
  if (mesh.vertices.size() > static_cast<size_t>(kMaxCalibrationVertices))
    throw Error("muscle calibration: the mesh has " + std::to_string(mesh.vertices.size()) +
                " vertices (expected at most " + std::to_string(kMaxCalibrationVertices) +
                ": its static solve grows about as vertices^2.2; use fewer vertices for this density)");
  // In pieces, a load across two of them has no static solution (it would read as a huge strain).
  if (!connected(mesh)) throw Error("muscle calibration: the mesh is not one connected piece (expected one body)");
  const SparseMatrix k = stiffness_lower(mesh, nu);
  Eigen::SimplicialLDLT<SparseMatrix, Eigen::Lower> ldlt(k);
  if (ldlt.info() != Eigen::Success)
    throw Error("muscle calibration: the stiffness matrix at Poisson ratio " + format_double(nu) + " could not be factored");
  const std::vector<double> volumes = lumped_volumes(mesh);
  std::vector<double> out;
  out.reserve(muscles.size());
  for (const Muscle& m : muscles) {
    const auto ends = muscle_ends(mesh.vertices, volumes, m, kMuscleRadius);
    const Vec3 c0 = end_centroid(ends[0], mesh.vertices), c1 = end_centroid(ends[1], mesh.vertices);
    const double length = norm(c1 - c0);
    if (!(length > 0)) throw Error("muscle calibration: muscle \"" + m.name + "\" has two ends with the same centre");
    const Vec3 u = (c1 - c0) / length;
    // Unit pull: +u on end 0, -u on end 1, by weight; the strain is -(change of (c1 - c0).u) / length.
    Eigen::VectorXd f = Eigen::VectorXd::Zero(k.rows());
    for (int e = 0; e < 2; ++e)
      for (size_t j = 0; j < ends[e].nodes.size(); ++j) {
        const double s = (e == 0 ? 1.0 : -1.0) * ends[e].weights[j];
        const int v = ends[e].nodes[j];
        f(3 * v) += s * u.x;
        f(3 * v + 1) += s * u.y;
        f(3 * v + 2) += s * u.z;
      }
    const Eigen::VectorXd x = ldlt.solve(f);
    double change = 0;
    for (int e = 0; e < 2; ++e)
      for (size_t j = 0; j < ends[e].nodes.size(); ++j) {
        const double s = (e == 0 ? -1.0 : 1.0) * ends[e].weights[j];
        const int v = ends[e].nodes[j];
        change += s * (x(3 * v) * u.x + x(3 * v + 1) * u.y + x(3 * v + 2) * u.z);
      }
    const double strain = -change / length;
    if (!(strain > 0) || !std::isfinite(strain))
      throw Error("muscle calibration: muscle \"" + m.name + "\" does not shorten under its own pull (static strain " +
                  std::to_string(strain) + ")");
    out.push_back(strain);
  }
  return out;
}

void calibrate_muscles(std::vector<Density>& densities, int threads) {
  if (densities.empty() || densities.front().muscles.empty()) return;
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
  // One task per (density, Poisson ratio); the reference's, the most costly, first.
  auto density_of_task = [&](size_t t) { return t / nn == 0 ? ref : (t / nn <= ref ? t / nn - 1 : t / nn); };
  std::vector<std::vector<double>> compliance(nd * nn);
  std::vector<std::string> failure(nd * nn);
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t t; (t = next.fetch_add(1)) < nd * nn;) {
      const size_t d = density_of_task(t), n = t % nn;
      const std::string where = "muscle calibration of density \"" + densities[d].name + "\" at Poisson ratio " +
                                format_double(kCalibrationPoissonRatios[n]) + ": ";
      try {
        compliance[d * nn + n] = muscle_compliance(densities[d].tet, densities[d].muscles, kCalibrationPoissonRatios[n]);
      } catch (const std::bad_alloc&) {
        failure[d * nn + n] = where + "out of memory in the static solve (expected fewer vertices)";
      } catch (const std::exception& e) {
        const std::string what = e.what(), prefix = "muscle calibration: ";
        failure[d * nn + n] = where + (what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what);
      }
    }
  };
  const int count = std::max(1, std::min<int>(threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency()),
                                              static_cast<int>(nd * nn)));
  std::vector<std::thread> pool;
  try {
    for (int i = 1; i < count; ++i) pool.emplace_back(work);
  } catch (const std::system_error&) {
    // Fewer threads than asked for: the ones started and this one share the tasks.
  }
  work();
  for (std::thread& t : pool) t.join();
  for (const std::string& f : failure)
    if (!f.empty()) throw Error(f);
  for (size_t d = 0; d < nd; ++d)
    for (size_t k = 0; k < nm; ++k)
      for (size_t n = 0; n < nn; ++n)
        densities[d].muscles[k].strength_scale[n] =
            d == ref ? 1.0 : compliance[ref * nn + n][k] / compliance[d * nn + n][k];
}

}  // namespace softgait::author
