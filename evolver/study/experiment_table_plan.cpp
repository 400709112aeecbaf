// The experiment table's plan: the spec resolved against the bundle, one experiment per run, and
// its record (table.json).
#include <algorithm>

#include "experiment_table_parts.h"
#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/coevolution.h"
#include "softgait/evolve/run.h"

namespace softgait::evolve {

using namespace table_detail;
namespace fs = std::filesystem;

namespace {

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

// Configuration `c` as one experiment: `base` with the schedule and generation (or hour) budget the
// spec's shares of the budget buy at the plan's mesh costs; `schedule` describes it, `planned` is
// its compute (simulations x mesh cost; 0 under an hours budget).
ExperimentSettings planned_configuration(const Spec& spec, const SpecConfiguration& c, const ExperimentSettings& base,
                                         const TablePlan& plan, std::string* schedule_text, double* planned_compute) {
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
  *schedule_text = schedule;
  *planned_compute = planned;
  return s;
}

}  // namespace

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
    std::string schedule;
    double planned = 0;
    const ExperimentSettings s = planned_configuration(spec, c, base, plan, &schedule, &planned);
    const EvolutionSettings& e = s.evolution;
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

}  // namespace softgait::evolve
