// The experiment table's statistics: one row per configuration, each measure's mean and standard
// deviation over the configuration's seeds.
#include <algorithm>
#include <cmath>

#include "experiment_table_parts.h"

namespace softgait::evolve::table_detail {
namespace {

// Mean and sample standard deviation of the finite values (NaN where there are too few).
Stat stat_of(const std::vector<double>& values) {
  Stat s;
  double sum = 0;
  for (double v : values)
    if (std::isfinite(v)) {
      sum += v;
      ++s.n;
    }
  s.mean = s.n > 0 ? sum / s.n : kNaN;
  double ss = 0;
  for (double v : values)
    if (std::isfinite(v)) ss += (v - s.mean) * (v - s.mean);
  s.std = s.n > 1 ? std::sqrt(ss / (s.n - 1)) : kNaN;
  return s;
}

}  // namespace

// One row per configuration: mean and standard deviation over its seeds.
std::vector<TableRow> summarise(const TablePlan& plan, const std::vector<TableRunResult>& runs) {
  std::vector<TableRow> out;
  for (size_t c = 0; c < plan.configurations.size(); ++c) {
    TableRow row;
    row.configuration = plan.configurations[c];
    row.schedule = plan.schedules[c];
    std::vector<double> gens, switches, fit, eval, ratio, hours, sims, compute;
    std::vector<std::string> ends;
    for (const TableRunResult& r : runs) {
      if (r.configuration != row.configuration) continue;
      ++row.seeds;
      gens.push_back(static_cast<double>(r.generations));
      switches.push_back(r.mesh_switches);
      fit.push_back(r.final_fitness);
      if (r.eval_diverged) ++row.eval_diverged;
      else eval.push_back(r.eval_fitness);
      const Stat rs = stat_of(r.transfer_ratios);  // a run's mean over its switches
      if (rs.n > 0) ratio.push_back(rs.mean);
      hours.push_back(r.hours);
      sims.push_back(r.simulations);
      compute.push_back(r.compute);
      if (std::find(ends.begin(), ends.end(), r.end_mesh) == ends.end()) ends.push_back(r.end_mesh);
    }
    for (const std::string& e : ends) row.end_mesh += (row.end_mesh.empty() ? "" : "/") + e;
    row.generations = stat_of(gens);
    row.mesh_switches = stat_of(switches);
    row.final_fitness = stat_of(fit);
    row.eval_fitness = stat_of(eval);
    row.transfer_ratio = stat_of(ratio);
    row.hours = stat_of(hours);
    row.simulations = stat_of(sims);
    row.compute = stat_of(compute);
    out.push_back(row);
  }
  return out;
}

}  // namespace softgait::evolve::table_detail
