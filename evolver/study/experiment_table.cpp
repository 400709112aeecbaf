#include "softgait/evolve/experiment_table.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>
#include <mutex>
#include <set>

#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/parallel.h"
#include "softgait/evolve/evaluator.h"
#include "softgait/evolve/plot.h"
#include "softgait/evolve/run.h"

namespace softgait::evolve {

namespace {

namespace fs = std::filesystem;
using json::Json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr long long kNoGenerationLimit = 100000000;  // parse_experiment's largest generation budget
constexpr const char* kPlanFormat = "softgait-table-plan";
constexpr const char* kEvalFormat = "softgait-table-eval";

std::string join(const std::string& dir, const std::string& name) { return (fs::path(dir) / name).string(); }

std::string fmt(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

// Folder names: lower-case letters and digits, anything else one '-'.
std::string slug_of(const std::string& name) {
  std::string out;
  for (unsigned char c : name) {
    if (std::isalnum(c) && c < 0x80) out += static_cast<char>(std::tolower(c));
    else if (!out.empty() && out.back() != '-') out += '-';
  }
  while (!out.empty() && out.back() == '-') out.pop_back();
  return out;
}

// ---- the spec ------------------------------------------------------------------------------------

struct SpecEntry {
  std::string density, where;  // where: the element, for errors
  double start = 0;            // fraction of the budget
};

struct SpecConfiguration {
  std::string name, slug, where;
  std::vector<SpecEntry> schedule;
};

enum class BudgetKind { Generations, Hours, Evaluations };

struct Spec {
  std::string file, title, bundle, eval_density;
  ExperimentSettings base;
  std::vector<std::uint64_t> seeds;
  BudgetKind kind = BudgetKind::Generations;
  double amount = 0;
  Json budget;
  std::map<std::string, double> cost;  // empty: from vertex counts
  std::vector<SpecConfiguration> configurations;
};

ExperimentSettings parse_base(json::Object& o, const fs::path& spec_dir) {
  if (!o.has("base")) return ExperimentSettings{};
  const Json& b = o.at("base");
  if (b.is_string()) {
    fs::path p(b.get<std::string>());
    if (p.is_relative()) p = spec_dir / p;
    return read_experiment(p.lexically_normal().string());
  }
  if (!b.is_object()) o.fail("base", "expected an experiment file name (relative to the spec) or an experiment object");
  for (const char* key : {"seed", "generations", "hours", "schedule"})
    if (b.contains(key))
      throw Error(o.file(), 0, std::string("base.") + key +
                                   ": set by the table (seeds, budget, configurations), expected it removed");
  try {
    return parse_experiment(b.dump(), o.file());
  } catch (const Error& e) {
    // parse_experiment names keys from the top of its text: put them under "base".
    const std::string what = e.what(), prefix = o.file() + ": ";
    if (what.rfind(prefix, 0) == 0) throw Error(o.file(), 0, "base." + what.substr(prefix.size()));
    throw;
  }
}

Spec parse_spec(const std::string& path) {
  Spec spec;
  spec.file = path;
  const Json root = json::read(path);
  if (!root.is_object()) throw Error(path, 0, "top level: expected an object");
  json::Object o(root, path, "");
  const std::string format = o.string("format");
  if (format != "softgait-table") o.fail("format", "is \"" + format + "\", expected \"softgait-table\"");
  const long long version = o.integer("version", 0, 1000000);
  if (version != 1) o.fail("version", "is " + std::to_string(version) + ", expected 1");
  const fs::path spec_dir = fs::absolute(path).parent_path();
  spec.title = o.string("title", "");
  spec.bundle = o.string("bundle", "");
  if (!spec.bundle.empty() && fs::path(spec.bundle).is_relative())
    spec.bundle = (spec_dir / spec.bundle).lexically_normal().string();
  spec.base = parse_base(o, spec_dir);
  spec.eval_density = o.string("eval_density", "");

  const Json& seeds = o.at("seeds");
  if (!seeds.is_array() || seeds.empty()) o.fail("seeds", "expected a non-empty array of integer seeds");
  for (size_t i = 0; i < seeds.size(); ++i) {
    const Json& s = seeds[i];
    const std::string where = json::item("seeds", i);
    const bool ok = s.is_number_unsigned() || (s.is_number_integer() && s.get<long long>() >= 0);
    if (!ok || s.get<unsigned long long>() > (1ULL << 53))
      throw Error(path, 0, where + ": expected an integer in [0, 2^53], found " + s.dump());
    const std::uint64_t v = s.get<std::uint64_t>();
    if (std::find(spec.seeds.begin(), spec.seeds.end(), v) != spec.seeds.end())
      throw Error(path, 0, where + ": seed " + std::to_string(v) + " appears twice, expected distinct seeds");
    spec.seeds.push_back(v);
  }

  json::Object b = o.object("budget");
  const int kinds = int(b.has("generations")) + int(b.has("hours")) + int(b.has("evaluations"));
  if (kinds != 1)
    o.fail("budget", "expected exactly one of \"generations\", \"hours\" or \"evaluations\" (found " +
                         std::to_string(kinds) + ")");
  if (b.has("generations")) {
    spec.kind = BudgetKind::Generations;
    spec.amount = static_cast<double>(b.integer("generations", 1, kNoGenerationLimit));
  } else if (b.has("hours")) {
    spec.kind = BudgetKind::Hours;
    spec.amount = b.number_in("hours", 1e-6, 1e6);
  } else {
    spec.kind = BudgetKind::Evaluations;
    spec.amount = b.number_in("evaluations", 1, 1e12);
  }
  if (b.has("cost")) {
    json::Object c = b.object("cost");
    if (c.value().empty()) b.fail("cost", "expected an object {density: relative cost}");
    for (const auto& item : c.value().items()) spec.cost[item.key()] = c.number_in(item.key(), 1e-9, 1e9);
    c.finish();
  }
  b.finish();
  spec.budget = b.value();

  const Json& cs = o.at("configurations");
  if (!cs.is_array() || cs.empty()) o.fail("configurations", "expected a non-empty array of {name, schedule}");
  for (size_t i = 0; i < cs.size(); ++i) {
    SpecConfiguration conf;
    conf.where = json::item("configurations", i);
    json::Object c(cs[i], path, conf.where);
    conf.name = c.string("name");
    conf.slug = slug_of(conf.name);
    if (conf.slug.empty()) c.fail("name", "\"" + conf.name + "\" has no letter or digit, expected one (it names the run folders)");
    for (const SpecConfiguration& other : spec.configurations) {
      if (other.name == conf.name) c.fail("name", "\"" + conf.name + "\" appears twice, expected distinct names");
      if (other.slug == conf.slug)
        c.fail("name", "\"" + conf.name + "\" gives the same folder name \"" + conf.slug + "\" as " + other.where +
                           " (\"" + other.name + "\"), expected names that differ in their letters or digits");
    }
    const Json& sch = c.at("schedule");
    if (!sch.is_array() || sch.empty()) c.fail("schedule", "expected a non-empty array of {density, start_fraction}");
    for (size_t j = 0; j < sch.size(); ++j) {
      SpecEntry e;
      e.where = json::item(c.where("schedule"), j);
      json::Object eo(sch[j], path, e.where);
      e.density = eo.string("density");
      if (j == 0) {
        e.start = eo.number_in("start_fraction", 0, 1, 0);
        if (e.start != 0) eo.fail("start_fraction", "expected 0 (or none) for the first density");
      } else {
        if (!eo.has("start_fraction"))
          eo.fail("start_fraction", "missing, expected the fraction of the budget (0 < f < 1) after which \"" +
                                        e.density + "\" starts");
        e.start = eo.number_in("start_fraction", 0, 1);
        const SpecEntry& prev = conf.schedule.back();
        if (!(e.start > prev.start) || !(e.start < 1))
          eo.fail("start_fraction", fmt("%g", e.start) + ", expected a fraction above the entry before's (" +
                                        fmt("%g", prev.start) + ") and below 1");
        if (e.density == prev.density) eo.fail("density", "\"" + e.density + "\" again, expected another mesh than the entry before");
      }
      eo.finish();
      conf.schedule.push_back(e);
    }
    c.finish();
    spec.configurations.push_back(conf);
  }
  o.finish();
  return spec;
}

// ---- plan ----------------------------------------------------------------------------------------

std::string describe_budget(const TablePlan& plan, const Json& budget, const ExperimentSettings& base) {
  std::vector<std::pair<double, std::string>> by_cost;
  for (const auto& [d, c] : plan.cost) by_cost.emplace_back(c, d);
  std::sort(by_cost.begin(), by_cost.end());
  std::string cost;
  for (const auto& [c, d] : by_cost) cost += (cost.empty() ? "" : ", ") + d + " " + fmt("%.3g", c);
  if (budget.contains("generations")) return std::to_string(budget["generations"].get<long long>()) + " generations per run";
  if (budget.contains("hours")) return fmt("%g", budget["hours"].get<double>()) + " wall-clock hours per run";
  return fmt("%g", budget["evaluations"].get<double>()) + " simulations × mesh cost per run (as the run makes them: " +
         std::to_string(base.evolution.ga.population) + " at generation 0 and on a new mesh, the children after; " +
         "cost of one simulation: " + cost + ")";
}

// The first place where two JSON values differ, as an element path; "" when equal.
std::string first_difference(const Json& a, const Json& b, const std::string& path) {
  if (a.is_object() && b.is_object()) {
    for (const auto& item : a.items()) {
      const std::string p = path.empty() ? item.key() : path + "." + item.key();
      if (!b.contains(item.key())) return p;
      const std::string d = first_difference(item.value(), b[item.key()], p);
      if (!d.empty()) return d;
    }
    for (const auto& item : b.items())
      if (!a.contains(item.key())) return path.empty() ? item.key() : path + "." + item.key();
    return "";
  }
  if (a.is_array() && b.is_array()) {
    for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
      const std::string d = first_difference(a[i], b[i], json::item(path, i));
      if (!d.empty()) return d;
    }
    return a.size() == b.size() ? "" : path + " (length)";
  }
  return a == b ? "" : path;
}

const Json* value_at(const Json& root, const std::string& path) {
  const Json* v = &root;
  size_t i = 0;
  while (i < path.size() && v) {
    if (path[i] == '.') { ++i; continue; }
    if (path[i] == '[') {
      const size_t end = path.find(']', i);
      const size_t k = std::stoul(path.substr(i + 1, end - i - 1));
      v = v->is_array() && k < v->size() ? &(*v)[k] : nullptr;
      i = end + 1;
      continue;
    }
    const size_t end = path.find_first_of(".[", i);
    const std::string key = path.substr(i, end == std::string::npos ? std::string::npos : end - i);
    v = v->is_object() && v->contains(key) ? &(*v)[key] : nullptr;
    i = end == std::string::npos ? path.size() : end;
  }
  return v;
}

// ---- reading a finished run ----------------------------------------------------------------------

struct EvalRecord {
  bool valid = false;
  double fitness = 0;
  bool diverged = false;
};

std::string eval_file(const std::string& dir, const PlannedRun& run) { return join(join(dir, "evals"), run.name + ".json"); }

// The cached re-evaluation of a run's best.json, valid only for that exact best.json, density and steps.
EvalRecord read_eval(const std::string& path, const std::string& best_hash, const std::string& density, long steps) {
  EvalRecord r;
  std::error_code ec;
  if (!fs::exists(path, ec)) return r;
  try {
    const Json e = json::read(path);
    if (e.value("format", "") != kEvalFormat || e.value("best_hash", "") != best_hash ||
        e.value("density", "") != density || e.value("steps", -1L) != steps || !e["fitness"].is_number())
      return r;
    r.fitness = e["fitness"].get<double>();
    r.diverged = e.value("status", "") == "diverged";
    r.valid = true;
  } catch (const std::exception&) {
    // A damaged cache entry is evaluated again.
  }
  return r;
}

double best_fitness(const std::string& best_path) {
  const Json b = json::read(best_path);
  if (!b.is_object() || !b.contains("fitness") || !b["fitness"].is_number())
    throw Error(best_path, 0, "fitness: missing, expected the run's best fitness");
  return b["fitness"].get<double>();
}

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

// ---- output files --------------------------------------------------------------------------------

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

void write_outputs(const std::string& dir, const TableResult& t) {
  const TablePlan& plan = t.plan;
  // The plot first: it is the step that can fail (gnuplot), and then no table is written either.
  PlotOptions po;
  po.out_png = join(dir, "fitness.png");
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

std::string duration(double seconds) {
  const long s = static_cast<long>(std::max(0.0, seconds));
  char b[32];
  std::snprintf(b, sizeof b, "%ldh%02ldm%02lds", s / 3600, s / 60 % 60, s % 60);
  return b;
}

}  // namespace

// ---- public --------------------------------------------------------------------------------------

TablePlan plan_table(const TableOptions& options) {
  if (options.spec.empty()) throw Error("experiment: expected a table spec (TABLE.json)");
  const Spec spec = parse_spec(options.spec);
  TablePlan plan;
  plan.spec = fs::absolute(options.spec).lexically_normal().string();
  plan.title = spec.title;
  plan.bundle = options.bundle.empty() ? spec.bundle : fs::absolute(options.bundle).lexically_normal().string();
  if (plan.bundle.empty())
    throw Error(spec.file, 0, "bundle: missing, expected a \"bundle\" key (relative to the spec) or --bundle");
  Overrides overrides;
  overrides.steps = options.steps;
  const ExperimentSettings base = apply_overrides(spec.base, overrides);
  const Bundle bundle = read_bundle(plan.bundle);
  plan.bundle_hash = bundle_hash(bundle.manifest);

  // Densities: every name in the bundle; the cost of one evaluation from the spec or the vertex count.
  std::map<std::string, long long> vertices;
  std::string names;
  for (const DensityInfo& d : bundle.manifest.densities) {
    vertices[d.name] = d.vertex_count;
    names += (names.empty() ? "" : ", ") + d.name;
  }
  auto check_density = [&](const std::string& density, const std::string& where) {
    if (!vertices.count(density))
      throw Error(spec.file, 0, where + ": \"" + density + "\" is not a density of the bundle " + plan.bundle +
                                    " (it has " + names + ")");
  };
  std::vector<std::string> used;
  for (const SpecConfiguration& c : spec.configurations)
    for (const SpecEntry& e : c.schedule) {
      check_density(e.density, e.where + ".density");
      if (std::find(used.begin(), used.end(), e.density) == used.end()) used.push_back(e.density);
    }
  if (!spec.cost.empty()) {
    for (const auto& [d, c] : spec.cost)
      if (std::find(used.begin(), used.end(), d) == used.end())
        throw Error(spec.file, 0, "budget.cost." + d + ": \"" + d + "\" is not used by any configuration");
    for (const std::string& d : used) {
      if (!spec.cost.count(d))
        throw Error(spec.file, 0, "budget.cost: no cost for \"" + d + "\", expected one for every density the configurations use");
      plan.cost[d] = spec.cost.at(d);
    }
  } else {
    long long cheapest = 0;
    for (const std::string& d : used) cheapest = cheapest ? std::min(cheapest, vertices[d]) : vertices[d];
    for (const std::string& d : used) plan.cost[d] = static_cast<double>(vertices[d]) / static_cast<double>(cheapest);
  }
  plan.eval_density = spec.eval_density;
  if (plan.eval_density.empty()) {
    for (const std::string& d : used)
      if (plan.eval_density.empty() || vertices[d] > vertices[plan.eval_density]) plan.eval_density = d;
  } else {
    check_density(plan.eval_density, "eval_density");
  }
  plan.budget = describe_budget(plan, spec.budget, spec.base);

  // Everything is checked (densities compiled, same muscles on every scheduled mesh) before any
  // file is written.
  std::vector<std::string> compile = used;
  if (std::find(compile.begin(), compile.end(), plan.eval_density) == compile.end()) compile.push_back(plan.eval_density);
  const Problem problem(bundle, compile, base.sim);
  SerialEvaluator serial;
  for (const SpecConfiguration& c : spec.configurations) {
    ExperimentSettings s = base;
    EvolutionSettings& e = s.evolution;
    e.schedule.clear();
    e.hours = 0;
    std::string schedule;
    double planned = 0;
    long long start = 0;
    // The compute generation g costs: the simulations the run will make in it, by mesh cost.
    auto cost_of = [&](long long g) {
      double cost = 0;
      for (const auto& [density, count] : planned_simulations(e, g))
        cost += static_cast<double>(count) * plan.cost.at(density);
      return cost;
    };
    const size_t n = c.schedule.size();
    for (size_t i = 0; i < n; ++i) {
      const SpecEntry& se = c.schedule[i];
      const double share = (i + 1 < n ? c.schedule[i + 1].start : 1.0) - se.start;
      ScheduleEntry entry{se.density, start, -1};
      std::string when = "g" + std::to_string(start);
      if (spec.kind == BudgetKind::Hours) {
        entry.start_generation = i == 0 ? 0 : -1;
        entry.start_hour = i == 0 ? -1 : se.start * spec.amount;
        when = fmt("%.4g", se.start * spec.amount) + " h";
        e.schedule.push_back(entry);
      } else {
        e.schedule.push_back(entry);
        long long g = 0;
        double buys = 0;  // generations this entry's share buys, for the error below
        if (spec.kind == BudgetKind::Generations) {
          buys = share * spec.amount;
          g = std::llround((se.start + share) * spec.amount) - std::llround(se.start * spec.amount);
          for (long long k = 0; k < g; ++k) planned += cost_of(start + k);
        } else {
          // Evaluations: the generations that bring the compute planned so far closest to the
          // budget's share up to the end of this entry (rounding does not accumulate over entries).
          const double target = (se.start + share) * spec.amount;
          for (;;) {
            const double next = cost_of(start + g);
            if (next <= 0)
              throw Error(spec.file, 0, "base.cull_fraction: " + fmt("%g", base.evolution.ga.cull_fraction) +
                                            " breeds no child, so generations cost nothing; expected a larger "
                                            "cull_fraction or a \"generations\" budget");
            if (planned + 0.5 * next >= target) break;
            planned += next;
            ++g;
          }
          if (g < 1) buys = (target - planned) / cost_of(start);
        }
        if (g < 1)
          throw Error(spec.file, 0, se.where + ": \"" + se.density + "\" gets no generation (its share " +
                                        fmt("%.3g", share) + " of the budget buys " + fmt("%.3g", buys) +
                                        " generations), expected a larger share or budget");
        start += g;
      }
      schedule += (i ? " → " : "") + se.density + (i ? " (" + when + ")" : "");
    }
    e.generations = spec.kind == BudgetKind::Hours ? kNoGenerationLimit : start;
    if (spec.kind == BudgetKind::Hours) e.hours = spec.amount;
    try {
      const Evolution check(e, problem, serial);
    } catch (const Error& err) {
      throw Error(spec.file, 0, c.where + " (\"" + c.name + "\"): " + err.what());
    }
    plan.configurations.push_back(c.name);
    plan.schedules.push_back(schedule);
    for (std::uint64_t seed : spec.seeds) {
      PlannedRun run;
      run.configuration = c.name;
      run.seed = seed;
      run.name = c.slug + "-s" + std::to_string(seed);
      run.settings = s;
      run.settings.evolution.seed = seed;
      run.planned_compute = spec.kind == BudgetKind::Hours ? 0 : planned;
      plan.runs.push_back(run);
    }
  }
  return plan;
}

std::string format_table_plan(const TablePlan& plan) {
  Json o = Json::object();
  o["format"] = kPlanFormat;
  o["version"] = 1;
  o["spec"] = plan.spec;
  o["title"] = plan.title;
  o["bundle"] = plan.bundle;
  o["bundle_hash"] = plan.bundle_hash;
  o["budget"] = plan.budget;
  Json cost = Json::object();
  for (const auto& [d, c] : plan.cost) cost[d] = c;
  o["cost"] = cost;
  o["eval_density"] = plan.eval_density;
  Json confs = Json::array();
  for (size_t i = 0; i < plan.configurations.size(); ++i)
    confs.push_back({{"name", plan.configurations[i]}, {"schedule", plan.schedules[i]}});
  o["configurations"] = confs;
  Json runs = Json::array();
  for (const PlannedRun& r : plan.runs) {
    Json j = Json::object();
    j["configuration"] = r.configuration;
    j["seed"] = r.seed;
    j["run"] = "runs/" + r.name;
    if (r.planned_compute > 0) j["planned_compute"] = r.planned_compute;
    j["experiment"] = json::parse(format_experiment(r.settings), "experiment");
    runs.push_back(j);
  }
  o["runs"] = runs;
  return json::dump(o);
}

TableResult run_table(const TableOptions& options) {
  if (mpi_launch_size() > 1)
    throw Error("experiment: not supported under mpirun (it runs many runs one after another); run it without "
                "mpirun, with --threads");
  if (options.out.empty()) throw Error("-o: expected a table folder");
  TableResult result;
  result.plan = plan_table(options);
  const TablePlan& plan = result.plan;
  const std::string dir = options.out;
  const std::string plan_path = join(dir, "table.json");
  const std::string plan_text = format_table_plan(plan);
  auto say = [&](const std::string& line) {
    if (options.progress) options.progress(line);
  };

  // A new or empty folder, or one this table made (its table.json equals the plan, the spec path aside).
  std::error_code ec;
  bool have_plan = false;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) throw Error(dir, 0, "exists and is not a folder, expected a table folder");
    if (!fs::is_empty(dir, ec)) {
      if (!fs::exists(plan_path, ec))
        throw Error(dir, 0, "exists, is not empty and is not a table folder (no table.json), expected a new or empty "
                            "folder, or a table folder to continue");
      Json had = json::read(plan_path), now = json::parse(plan_text, plan_path);
      if (!had.is_object() || had.value("format", "") != kPlanFormat)
        throw Error(plan_path, 0, "format: expected \"" + std::string(kPlanFormat) + "\" (is " + dir + " a table folder?)");
      had.erase("spec");
      now.erase("spec");
      const std::string d = first_difference(had, now, "");
      if (!d.empty()) {
        const Json* a = value_at(had, d);
        const Json* b = value_at(now, d);
        throw Error(plan_path, 0, d + ": " + (a ? a->dump() : "absent") + " in this table folder, " +
                                      (b ? b->dump() : "absent") + " from " + options.spec +
                                      " and the flags; expected the same table to continue it (use a new folder "
                                      "for a changed table)");
      }
      have_plan = true;
    }
  }
  fs::create_directories(join(dir, "runs"), ec);
  fs::create_directories(join(dir, "experiments"), ec);
  fs::create_directories(join(dir, "evals"), ec);
  if (ec) throw Error(dir, 0, "cannot create the table folder: " + ec.message());
  if (!have_plan) write_file_atomic(plan_path, plan_text);

  const size_t total = plan.runs.size();
  bool all_finished = true;
  for (size_t i = 0; i < total; ++i) {
    const PlannedRun& run = plan.runs[i];
    const std::string label = std::to_string(i + 1) + "/" + std::to_string(total) + " " + run.configuration + " s" +
                              std::to_string(run.seed);
    const std::string run_dir = join(join(dir, "runs"), run.name);
    const std::string experiment = join(join(dir, "experiments"), run.name + ".json");
    const std::string experiment_text = format_experiment(run.settings);
    if (!fs::exists(experiment, ec) || read_file(experiment) != experiment_text) write_file_atomic(experiment, experiment_text);
    const bool by_hours = run.settings.evolution.hours > 0;
    ProgressCallback progress = [&](const Progress& p) {
      const GenerationRecord& r = p.record;
      char b[256];
      std::snprintf(b, sizeof b, "  gen %lld%s  phase %s  density %s  best %.4g  mean %.4g  %.2f eval/s  %s left",
                    r.generation + 1, by_hours ? "" : ("/" + std::to_string(p.generations)).c_str(),
                    to_string(r.phase).c_str(), r.density.c_str(), r.best, r.mean, p.evaluations_per_second,
                    duration(p.seconds_left).c_str());
      say("[" + label + "]" + b);
    };

    // A folder without config.json holds at most a killed writer's temporaries: start again.
    if (fs::exists(run_dir, ec) && !fs::exists(join(run_dir, "config.json"), ec)) {
      for (const auto& entry : fs::directory_iterator(run_dir))
        if (entry.path().filename().string().find(".tmp-") == std::string::npos)
          throw Error(run_dir, 0, "has no config.json but holds " + entry.path().filename().string() +
                                      ", expected a run folder of this table; remove it to start the run again");
      fs::remove_all(run_dir, ec);
    }
    RunSummary summary;
    std::string status;
    if (!fs::exists(run_dir, ec)) {
      const long long g = run.settings.evolution.generations;
      say("run " + label + ": start runs/" + run.name +
          (by_hours ? fmt(" (%g h)", run.settings.evolution.hours) : " (" + std::to_string(g) + " generations)"));
      RunOptions ro;
      ro.bundle = plan.bundle;
      ro.config = experiment;
      ro.out = run_dir;
      ro.threads = options.threads;
      ro.stop_after = options.stop_after;
      ro.progress = progress;
      summary = start_run(ro);
      status = "started";
    } else {
      const RunConfig rc = read_run_config(join(run_dir, "config.json"));
      if (format_experiment(rc.settings) != experiment_text)
        throw Error(join(run_dir, "config.json"), 0,
                    "is not the experiment this table plans for the run (" + experiment +
                        "), expected the run folder this table made; remove it to run it again");
      summary = resume_run(run_dir, options.threads, progress, options.stop_after,
                           [&](const std::string& w) { say("[" + label + "] warning: " + w); });
      status = summary.generations_run == 0 && summary.finished ? "skipped" : "resumed";
      if (status == "resumed") say("run " + label + ": resumed runs/" + run.name);
    }
    TableRunResult r;
    r.configuration = run.configuration;
    r.name = run.name;
    r.seed = run.seed;
    r.status = status;
    r.finished = summary.finished;
    all_finished = all_finished && summary.finished;
    const std::string what = status == "skipped" ? "finished before, skipped" : summary.finished ? "finished" : "stopped";
    say("run " + label + ": " + what + ", " + std::to_string(summary.next_generation) + " generations (" +
        std::to_string(summary.generations_run) + " now), best " + fmt("%.4g", summary.best.fitness) + " on " +
        summary.best.density);
    result.runs.push_back(r);
  }
  if (!all_finished) return result;  // stop_after: nothing is summarised until every run is finished

  // Re-evaluate every run's final best on the eval density (cached by the exact best.json).
  struct Job {
    size_t run;
    std::string best, hash;
  };
  std::vector<Job> jobs;
  std::vector<EvalRecord> evals(total);
  for (size_t i = 0; i < total; ++i) {
    const std::string best = join(join(join(dir, "runs"), plan.runs[i].name), "best.json");
    const std::string hash = content_hash(read_file(best));
    evals[i] = read_eval(eval_file(dir, plan.runs[i]), hash, plan.eval_density, plan.runs[i].settings.sim.steps);
    if (!evals[i].valid) jobs.push_back({i, best, hash});
  }
  std::mutex mutex;
  parallel_for(jobs.size(), options.threads, [&](size_t k) {
    const Job& job = jobs[k];
    const PlannedRun& run = plan.runs[job.run];
    EvalOptions eo;
    eo.bundle = plan.bundle;
    eo.genome = job.best;
    eo.density = plan.eval_density;
    eo.config = join(join(join(dir, "runs"), run.name), "config.json");
    const EvalReport rep = evaluate_genome(eo);
    Json e = Json::object();
    e["format"] = kEvalFormat;
    e["best_hash"] = job.hash;
    e["density"] = rep.density;
    e["steps"] = rep.steps;
    e["fitness"] = rep.fitness;
    e["distance"] = std::isfinite(rep.distance) ? Json(rep.distance) : Json(nullptr);
    e["status"] = rep.status;
    if (!rep.reason.empty()) e["reason"] = rep.reason;
    e["seconds"] = rep.seconds;
    write_file_atomic(eval_file(dir, run), json::dump(e));
    std::lock_guard<std::mutex> lock(mutex);
    evals[job.run] = {true, rep.fitness, rep.status == "diverged"};
    say("eval " + std::to_string(job.run + 1) + "/" + std::to_string(total) + " " + run.configuration + " s" +
        std::to_string(run.seed) + ": best on " + rep.density + ": fitness " + fmt("%.4g", rep.fitness) + ", " +
        rep.status + ", " + fmt("%.1f s", rep.seconds));
  });

  // Read every run folder (read_run: log.csv, events.jsonl) and summarise per configuration.
  for (size_t i = 0; i < total; ++i) {
    TableRunResult& r = result.runs[i];
    const std::string run_dir = join(join(dir, "runs"), r.name);
    const RunData data = read_run(run_dir);
    if (data.log.empty()) throw Error(join(run_dir, "log.csv"), 0, "has no generations, expected a finished run");
    r.generations = static_cast<long>(data.log.size());
    r.end_mesh = data.log.back().density;
    r.mesh_switches = static_cast<int>(data.mesh_switches.size());
    for (const SwitchEvent& s : data.mesh_switches) r.transfer_ratios.push_back(s.transfer_ratio);
    r.hours = data.log.back().wall_seconds / 3600.0;
    for (const LogRow& row : data.log) {
      r.simulations += static_cast<double>(row.evaluations);
      const auto c = plan.cost.find(row.density);
      r.compute += static_cast<double>(row.evaluations) * (c == plan.cost.end() ? kNaN : c->second);
    }
    // A switch generation's log row counts all its simulations on the new mesh; those on the old
    // one (the event's simulations_from; all of them counted new when the event lacks it) cost less.
    for (const SwitchEvent& s : data.mesh_switches)
      if (s.simulations_from > 0 && plan.cost.count(s.from) && plan.cost.count(s.to))
        r.compute -= static_cast<double>(s.simulations_from) * (plan.cost.at(s.to) - plan.cost.at(s.from));
    r.final_fitness = best_fitness(join(run_dir, "best.json"));
    r.eval_fitness = evals[i].fitness;
    r.eval_diverged = evals[i].diverged;
  }
  for (size_t c = 0; c < plan.configurations.size(); ++c) {
    TableRow row;
    row.configuration = plan.configurations[c];
    row.schedule = plan.schedules[c];
    std::vector<double> gens, switches, fit, eval, ratio, hours, sims, compute;
    std::vector<std::string> ends;
    for (const TableRunResult& r : result.runs) {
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
    result.rows.push_back(row);
  }
  write_outputs(dir, result);
  result.complete = true;
  return result;
}

}  // namespace softgait::evolve
