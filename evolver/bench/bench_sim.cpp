// Simulation benchmark: Bullet's untuned deformable configuration (btDeformableNeoHookeanForce,
// Bullet's CG and stop rule, rest-frame damping) against the tuned one (our Neo-Hookean with
// current-frame damping, assembled damping matrix, factored where that pays and else solved by a
// Jacobi + rigid-mode-deflated CG), on the voxel quadruped at several densities walking the
// travelling-wave gait, or (--bundle) on a bundle's densities walking random gaits (as evolution's
// generation 0 does), on the ground.
//
// For each configuration it prints CPU milliseconds per evaluation, steps simulated per CPU second
// (a run that diverges stops early) and the speed ratio against the first (untuned, 1e-4) one, per
// evaluation (ratio) and per simulated step (r/step), the same against the second (untuned, 1e-8:
// ratio8, r/step8, and with --repeat r/step8's range over the repeats, range8), and whole8: ms per
// evaluation against untuned-1e-8 over only the gaits that both ran to the end (a run that blows up
// stops early and so costs less than an evaluation; "/K": how many such gaits), with correctness
// next to speed:
//   err_mm   RMS node-position difference after the run from a converged reference (tuned CG, 1e-12),
//   dist_m   distance travelled, iters / capped: CG iterations per solve (0 when factored), fraction
//            of capped solves,
//   zg_mm/deg (with --drift) zero g, no ground, the same gait: centre-of-mass drift and the
//            largest best-fit rotation of the body during the run.
// By default every run is timed on its first attempt (max_substeps 0). With --max-substeps M every
// configuration retries a numerical blow-up at twice its substeps up to M, as the evolver does
// (its default is 16): ms/eval is then what a finished evaluation costs, failed attempts included,
// steps/s counts their steps too, and whole8 compares the gaits that both finished after retries.
#include <time.h>

#include <Eigen/Dense>
#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/genome.h"
#include "softgait/evolve/problem.h"
#include "softgait/evolve/simulate.h"
#include "softgait/evolve/voxel_robot.h"

using namespace softgait;
using namespace softgait::evolve;

namespace {

struct Config {
  std::string name;
  SolverKind kind;
  double tolerance;
  int substeps;  ///< 0: the run's (--substeps, default SimSettings')
  LinearSolve linear = LinearSolve::Auto;  ///< tuned only
};

// Bullet's untuned world runs at 4 substeps of 1/240 s, as in every earlier measurement of it
// (docs/journal/2026-12-24-performance-measurements.md): the tuned solver's default has been 2 since its contact handling
// (contact_on_solved_velocity) made that step hold; the untuned world has Bullet's contact test.
constexpr int kUntunedSubsteps = 4;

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
               "usage: softgait_bench_sim [--steps N] [--divisions 1,2,3 | --bundle DIR [--densities a,b] [--gaits K]]\n"
               "                          [--substeps S] [--damping D] [--drift] [--repeat R] [--max-substeps M]\n"
               "  N steps (default 300) per mesh, gait and configuration;\n"
               "  divisions: voxel quadruped cells per 0.25 m (1: 56, 2: 261, 3: 712, 4: 1505 vertices), travelling wave;\n"
               "  bundle: its densities (default low,medlow,med), K random gaits each (default 3, eval --seed 1..K);\n"
               "  S: substeps of the tuned rows without their own (default SimSettings'); untuned rows run at 4;\n"
               "  R: the configurations run interleaved gait by gait, R times over (default 1); medians are printed,\n"
               "     and r/step8's range over the repeats;\n"
               "  M: retry a blow-up at twice the substeps up to M, every configuration (default 0: first attempts only)\n");
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  for (size_t p = 0; p < s.size();) {
    const size_t q = s.find(',', p);
    out.push_back(s.substr(p, q == std::string::npos ? std::string::npos : q - p));
    p = q == std::string::npos ? s.size() : q + 1;
  }
  return out;
}

const std::vector<Config>& configs() {
  static const std::vector<Config> c{
      {"untuned-1e-4", SolverKind::BulletReference, 1e-4, kUntunedSubsteps},  // the facts file's tolerance
      {"untuned-1e-8", SolverKind::BulletReference, 1e-8, kUntunedSubsteps},
      {"tuned", SolverKind::Tuned, 1e-6, 0},  // the default (factored where that pays, else CG to 1e-6)
      {"tuned-s4", SolverKind::Tuned, 1e-6, kUntunedSubsteps},  // the default, at the untuned substeps
      {"tuned-cg-1e-6", SolverKind::Tuned, 1e-6, 0, LinearSolve::Cg},  // iterated everywhere, at the default tolerance
      {"tuned-cg-1e-4", SolverKind::Tuned, 1e-4, 0, LinearSolve::Cg},
  };
  return c;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Every configuration on one mesh; each row sums over the gaits. err_mm and dist_m are means over
// the gaits; dist_m's spread is the gaits' chaos, err_mm is against the converged reference.
// The configurations run interleaved, gait by gait (gait 1 in every configuration, then gait 2,
// ...), `repeats` times over, so that a change of the host's speed during the run falls on all of
// them alike. Times, rates and ratios are medians over the repeats (each repeat's ratio taken
// within that repeat); the other columns come from the first repeat (the runs are deterministic).
void bench_model(const std::string& label, const SoftBodyModel& model, const std::vector<Gait>& gaits,
                 const Material& material, const SimSettings& base, bool drift, int repeats) {
  std::vector<SimResult> reference;
  for (const Gait& gait : gaits) {
    SimSettings ref_settings = base;
    ref_settings.solver.tolerance = 1e-12;
    ref_settings.solver.max_iterations = 5000;
    ref_settings.solver.linear = LinearSolve::Cg;
    reference.push_back(simulate(model, material, gait, ref_settings));
  }
  const std::vector<Config>& cs = configs();
  const size_t nc = cs.size();
  struct Row {
    std::vector<double> ms, steps;  // per repeat, summed over the gaits
    std::vector<std::vector<double>> gait_ms;  // per repeat and gait
    std::vector<char> complete;                // per gait: ran all its steps (first repeat)
    double err = 0, dist = 0, iters = 0, capped = 0, zg_mm = 0, zg_deg = 0;
    std::string diverged;
  };
  std::vector<Row> rows(nc);
  for (Row& row : rows) {
    row.ms.assign(repeats, 0.0), row.steps.assign(repeats, 0.0);
    row.gait_ms.assign(repeats, std::vector<double>(gaits.size(), 0.0));
    row.complete.assign(gaits.size(), 0);
  }
  auto settings = [&](const Config& c) {
    SimSettings s = base;
    s.solver.kind = c.kind;
    s.solver.tolerance = c.tolerance;
    s.solver.linear = c.linear;
    s.solver.max_iterations = c.kind == SolverKind::BulletReference ? 300 : 400;
    if (c.substeps) s.substeps = c.substeps;
    return s;
  };
  for (int rep = 0; rep < repeats; ++rep)
    for (size_t g = 0; g < gaits.size(); ++g)
      for (size_t ci = 0; ci < nc; ++ci) {
        const SimSettings s = settings(cs[ci]);
        Row& row = rows[ci];
        const double t0 = cpu_ms();
        const SimResult r = simulate(model, material, gaits[g], s);
        const double ms = cpu_ms() - t0;
        row.ms[rep] += ms;
        row.gait_ms[rep][g] = ms;
        // A run that diverges stops early, and a retry's failed attempts were paid for too.
        row.steps[rep] += double(r.steps_done + r.discarded_steps);
        if (rep > 0) continue;
        row.complete[g] = r.status == SimStatus::Ok && r.steps_done == s.steps;
        const double share = 1.0 / double(gaits.size());
        row.err += rms_mm(r.final_positions, reference[g].final_positions) * share;
        row.dist += r.distance * share;
        row.iters += r.mean_iterations * share;
        row.capped += r.cap_fraction * share;
        if (r.status != SimStatus::Ok) row.diverged += "  DIVERGED (gait " + std::to_string(g + 1) + "): " + r.diverged_reason;
        if (r.discarded_steps > 0)
          row.diverged += "  RETRIED (gait " + std::to_string(g + 1) + "): " + std::to_string(r.discarded_steps) +
                          " steps discarded, ended at " + std::to_string(r.substeps) + " substeps";
        if (drift) {
          SimSettings z = s;
          z.gravity = false;
          z.ground = false;
          double turn = 0;
          const SimResult zr = simulate(model, material, gaits[g], z, [&](long, const std::vector<Vec3>& x) {
            turn = std::max(turn, rotation_deg(model, x));
          });
          row.zg_mm = std::max(row.zg_mm, 1000.0 * norm(zr.com_end - zr.com_start));
          row.zg_deg = std::max(row.zg_deg, turn);
        }
      }
  const Row& first = rows[0];   // untuned-1e-4
  const Row& second = rows[1];  // untuned-1e-8
  for (size_t ci = 0; ci < nc; ++ci) {
    const Row& row = rows[ci];
    std::vector<double> per_eval, rate, ratio, ratio_step, ratio8, ratio8_step, ratio8_whole;
    int whole = 0;  // gaits that both this configuration and untuned-1e-8 ran to the end
    for (size_t g = 0; g < gaits.size(); ++g) whole += row.complete[g] && second.complete[g];
    for (int rep = 0; rep < repeats; ++rep) {
      per_eval.push_back(row.ms[rep] / double(gaits.size()));
      rate.push_back(1000.0 * row.steps[rep] / row.ms[rep]);  // steps simulated per CPU second
      const double row_rate = row.steps[rep] / row.ms[rep];
      ratio.push_back(first.ms[rep] / row.ms[rep]);
      ratio_step.push_back(row_rate / (first.steps[rep] / first.ms[rep]));
      ratio8.push_back(second.ms[rep] / row.ms[rep]);
      ratio8_step.push_back(row_rate / (second.steps[rep] / second.ms[rep]));
      double mine = 0, theirs = 0;
      for (size_t g = 0; g < gaits.size(); ++g)
        if (row.complete[g] && second.complete[g]) mine += row.gait_ms[rep][g], theirs += second.gait_ms[rep][g];
      if (whole) ratio8_whole.push_back(theirs / mine);
    }
    std::string zg = "-";
    if (drift) {
      char buf[48];
      std::snprintf(buf, sizeof buf, "%.3f/%.2f", row.zg_mm, row.zg_deg);
      zg = buf;
    }
    char spread[48] = "-";
    if (repeats > 1)
      std::snprintf(spread, sizeof spread, "%.2f-%.2f", *std::min_element(ratio8_step.begin(), ratio8_step.end()),
                    *std::max_element(ratio8_step.begin(), ratio8_step.end()));
    char whole8[48] = "-";
    if (whole) std::snprintf(whole8, sizeof whole8, "%.2f/%d", median(ratio8_whole), whole);
    std::printf("%-7s %-6d %-6d %-13s %9.1f %9.1f %7.2f %7.2f %7.2f %8.2f %11s %9s %9.3f %8.4f %7.1f %7.3f %14s%s\n",
                label.c_str(), model.vertex_count(), model.tet_count(), cs[ci].name.c_str(), median(per_eval),
                median(rate), median(ratio), median(ratio_step), median(ratio8), median(ratio8_step), spread, whole8, row.err,
                row.dist, row.iters, row.capped, zg.c_str(), row.diverged.c_str());
    std::fflush(stdout);
  }
}

std::vector<int> parse_list(const std::string& s) {
  std::vector<int> out;
  for (const std::string& item : split(s)) out.push_back(std::atoi(item.c_str()));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  long steps = 300;
  std::vector<int> divisions{1, 2, 3};
  std::string bundle_dir;
  std::vector<std::string> densities{"low", "medlow", "med"};
  int gait_count = 3;
  bool drift = false;
  int repeats = 1;
  int max_substeps = 0;
  int substeps = SimSettings{}.substeps;
  double damping = Material{}.damping;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--steps" && has_value) steps = std::atol(argv[++i]);
    else if (a == "--divisions" && has_value) divisions = parse_list(argv[++i]);
    else if (a == "--bundle" && has_value) bundle_dir = argv[++i];
    else if (a == "--densities" && has_value) densities = split(argv[++i]);
    else if (a == "--gaits" && has_value) gait_count = std::atoi(argv[++i]);
    else if (a == "--substeps" && has_value) substeps = std::atoi(argv[++i]);
    else if (a == "--damping" && has_value) damping = std::atof(argv[++i]);
    else if (a == "--drift") drift = true;
    else if (a == "--repeat" && has_value) repeats = std::atoi(argv[++i]);
    else if (a == "--max-substeps" && has_value) max_substeps = std::atoi(argv[++i]);
    else {
      usage();
      return 2;
    }
  }
  if (steps < 1 || gait_count < 1 || substeps < 1 || repeats < 1 || max_substeps < 0 || max_substeps > 1000) {
    usage();
    return 2;
  }
  try {
    std::printf("%-7s %-6s %-6s %-13s %9s %9s %7s %7s %7s %8s %11s %9s %9s %8s %7s %7s %14s\n", "mesh", "verts", "tets",
                "config", "ms/eval", "steps/s", "ratio", "r/step", "ratio8", "r/step8", "range8", "whole8", "err_mm", "dist_m",
                "iters", "capped", "zg_mm/deg");
    SimSettings base;
    // The untuned world has Bullet's per-tet force and Bullet's contact only: every row runs that
    // physics, so that the rows compare solvers, not models (a bundle calibrated per tet fits it:
    // softgait-author build --elasticity tet).
    base.elasticity = Elasticity::Tet;
    base.ground_contact = GroundContact::Bullet;
    base.steps = steps;
    base.substeps = substeps;
    base.max_substeps = max_substeps;  // by default 0: time and report first attempts (a retry would hide a blow-up)
    Material material;
    material.damping = damping;
    if (!bundle_dir.empty()) {
      const Bundle bundle = read_bundle(bundle_dir);
      for (const std::string& name : densities) {
        const Density* density = nullptr;
        for (const Density& d : bundle.densities)
          if (d.name == name) density = &d;
        if (!density) throw Error(bundle_dir + ": no density \"" + name + "\"");
        const SoftBodyModel model(density->tet, density->muscles);
        std::vector<Gait> gaits;
        for (int g = 1; g <= gait_count; ++g) {
          gaits.push_back(eval_seed_candidate(static_cast<std::uint64_t>(g), model.muscles().size()).gait);
        }
        bench_model(name, model, gaits, material, base, drift, repeats);
      }
      return 0;
    }
    for (int d : divisions) {
      const VoxelRobot robot = voxel_quadruped(d);
      const SoftBodyModel model(robot.mesh, robot.muscles);
      SimSettings s = base;
      s.muscles.reference_area = 0.04;  // the voxel robot's thick legs: the force its numbers were measured at
      bench_model("voxel" + std::to_string(d), model, {quadruped_travelling_wave(0.5)}, material, s, drift, repeats);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "softgait_bench_sim: %s\n", e.what());
    return 1;
  }
  return 0;
}
