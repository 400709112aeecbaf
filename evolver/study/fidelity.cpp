#include "softgait/evolve/fidelity.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/problem.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// The bound on a muscle's contraction across densities.
constexpr double kContractionTolerance = 0.15;

std::vector<MuscleWave> muscles_off(const SoftBodyModel& model) {
  return std::vector<MuscleWave>(model.muscles().size(), {1.0, 0.0, 0.0});
}

// m, distance between muscle k's weighted end centroids at `x`.
double muscle_length(const SoftBodyModel& model, size_t k, const std::vector<Vec3>& x) {
  const auto& ends = model.muscles()[k].ends;
  return norm(end_centroid(ends[1], x) - end_centroid(ends[0], x));
}

double com_height(const SoftBodyModel& model, const std::vector<Vec3>& x) {
  double y = 0;
  for (int i = 0; i < model.vertex_count(); ++i) y += model.node_masses()[i] * x[i].y;
  return y / model.total_mass();
}

DensityFidelity measure(const SoftBodyModel& model, const std::string& name, const FidelityOptions& o) {
  DensityFidelity d;
  d.density = name;
  d.vertices = model.vertex_count();
  d.tets = model.tet_count();
  d.volume = model.rest_volume();
  const double dt = o.sim.dt;
  SimSettings ground = o.sim;
  ground.gravity = ground.ground = true;
  ground.steps = o.settle_steps;
  const SimResult settled = simulate(model, o.material, muscles_off(model), ground);
  d.settled_height = settled.status == SimStatus::Ok ? com_height(model, settled.final_positions) : kNaN;
  d.settle_status = settled.diverged_reason;
  for (const Vec3& x : settled.final_positions) d.contact_nodes += x.y < 2.0 * o.sim.contact_margin;

  SimSettings free = o.sim;
  free.gravity = free.ground = false;
  free.steps = o.fire_steps;
  ground.steps = o.settle_steps + o.fire_steps;
  const size_t count = model.muscles().size();
  for (size_t k = 0; k < count; ++k) {
    std::vector<MuscleWave> waves = muscles_off(model);
    // On from the first substep after settling until long after the run ends.
    waves[k] = {1e6, 0.5, static_cast<double>(o.settle_steps) * dt};
    double before = kNaN;
    const SimResult g = simulate(model, o.material, waves, ground, [&](long step, const std::vector<Vec3>& x) {
      if (step == o.settle_steps) before = muscle_length(model, k, x);
    });
    d.ground_contraction.push_back(g.status == SimStatus::Ok && g.substeps == ground.substeps
                                       ? (before - muscle_length(model, k, g.final_positions)) / before
                                       : kNaN);
    waves[k] = {1e6, 0.5, 0.0};
    const SimResult f = simulate(model, o.material, waves, free);
    const double rest = muscle_length(model, k, model.rest_positions());
    d.free_contraction.push_back(f.status == SimStatus::Ok ? (rest - muscle_length(model, k, f.final_positions)) / rest
                                                           : kNaN);
  }
  if (o.modes > 0 && model.vertex_count() <= kMaxModalVertices)
    d.modes = rest_modes(model, o.material, o.sim.elasticity, o.modes);
  return d;
}

// Per muscle: the densities' values relative to their mean (NaN where any is NaN).
std::vector<std::vector<double>> relative_to_mean(const FidelityReport& r, bool ground) {
  std::vector<std::vector<double>> out(r.muscles.size());
  for (size_t k = 0; k < r.muscles.size(); ++k) {
    double mean = 0;
    for (const DensityFidelity& d : r.densities) mean += (ground ? d.ground_contraction : d.free_contraction)[k];
    mean /= static_cast<double>(r.densities.size());
    for (const DensityFidelity& d : r.densities) out[k].push_back((ground ? d.ground_contraction : d.free_contraction)[k] / mean - 1.0);
  }
  return out;
}

int count_within(const std::vector<std::vector<double>>& rel) {
  int n = 0;
  for (const auto& row : rel) {
    bool in = true;
    for (double v : row) in = in && std::abs(v) <= kContractionTolerance;  // NaN is out
    n += in;
  }
  return n;
}

const DensityFidelity& reference_of(const FidelityReport& r) {
  for (const DensityFidelity& d : r.densities)
    if (d.density == r.reference) return d;
  throw Error("fidelity report: no reference density \"" + r.reference + "\"");
}

std::string fixed(double v, int digits) {
  if (!std::isfinite(v)) return "–";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string percent(double v) {
  if (!std::isfinite(v)) return "–";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%+.1f%%", 100.0 * v);
  return buf;
}

// Frequency and damping ratio of each mode, and each against the reference's mode of that rank.
std::string format_modes(const FidelityReport& r, const DensityFidelity& ref) {
  std::string s = "\nVibration modes of the free body at rest, lowest first: frequency in Hz and damping ratio, each"
                  " against " + r.reference + "'s (densities above " + std::to_string(kMaxModalVertices) +
                  " vertices are not computed)\n\n| density |";
  for (size_t i = 0; i < ref.modes.size(); ++i) s += " mode " + std::to_string(i + 1) + " |";
  s += "\n|---|";
  for (size_t i = 0; i < ref.modes.size(); ++i) s += "---|";
  s += "\n";
  for (const DensityFidelity& d : r.densities) {
    if (d.modes.empty()) continue;
    s += "| " + d.density + " |";
    for (size_t i = 0; i < ref.modes.size() && i < d.modes.size(); ++i)
      s += " " + fixed(d.modes[i].frequency_hz, 2) + " Hz (" + percent(d.modes[i].frequency_hz / ref.modes[i].frequency_hz - 1.0) +
           "), ζ " + fixed(d.modes[i].damping_ratio, 3) + " (" + percent(d.modes[i].damping_ratio / ref.modes[i].damping_ratio - 1.0) + ") |";
    s += "\n";
  }
  return s;
}

}  // namespace

FidelityReport measure_fidelity(const FidelityOptions& o) {
  if (o.settle_steps < 1 || o.fire_steps < 1) throw Error("fidelity: settle and fire steps must be positive");
  if (o.modes < 0) throw Error("fidelity: " + std::to_string(o.modes) + " vibration modes (expected 0 or more)");
  const Bundle bundle = read_bundle(o.bundle);
  std::vector<std::string> names = o.densities;
  if (names.empty())
    for (const Density& d : bundle.densities) names.push_back(d.name);
  for (const std::string& n : names) {
    try {
      bundle.density(n);
    } catch (const Error& e) {
      throw Error(o.bundle + ": " + e.what());
    }
  }
  FidelityReport report;
  report.reference = o.reference.empty() ? names.back() : o.reference;
  bool listed = false;
  for (const std::string& n : names) listed = listed || n == report.reference;
  if (!listed) throw Error("fidelity: the reference density \"" + report.reference + "\" is not among the densities compared");
  validate(o.material);
  const Problem problem(bundle, names, o.sim);
  report.muscles = problem.muscle_names(names.front());
  for (const std::string& n : names) {
    if (problem.muscle_names(n) != report.muscles)
      throw Error(o.bundle + ": density \"" + n + "\" has other muscles than \"" + names.front() + "\"");
    report.densities.push_back(measure(problem.model(n), n, o));
    if (o.progress) o.progress("fidelity: " + n + " measured");
  }
  return report;
}

std::string format_fidelity(const FidelityReport& r) {
  const DensityFidelity& ref = reference_of(r);
  std::string s = "| density | vertices | tets | volume / " + r.reference + " | settled height / " + r.reference +
                  " | nodes on the ground |\n";
  s += "|---|---|---|---|---|---|\n";
  for (const DensityFidelity& d : r.densities)
    s += "| " + d.density + " | " + std::to_string(d.vertices) + " | " + std::to_string(d.tets) + " | " +
         fixed(d.volume / ref.volume, 3) + " | " + fixed(d.settled_height / ref.settled_height, 3) +
         (d.settle_status.empty() ? "" : " (" + d.settle_status + ")") + " | " + std::to_string(d.contact_nodes) + " |\n";
  for (const bool ground : {true, false}) {
    const auto rel = relative_to_mean(r, ground);
    s += std::string("\nEach muscle fired alone ") + (ground ? "after settling on the ground" : "on the free body") +
         ": contraction, and each density against the densities' mean\n\n| muscle |";
    for (const DensityFidelity& d : r.densities) s += " " + d.density + " |";
    s += " spread |\n|---|";
    for (size_t i = 0; i <= r.densities.size(); ++i) s += "---|";
    s += "\n";
    for (size_t k = 0; k < r.muscles.size(); ++k) {
      s += "| " + r.muscles[k] + " |";
      double worst = 0;
      for (size_t i = 0; i < r.densities.size(); ++i) {
        const double c = (ground ? r.densities[i].ground_contraction : r.densities[i].free_contraction)[k];
        s += " " + fixed(c, 4) + " (" + percent(rel[k][i]) + ") |";
        worst = std::isfinite(rel[k][i]) && std::isfinite(worst) ? std::max(worst, std::abs(rel[k][i])) : kNaN;
      }
      s += " " + (std::isfinite(worst) ? "±" + fixed(100.0 * worst, 1) + "%" : std::string("–")) + " |\n";
    }
    s += "\n" + std::to_string(count_within(rel)) + " of " + std::to_string(r.muscles.size()) +
         " muscles within ±15% of their mean on every density\n";
  }
  if (!ref.modes.empty()) s += format_modes(r, ref);
  return s;
}

std::string format_fidelity_json(const FidelityReport& r) {
  json::Json o = json::Json::object();
  o["reference"] = r.reference;
  o["muscles"] = r.muscles;
  auto num = [](double v) { return std::isfinite(v) ? json::Json(v) : json::Json(nullptr); };
  json::Json ds = json::Json::array();
  for (const DensityFidelity& d : r.densities) {
    json::Json e = json::Json::object();
    e["density"] = d.density;
    e["vertices"] = d.vertices;
    e["tets"] = d.tets;
    e["volume"] = d.volume;
    e["settled_height"] = num(d.settled_height);
    e["contact_nodes"] = d.contact_nodes;
    if (!d.settle_status.empty()) e["settle_status"] = d.settle_status;
    json::Json g = json::Json::array(), f = json::Json::array();
    for (double v : d.ground_contraction) g.push_back(num(v));
    for (double v : d.free_contraction) f.push_back(num(v));
    e["ground_contraction"] = g;
    e["free_contraction"] = f;
    json::Json modes = json::Json::array();
    for (const RestMode& m : d.modes) {
      json::Json j = json::Json::object();
      j["frequency_hz"] = m.frequency_hz;
      j["damping_ratio"] = m.damping_ratio;
      modes.push_back(j);
    }
    e["modes"] = modes;
    ds.push_back(e);
  }
  o["densities"] = ds;
  o["ground_within_15_percent"] = count_within(relative_to_mean(r, true));
  o["free_within_15_percent"] = count_within(relative_to_mean(r, false));
  return json::dump(o) + "\n";
}

}  // namespace softgait::evolve
