// The experiment table's outputs: table.csv, table.md, runs.csv and the overlaid fitness.png.
#include <cmath>

#include "experiment_table_parts.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/evolve/plot.h"

namespace softgait::evolve::table_detail {

namespace {

std::string csv_text(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}
std::string csv_num(double v) { return std::isfinite(v) ? fmt("%.10g", v) : ""; }
std::string md_text(const std::string& s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}
// "mean ± std" (just the mean when the seeds agree or there is one; "–" without values).
// `std_format`: the standard deviation's format when it differs (counts: whole means, 3-digit std).
std::string md_stat(const Stat& s, const char* format, const char* std_format = nullptr) {
  if (s.n == 0) return "–";
  std::string out = fmt(format, s.mean);
  if (std::isfinite(s.std) && s.std != 0) out += " ± " + fmt(std_format ? std_format : format, s.std);
  return out;
}

std::string ratios_text(const std::vector<double>& ratios, const char* format, const char* sep) {
  std::string out;
  for (double r : ratios) out += (out.empty() ? "" : sep) + (std::isfinite(r) ? fmt(format, r) : std::string("-"));
  return out;
}

}  // namespace

void write_outputs(const std::string& dir, const TableResult& t) {
  const TablePlan& plan = t.plan;
  // The plot first: it is the step that can fail (gnuplot), and then no table is written either.
  PlotOptions po;
  po.out = join(dir, "fitness.png");
  po.width = 1600;
  po.height = 1000;  // room for the legend of many runs
  po.work_dir = join(dir, "plot");  // plot.gp and the data, to restyle the figure with gnuplot
  po.title = plan.title.empty() ? "experiment table" : plan.title;
  std::vector<std::string> dirs;
  for (const TableRunResult& r : t.runs) {
    dirs.push_back(join(join(dir, "runs"), r.name));
    po.labels.push_back(r.configuration + " s" + std::to_string(r.seed));
    po.groups.push_back(r.configuration);
  }
  // Many runs: one colour and legend entry per configuration (its seeds drawn alike), best only.
  po.mean = false;
  plot_runs(dirs, po);

  std::string csv =
      "configuration,schedule,seeds,end_mesh,generations_mean,generations_std,mesh_switches_mean,mesh_switches_std,"
      "final_fitness_mean,final_fitness_std,eval_density,eval_fitness_mean,eval_fitness_std,eval_diverged,"
      "transfer_ratio_mean,transfer_ratio_std,hours_mean,hours_std,simulations_mean,simulations_std,compute_mean,"
      "compute_std\n";
  for (const TableRow& r : t.rows) {
    csv += csv_text(r.configuration) + "," + csv_text(r.schedule) + "," + std::to_string(r.seeds) + "," +
           csv_text(r.end_mesh);
    auto add = [&](const Stat& s) { csv += "," + csv_num(s.mean) + "," + csv_num(s.std); };
    add(r.generations);
    add(r.mesh_switches);
    add(r.final_fitness);
    csv += "," + csv_text(plan.eval_density);
    add(r.eval_fitness);
    csv += "," + std::to_string(r.eval_diverged);
    add(r.transfer_ratio);
    add(r.hours);
    add(r.simulations);
    add(r.compute);
    csv += "\n";
  }

  std::string runs_csv =
      "configuration,seed,run,generations,end_mesh,mesh_switches,final_fitness,eval_density,eval_fitness,eval_status,"
      "transfer_ratios,hours,simulations,compute\n";
  for (const TableRunResult& r : t.runs)
    runs_csv += csv_text(r.configuration) + "," + std::to_string(r.seed) + "," + csv_text("runs/" + r.name) + "," +
                std::to_string(r.generations) + "," + csv_text(r.end_mesh) + "," + std::to_string(r.mesh_switches) +
                "," + csv_num(r.final_fitness) + "," + csv_text(plan.eval_density) + "," + csv_num(r.eval_fitness) +
                "," + (r.eval_diverged ? "diverged" : "ok") + "," + ratios_text(r.transfer_ratios, "%.10g", ";") + "," +
                csv_num(r.hours) + "," + csv_num(r.simulations) + "," + csv_num(r.compute) + "\n";

  const ExperimentSettings& s0 = plan.runs.front().settings;
  const std::string ed = md_text(plan.eval_density);
  std::string seeds;
  for (size_t i = 0; i < plan.runs.size(); ++i)
    if (plan.runs[i].configuration == plan.configurations.front())
      seeds += (seeds.empty() ? "" : ", ") + std::to_string(plan.runs[i].seed);
  std::string md = "# " + md_text(plan.title.empty() ? "Experiment table" : plan.title) + "\n\n";
  md += "Written by `softgait-evolve experiment` from `" + md_text(plan.spec) + "`; numbers are the mean ± the " +
        "sample standard deviation over the seeds (one value: the seeds agree or there is one).\n\n";
  md += "- bundle: `" + md_text(plan.bundle) + "` (hash " + plan.bundle_hash + ")\n";
  md += "- seeds: " + seeds + "; mode " + to_string(s0.evolution.mode) + ", population " +
        std::to_string(s0.evolution.ga.population) + ", " + std::to_string(s0.sim.steps) + " steps of " +
        fmt("%.4g", s0.sim.dt) + " s per evaluation\n";
  md += "- budget: " + plan.budget + "\n";
  md += "- fitness: distance travelled (m). *Final fitness* is each run's best on its own end mesh, which is not "
        "comparable between meshes; *fitness on " + ed + "* is that same genome re-evaluated on " + ed +
        ", one mesh for every run" + (plan.cost.size() > 1 ? " (the densest the table uses)" : "") +
        ". *Transfer ratio*: best after / best before a mesh switch. *Compute*: simulations × mesh cost.\n\n";
  md += "| configuration | schedule | final fitness (end mesh) | fitness on " + ed +
        " | hours | end mesh | mesh switches | transfer ratio | generations | simulations | compute |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const TableRow& r : t.rows) {
    std::string ev = md_stat(r.eval_fitness, "%.4g");
    if (r.eval_diverged > 0) ev += " (" + std::to_string(r.eval_diverged) + " diverged)";
    md += "| " + md_text(r.configuration) + " | " + md_text(r.schedule) + " | " + md_stat(r.final_fitness, "%.4g") +
          " | " + ev + " | " + md_stat(r.hours, "%.4g") + " | " + md_text(r.end_mesh) + " | " +
          md_stat(r.mesh_switches, "%.6g", "%.3g") + " | " + md_stat(r.transfer_ratio, "%.4g") + " | " +
          md_stat(r.generations, "%.6g", "%.3g") + " | " + md_stat(r.simulations, "%.6g", "%.3g") + " | " +
          md_stat(r.compute, "%.4g") + " |\n";
  }
  md += "\n![best (solid) and mean (dashed) fitness of every run](fitness.png)\n\n## Runs\n\n";
  md += "| run | configuration | seed | final fitness | end mesh | fitness on " + ed +
        " | transfer ratios | hours | generations | simulations | compute |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const TableRunResult& r : t.runs)
    md += "| runs/" + md_text(r.name) + " | " + md_text(r.configuration) + " | " + std::to_string(r.seed) + " | " +
          fmt("%.4g", r.final_fitness) + " | " + md_text(r.end_mesh) + " | " +
          (r.eval_diverged ? std::string("diverged") : fmt("%.4g", r.eval_fitness)) + " | " +
          (r.transfer_ratios.empty() ? std::string("–") : ratios_text(r.transfer_ratios, "%.4g", ", ")) + " | " +
          fmt("%.4g", r.hours) + " | " + std::to_string(r.generations) + " | " + fmt("%.6g", r.simulations) + " | " +
          fmt("%.4g", r.compute) + " |\n";

  write_file_atomic(join(dir, "runs.csv"), runs_csv);
  write_file_atomic(join(dir, "table.csv"), csv);
  write_file_atomic(join(dir, "table.md"), md);
}

}  // namespace softgait::evolve::table_detail
