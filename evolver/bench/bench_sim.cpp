// Simulation benchmark: Bullet's untuned deformable configuration (btDeformableNeoHookeanForce,
// Bullet's CG and stop rule, rest-frame damping) against the tuned one (our Neo-Hookean with
// current-frame damping, assembled damping matrix, Jacobi + rigid-mode-deflated CG), on the voxel
// quadruped at several densities, walking the travelling-wave gait on the ground.
//
// For each configuration it prints CPU milliseconds per evaluation, steps per second and the speed
// ratio against the first (untuned) one, with correctness next to speed:
//   err_mm   RMS node-position difference after the run from a converged reference (tuned, 1e-12),
//   dist_m   distance travelled, iters / capped: CG iterations per solve, fraction of capped solves,
//   zg_mm/deg (with --drift) zero g, no ground, the same gait: centre-of-mass drift and the
//            largest best-fit rotation of the body during the run.
#include <time.h>

#include <Eigen/Dense>
#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "softgait/evolve/simulate.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

struct Config {
  std::string name;
  SolverKind kind;
  double tolerance;
};

// CPU time of this (single-threaded) process, ms: steadier than wall time on a shared machine.
double cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return 1e3 * double(t.tv_sec) + 1e-6 * double(t.tv_nsec);
}

// Angle (degrees) of the mass-weighted best-fit rotation from the rest shape to `x`.
double rotation_deg(const SoftBodyModel& model, const std::vector<Vec3>& x) {
  const auto& rest = model.rest_positions();
  const auto& m = model.node_masses();
  Vec3 c0{}, c1{};
  for (int i = 0; i < model.vertex_count(); ++i) {
    c0 += rest[i] * m[i];
    c1 += x[i] * m[i];
  }
  c0 = c0 / model.total_mass();
  c1 = c1 / model.total_mass();
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < model.vertex_count(); ++i) {
    const Vec3 a = rest[i] - c0, b = x[i] - c1;
    h += m[i] * Eigen::Vector3d(b.x, b.y, b.z) * Eigen::Vector3d(a.x, a.y, a.z).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d r = svd.matrixU() * d * svd.matrixV().transpose();
  return std::acos(std::max(-1.0, std::min(1.0, (r.trace() - 1.0) / 2.0))) * 180.0 / M_PI;
}

double rms_mm(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += dot(a[i] - b[i], a[i] - b[i]);
  return 1000.0 * std::sqrt(s / double(a.size()));
}

void usage() {
  std::fprintf(stderr,
               "usage: softgait_bench_sim [--steps N] [--divisions 1,2,3] [--substeps S] [--damping D] [--drift]\n"
               "  N steps (default 300) of the travelling-wave gait per mesh and configuration;\n"
               "  divisions: voxel quadruped cells per 0.25 m (1: 56, 2: 261, 3: 712, 4: 1505 vertices)\n");
}

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> out;
  for (size_t p = 0; p < s.size();) {
    const size_t q = s.find(',', p);
    out.push_back(std::atoi(s.substr(p, q - p).c_str()));
    p = q == std::string::npos ? s.size() : q + 1;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  long steps = 300;
  std::vector<int> divisions{1, 2, 3};
  bool drift = false;
  int substeps = SimSettings{}.substeps;
  double damping = Material{}.damping;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--steps" && has_value) steps = std::atol(argv[++i]);
    else if (a == "--divisions" && has_value) divisions = parse_list(argv[++i]);
    else if (a == "--substeps" && has_value) substeps = std::atoi(argv[++i]);
    else if (a == "--damping" && has_value) damping = std::atof(argv[++i]);
    else if (a == "--drift") drift = true;
    else {
      usage();
      return 2;
    }
  }
  const std::vector<Config> configs{
      {"untuned-1e-4", SolverKind::BulletReference, 1e-4},  // the facts file's untuned configuration
      {"untuned-1e-8", SolverKind::BulletReference, 1e-8},
      {"tuned-1e-6", SolverKind::Tuned, 1e-6},                // the default
      {"tuned-1e-4", SolverKind::Tuned, 1e-4},
  };
  try {
    std::printf("%-6s %-6s %-13s %9s %9s %7s %9s %8s %7s %7s %14s\n", "verts", "tets", "config", "ms/eval", "steps/s",
                "ratio", "err_mm", "dist_m", "iters", "capped", "zg_mm/deg");
    for (int d : divisions) {
      const VoxelRobot robot = voxel_quadruped(d);
      const SoftBodyModel model(robot.mesh, robot.muscles);
      const auto gait = quadruped_travelling_wave(0.5);
      SimSettings base;
      base.muscles.reference_area = 0.04;  // the voxel robot's thick legs: the force its numbers were measured at
      base.steps = steps;
      base.substeps = substeps;
      Material material;
      material.damping = damping;
      SimSettings ref_settings = base;
      ref_settings.solver.tolerance = 1e-12;
      ref_settings.solver.max_iterations = 5000;
      const SimResult reference = simulate(model, material, gait, ref_settings);
      double first_ms = 0;
      for (const Config& c : configs) {
        SimSettings s = base;
        s.solver.kind = c.kind;
        s.solver.tolerance = c.tolerance;
        s.solver.max_iterations = c.kind == SolverKind::BulletReference ? 300 : 400;
        const double t0 = cpu_ms();
        const SimResult r = simulate(model, material, gait, s);
        const double ms = cpu_ms() - t0;
        if (first_ms == 0) first_ms = ms;
        std::string zg = "-";
        if (drift) {
          SimSettings z = s;
          z.gravity = false;
          z.ground = false;
          double turn = 0;
          const SimResult zr = simulate(model, material, gait, z, [&](long, const std::vector<Vec3>& x) {
            turn = std::max(turn, rotation_deg(model, x));
          });
          char buf[48];
          std::snprintf(buf, sizeof buf, "%.3f/%.2f", 1000.0 * norm(zr.com_end - zr.com_start), turn);
          zg = buf;
        }
        std::printf("%-6d %-6d %-13s %9.1f %9.1f %7.2f %9.3f %8.4f %7.1f %7.3f %14s%s%s\n", model.vertex_count(),
                    model.tet_count(), c.name.c_str(), ms, 1000.0 * double(steps) / ms, first_ms / ms,
                    rms_mm(r.final_positions, reference.final_positions), r.distance, r.mean_iterations,
                    r.cap_fraction, zg.c_str(), r.status == SimStatus::Ok ? "" : "  DIVERGED: ",
                    r.diverged_reason.c_str());
        std::fflush(stdout);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "softgait_bench_sim: %s\n", e.what());
    return 1;
  }
  return 0;
}
