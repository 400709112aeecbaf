// Experiment tables (evolver/study/experiment_table.cpp): the table's rows are the mean and standard
// deviation over seeds of what the run folders hold; Markdown and CSV agree; the plot exists; bad
// specs give one-line errors naming the element and create nothing; a foreign folder is refused; a
// re-run continues unfinished runs to the uninterrupted result and skips finished ones.
#include "softgait/evolve/experiment_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <sstream>

#include "run_test_util.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/evolve/plot.h"

using namespace softgait;
using namespace softgait::evolve;
using namespace softgait::evolve::test;

namespace {

// Voxel quadruped (low: 56 vertices, medlow: 261, so medlow costs 261/56 = 4.66 low evaluations).
// Budget 48 simulations × cost, population 4, 2 survivors, phases of 2 generations: generation 0
// costs 4 simulations, a phase switch 3, other generations 2 (the children), a mesh switch 4 more
// on the new mesh. Static low: 4 2 3 2 3 2 ... reaches 49 at 19 generations; static medlow:
// (4 2 3 2) × 4.66 = 51.3 at 4; low -> medlow: 9 generations on low (24 of the 24 low half), then
// generation 9 costs 2 + 4 × 4.66 (44.6 in all) and one more would reach 58.6: 10 in all.
const char* kSpec = R"({
  "format": "softgait-table", "version": 1, "title": "voxel table",
  "bundle": "voxel.bundle",
  "base": { "mode": "coevolution", "population": 4, "generations_per_phase": 2, "cull_fraction": 0.5, "steps": 20 },
  "seeds": [1, 2],
  "budget": { "evaluations": 48 },
  "configurations": [
    { "name": "static low", "schedule": [ { "density": "low" } ] },
    { "name": "static medlow", "schedule": [ { "density": "medlow" } ] },
    { "name": "scalable low→medlow", "schedule": [ { "density": "low" }, { "density": "medlow", "start_fraction": 0.5 } ] }
  ]
})";

struct Fixture {
  TempDir t;
  std::string bundle, spec;
  Fixture() {
    bundle = write_voxel_bundle(t / "voxel.bundle");
    spec = write_text(t / "table.json", kSpec);
  }
  TableOptions options(const std::string& out, long long stop_after = -1) const {
    TableOptions o;
    o.spec = spec;
    o.out = out;
    o.threads = 2;
    o.stop_after = stop_after;
    return o;
  }
};

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

// CSV rows as maps column -> text (the test's names hold no commas or quotes).
std::vector<std::map<std::string, std::string>> read_csv(const std::string& path) {
  std::istringstream in(read_file(path));
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = split(line, ',');
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = split(line, ',');
    EXPECT_EQ(f.size(), header.size()) << line;
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < f.size(); ++i) row[header[i]] = f[i];
    rows.push_back(row);
  }
  return rows;
}

double num(const std::string& s) { return s.empty() ? std::nan("") : std::stod(s); }

void expect_close(double expected, const std::string& csv, const std::string& what) {
  if (std::isnan(expected)) {
    EXPECT_TRUE(csv.empty()) << what << ": " << csv;
    return;
  }
  EXPECT_NEAR(num(csv), expected, 1e-8 * std::max(1.0, std::fabs(expected))) << what;
}

struct MeanStd {
  double mean, std;
};
MeanStd mean_std(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - m) * (x - m);
  return {m, v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : std::nan("")};
}

std::string printed(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}
std::string g4(double v) { return printed("%.4g", v); }

// Every file below `dir` with its contents, except wall-clock-dependent ones.
std::map<std::string, std::string> logs_of(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir + "/runs")) {
    const std::string run = e.path().string();
    out[e.path().filename().string() + "/log.csv"] = log_without_time(run);
    out[e.path().filename().string() + "/events.jsonl"] = read_file(run + "/events.jsonl");
    out[e.path().filename().string() + "/best.json"] = read_file(run + "/best.json");
  }
  return out;
}

}  // namespace

TEST(ExperimentTable, RowsAreMeanAndStdOverSeedsOfTheRunFolders) {
  Fixture f;
  const std::string out = f.t / "table";
  const TableResult result = run_table(f.options(out));
  ASSERT_TRUE(result.complete);
  EXPECT_EQ(result.plan.eval_density, "medlow");  // the densest mesh any configuration uses
  std::map<std::string, double> vertices;
  for (const DensityInfo& d : read_bundle(f.bundle).manifest.densities) vertices[d.name] = double(d.vertex_count);
  const double medlow_cost = vertices.at("medlow") / vertices.at("low");
  EXPECT_DOUBLE_EQ(result.plan.cost.at("low"), 1.0);
  EXPECT_DOUBLE_EQ(result.plan.cost.at("medlow"), medlow_cost);

  const auto rows = read_csv(out + "/table.csv");
  ASSERT_EQ(rows.size(), 3u);
  const std::map<std::string, long> generations{{"static low", 19}, {"static medlow", 4}, {"scalable low→medlow", 10}};
  const std::map<std::string, std::string> slugs{
      {"static low", "static-low"}, {"static medlow", "static-medlow"}, {"scalable low→medlow", "scalable-low-medlow"}};
  for (const auto& row : rows) {
    const std::string name = row.at("configuration");
    SCOPED_TRACE(name);
    ASSERT_TRUE(slugs.count(name));
    EXPECT_EQ(row.at("seeds"), "2");
    std::vector<double> fit, eval, hours, gens, sims, compute, switches;
    std::string end;
    for (int seed : {1, 2}) {
      const std::string run = out + "/runs/" + slugs.at(name) + "-s" + std::to_string(seed);
      const json::Json best = json::read(run + "/best.json");
      fit.push_back(best["fitness"].get<double>());
      end = best["density"].get<std::string>();
      EvalOptions eo;
      eo.bundle = f.bundle;
      eo.genome = run + "/best.json";
      eo.density = "medlow";
      eo.config = run + "/config.json";
      eval.push_back(evaluate_genome(eo).fitness);
      // log.csv by hand: generation,phase,density,best,mean,diverged,evaluations,wall_seconds
      std::istringstream in(read_file(run + "/log.csv"));
      std::string line;
      std::getline(in, line);
      double s = 0, c = 0, wall = 0;
      long n = 0;
      std::string previous;
      while (std::getline(in, line)) {
        const auto fields = split(line, ',');
        const double sims = std::stod(fields[6]);
        s += sims;
        if (!previous.empty() && fields[2] != previous) {
          // The switch generation: the population's 4 on medlow, the rest (children) still on low.
          c += 4 * medlow_cost + (sims - 4);
        } else {
          c += sims * (fields[2] == "medlow" ? medlow_cost : 1.0);
        }
        previous = fields[2];
        wall = std::stod(fields[7]);
        ++n;
      }
      EXPECT_EQ(n, generations.at(name));
      // The planner counted the simulations the run made (fewer only where a cache hit saved one).
      for (const PlannedRun& r : result.plan.runs)
        if (r.configuration == name && r.seed == static_cast<std::uint64_t>(seed)) {
          EXPECT_LE(c, r.planned_compute + 1e-9);
          EXPECT_GE(c, 0.8 * r.planned_compute);  // 20-step fitness often repeats a phase's best
        }
      gens.push_back(static_cast<double>(n));
      sims.push_back(s);
      compute.push_back(c);
      hours.push_back(wall / 3600.0);
      long mesh_events = 0;
      std::istringstream ev(read_file(run + "/events.jsonl"));
      while (std::getline(ev, line)) mesh_events += line.find("\"event\":\"mesh\"") != std::string::npos;
      switches.push_back(static_cast<double>(mesh_events));
    }
    EXPECT_EQ(row.at("end_mesh"), end);
    EXPECT_EQ(row.at("end_mesh"), name == "static low" ? "low" : "medlow");
    EXPECT_EQ(row.at("eval_density"), "medlow");
    expect_close(mean_std(fit).mean, row.at("final_fitness_mean"), "final fitness mean");
    expect_close(mean_std(fit).std, row.at("final_fitness_std"), "final fitness std");
    expect_close(mean_std(eval).mean, row.at("eval_fitness_mean"), "eval fitness mean");
    expect_close(mean_std(eval).std, row.at("eval_fitness_std"), "eval fitness std");
    expect_close(mean_std(hours).mean, row.at("hours_mean"), "hours mean");
    expect_close(mean_std(gens).mean, row.at("generations_mean"), "generations");
    expect_close(mean_std(sims).mean, row.at("simulations_mean"), "simulations");
    expect_close(mean_std(compute).mean, row.at("compute_mean"), "compute mean");
    expect_close(mean_std(compute).std, row.at("compute_std"), "compute std");
    expect_close(mean_std(switches).mean, row.at("mesh_switches_mean"), "mesh switches");
    EXPECT_EQ(num(row.at("mesh_switches_mean")), name == "scalable low→medlow" ? 1 : 0);
    if (name != "scalable low→medlow") {
      EXPECT_EQ(row.at("transfer_ratio_mean"), "");
    }
    // On its own end mesh a static medlow run's best re-evaluates to its recorded fitness.
    if (name == "static medlow") {
      expect_close(mean_std(fit).mean, row.at("eval_fitness_mean"), "medlow = medlow");
    }
  }

  // The Markdown table's cells are the CSV's numbers.
  std::istringstream md(read_file(out + "/table.md"));
  std::string line;
  std::vector<std::vector<std::string>> md_rows;
  while (std::getline(md, line)) {
    if (line.rfind("| run ", 0) == 0) break;  // the per-run table follows
    if (line.rfind("| ", 0) == 0 && line.find("---") == std::string::npos && line.rfind("| configuration", 0) != 0) {
      std::vector<std::string> cells;
      for (std::string c : split(line.substr(2, line.size() - 4), '|')) {
        while (!c.empty() && c.back() == ' ') c.pop_back();
        while (!c.empty() && c.front() == ' ') c.erase(0, 1);
        cells.push_back(c);
      }
      md_rows.push_back(cells);
    }
  }
  ASSERT_EQ(md_rows.size(), rows.size());
  auto stat = [](const std::string& mean, const std::string& sd) {
    std::string s = g4(num(mean));
    if (!sd.empty() && num(sd) != 0) s += " ± " + g4(num(sd));
    return s;
  };
  // The Markdown prints the exact value to 4 digits, the CSV to 10. Re-rounding the CSV's value can
  // differ in the 4th digit when it lands on a rounding midpoint (wall times in whole milliseconds
  // often do), so a cell that is not the re-rounded text must still be within half a unit of the
  // 4th digit of the CSV's value, part by part.
  auto same_stat = [&](const std::string& cell, const std::string& mean, const std::string& sd) -> ::testing::AssertionResult {
    const std::string want = stat(mean, sd);
    if (cell == want) return ::testing::AssertionSuccess();
    const std::string sep = " ± ";
    auto parts = [&](const std::string& t) {
      const size_t at = t.find(sep);
      return at == std::string::npos ? std::vector<std::string>{t} : std::vector<std::string>{t.substr(0, at), t.substr(at + sep.size())};
    };
    const std::vector<std::string> got = parts(cell), ref = parts(want);
    const std::vector<double> exact = {num(mean), sd.empty() ? 0.0 : num(sd)};
    if (got.size() != ref.size()) return ::testing::AssertionFailure() << "'" << cell << "' against '" << want << "'";
    for (size_t k = 0; k < got.size(); ++k) {
      const double unit = std::pow(10.0, std::floor(std::log10(std::abs(exact[k]))) - 3);
      if (!(std::abs(num(got[k]) - exact[k]) <= 0.5 * unit * (1 + 1e-9)))
        return ::testing::AssertionFailure() << "'" << cell << "' against the CSV's " << mean << " ± " << sd;
    }
    return ::testing::AssertionSuccess();
  };
  for (size_t i = 0; i < rows.size(); ++i) {
    SCOPED_TRACE(md_rows[i][0]);
    ASSERT_EQ(md_rows[i].size(), 11u);
    EXPECT_EQ(md_rows[i][0], rows[i].at("configuration"));
    EXPECT_EQ(md_rows[i][1], rows[i].at("schedule"));
    EXPECT_TRUE(same_stat(md_rows[i][2], rows[i].at("final_fitness_mean"), rows[i].at("final_fitness_std")));
    EXPECT_TRUE(same_stat(md_rows[i][3], rows[i].at("eval_fitness_mean"), rows[i].at("eval_fitness_std")));
    EXPECT_TRUE(same_stat(md_rows[i][4], rows[i].at("hours_mean"), rows[i].at("hours_std")));
    EXPECT_EQ(md_rows[i][5], rows[i].at("end_mesh"));
    EXPECT_TRUE(same_stat(md_rows[i][10], rows[i].at("compute_mean"), rows[i].at("compute_std")));
    // Counts: the whole mean, the standard deviation to 3 digits.
    std::string sims = printed("%.6g", num(rows[i].at("simulations_mean")));
    if (!rows[i].at("simulations_std").empty() && num(rows[i].at("simulations_std")) != 0)
      sims += " ± " + printed("%.3g", num(rows[i].at("simulations_std")));
    EXPECT_EQ(md_rows[i][9], sims);
  }
  EXPECT_EQ(rows[2].at("schedule"), "low → medlow (g9)");

  // runs.csv: one row per (configuration, seed); the plot is a PNG.
  EXPECT_EQ(read_csv(out + "/runs.csv").size(), 6u);
  const std::string png = read_file(out + "/fitness.png");
  ASSERT_GT(png.size(), 1000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  for (const auto& e : fs::directory_iterator(out)) EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos);
}

// The table in `a` equals the table the spec gives in one call, run into `b` (wall times aside).
void expect_same_as_one_call(const Fixture& f, const std::string& a, const std::string& b) {
  ASSERT_TRUE(run_table(f.options(b)).complete);
  EXPECT_EQ(logs_of(a), logs_of(b));
  const auto ta = read_csv(a + "/table.csv"), tb = read_csv(b + "/table.csv");
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i)
    for (const char* k : {"final_fitness_mean", "final_fitness_std", "eval_fitness_mean", "compute_mean"})
      EXPECT_EQ(ta[i].at(k), tb[i].at(k)) << k;
}

TEST(ExperimentTable, RerunContinuesUnfinishedRunsAndSkipsFinishedOnes) {
  Fixture f;
  const std::string a = f.t / "a", b = f.t / "b";
  // Every run stops after 2 generations: nothing is summarised yet.
  const TableResult first = run_table(f.options(a, 2));
  EXPECT_FALSE(first.complete);
  EXPECT_FALSE(fs::exists(a + "/table.csv"));
  for (const TableRunResult& r : first.runs) {
    EXPECT_EQ(r.status, "started");
    EXPECT_FALSE(r.finished);
  }
  std::vector<std::string> lines;
  TableOptions o = f.options(a);
  o.progress = [&](const std::string& l) { lines.push_back(l); };
  const TableResult second = run_table(o);
  ASSERT_TRUE(second.complete);
  for (const TableRunResult& r : second.runs) EXPECT_EQ(r.status, "resumed") << r.name;
  // The continued table equals an uninterrupted one (wall times aside).
  expect_same_as_one_call(f, a, b);

  // A third call skips every run and re-evaluates nothing: the outputs stay as they were.
  const std::string table_md = read_file(a + "/table.md"), table_csv = read_file(a + "/table.csv");
  lines.clear();
  const TableResult third = run_table(o);
  ASSERT_TRUE(third.complete);
  for (const TableRunResult& r : third.runs) EXPECT_EQ(r.status, "skipped") << r.name;
  for (const std::string& l : lines) EXPECT_NE(l.rfind("eval ", 0), 0u) << l;
  EXPECT_EQ(read_file(a + "/table.md"), table_md);
  EXPECT_EQ(read_file(a + "/table.csv"), table_csv);
  EXPECT_EQ(logs_of(a), logs_of(b));

  // The same folder with another plan (--steps) is refused, naming what differs.
  TableOptions changed = f.options(a);
  changed.steps = 10;
  const std::string e = error_of([&] { run_table(changed); });
  EXPECT_NE(e.find("table.json: runs[0].experiment.steps: 20 in this table folder, 10 from"), std::string::npos) << e;
}

// A job array: every run by its own process at once (--run K, one task each), then one call without
// --run writes the table, which equals a table run in one call.
TEST(ExperimentTable, ArrayTasksRunOneRunEachAndTheCallAfterWritesTheTable) {
  Fixture f;
  const std::string a = f.t / "array", b = f.t / "whole";
  const auto [list_code, list] = run_cli({"experiment", f.spec, "--list-runs"});
  ASSERT_EQ(list_code, 0) << list;
  EXPECT_EQ(list.rfind("1\tstatic-low-s1\tstatic low\t1\n2\tstatic-low-s2\t", 0), 0u) << list;
  EXPECT_EQ(count_lines(list), 6);
  std::vector<pid_t> tasks;
  for (int k = 1; k <= 6; ++k)
    tasks.push_back(spawn({"experiment", f.spec, "-o", a, "--run", std::to_string(k), "--threads", "1"},
                          f.t / ("task" + std::to_string(k) + ".err")));
  for (size_t k = 0; k < tasks.size(); ++k) {
    int status = 0;
    ::waitpid(tasks[k], &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read_file(f.t / ("task" + std::to_string(k + 1) + ".err"));
    EXPECT_NE(read_file(f.t / ("task" + std::to_string(k + 1) + ".err")).find("run " + std::to_string(k + 1) + " of 6 finished"),
              std::string::npos);
  }
  EXPECT_FALSE(fs::exists(a + "/table.csv"));  // a task writes no table
  const TableResult merged = run_table(f.options(a));
  ASSERT_TRUE(merged.complete);
  for (const TableRunResult& r : merged.runs) EXPECT_EQ(r.status, "skipped") << r.name;
  expect_same_as_one_call(f, a, b);
  TableOptions out_of_range = f.options(a);
  out_of_range.only_run = 7;
  EXPECT_EQ(error_of([&] { run_table(out_of_range); }), "experiment: --run 7: the table has runs 1 to 6 (--list-runs lists them)");
}

TEST(ExperimentTable, RefusesAFolderThatIsNotATableFolder) {
  Fixture f;
  const std::string out = f.t / "busy";
  fs::create_directories(out);
  write_text(out + "/notes.txt", "mine");
  const std::string e = error_of([&] { run_table(f.options(out)); });
  EXPECT_NE(e.find("busy: exists, is not empty and is not a table folder"), std::string::npos) << e;
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 1);
  // An empty folder is fine: nothing to refuse (checked by --print-plan's twin, plan_table, below).
  fs::remove_all(out);
  fs::create_directories(out);
  EXPECT_EQ(plan_table(f.options(out)).runs.size(), 6u);
}

TEST(ExperimentTable, BadSpecsGiveOneLineErrorsNamingTheElement) {
  Fixture f;
  const std::string good = kSpec;
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? s : s.replace(at, from.size(), to);
  };
  const std::vector<std::pair<std::string, std::string>> cases{
      {replaced("\"format\": \"softgait-table\"", "\"format\": \"softgait-tables\""), "table.json: format: is \"softgait-tables\""},
      {replaced("\"version\": 1", "\"version\": 2"), "table.json: version: is 2, expected 1"},
      {replaced("\"title\"", "\"titel\": 1, \"title\""), "table.json: titel: unknown key"},
      {replaced("[1, 2]", "[1, 1]"), "table.json: seeds[1]: seed 1 appears twice"},
      {replaced("[1, 2]", "[1, -2]"), "table.json: seeds[1]: expected an integer in [0, 2^53]"},
      {replaced("{ \"evaluations\": 48 }", "{ \"evaluations\": 48, \"hours\": 1 }"), "table.json: budget: expected exactly one"},
      {replaced("{ \"evaluations\": 48 }", "{ \"evaluation\": 48 }"), "table.json: budget: expected exactly one"},
      {replaced("{ \"evaluations\": 48 }", "{ \"evaluations\": 48, \"cost\": {\"low\": 1} }"),
       "table.json: budget.cost: no cost for \"medlow\""},
      {replaced("{ \"evaluations\": 48 }", "{ \"evaluations\": 8 }"),
       "table.json: configurations[1].schedule[0]: \"medlow\" gets no generation"},
      {replaced("\"population\": 4", "\"population\": 1"), "table.json: base.population: expected an integer in [2,"},
      {replaced("\"population\": 4", "\"population\": 4, \"schedule\": []"), "table.json: base.schedule: set by the table"},
      {replaced("\"name\": \"static medlow\"", "\"name\": \"static low\""), "table.json: configurations[1].name: \"static low\" appears twice"},
      {replaced("\"name\": \"static medlow\"", "\"name\": \"Static-Low\""), "table.json: configurations[1].name: \"Static-Low\" gives the same folder name"},
      {replaced("[ { \"density\": \"medlow\" } ]", "[ { \"density\": \"high\" } ]"),
       "table.json: configurations[1].schedule[0].density: \"high\" is not a density of the bundle"},
      {replaced("\"start_fraction\": 0.5", "\"start_fraction\": 1.5"), "table.json: configurations[2].schedule[1].start_fraction"},
      {replaced("{ \"density\": \"medlow\", \"start_fraction\": 0.5 }", "{ \"density\": \"medlow\" }"),
       "table.json: configurations[2].schedule[1].start_fraction: missing"},
      {replaced("[ { \"density\": \"low\" } ]", "[ { \"density\": \"low\", \"start_generation\": 0 } ]"),
       "table.json: configurations[0].schedule[0].start_generation: unknown key"},
      {replaced("\"bundle\": \"voxel.bundle\",", ""), "table.json: bundle: missing"},
      {"{ \"format\": \"softgait-table\", ", "table.json:1:"},
  };
  for (const auto& [text, expected] : cases) {
    SCOPED_TRACE(expected);
    write_text(f.spec, text);
    const std::string out = f.t / "out";
    const std::string e = error_of([&] { run_table(f.options(out)); });
    EXPECT_NE(e.find(expected), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos);
    EXPECT_FALSE(fs::exists(out));  // nothing is created for a bad spec
  }
  // The CLI prints the same one line and exits 1.
  write_text(f.spec, replaced("\"version\": 1", "\"version\": 2"));
  const auto [code, output] = run_cli({"experiment", f.spec, "-o", f.t / "out"});
  EXPECT_EQ(code, 1);
  EXPECT_EQ(count_lines(output), 1);
  EXPECT_NE(output.find("softgait-evolve: " + f.spec + ": version: is 2, expected 1"), std::string::npos) << output;
}

TEST(ExperimentTable, CommandLineRunsTheTableWithAProgressLinePerRun) {
  Fixture f;
  const std::string out = f.t / "cli";
  const auto [code, output] = run_cli({"experiment", f.spec, "-o", out, "--steps", "10", "--threads", "2"});
  ASSERT_EQ(code, 0) << output;
  for (int i = 1; i <= 6; ++i)
    EXPECT_NE(output.find("run " + std::to_string(i) + "/6 "), std::string::npos) << output;
  EXPECT_NE(output.find("wrote " + out + "/table.md"), std::string::npos);
  EXPECT_TRUE(fs::exists(out + "/fitness.png"));
  EXPECT_EQ(json::read(out + "/runs/static-low-s1/config.json")["steps"].get<long>(), 10);
  const auto [plan_code, plan] = run_cli({"experiment", f.spec, "--print-plan"});
  ASSERT_EQ(plan_code, 0) << plan;
  const json::Json p = json::parse(plan, "plan");
  EXPECT_EQ(p["runs"].size(), 6u);
  EXPECT_EQ(p["runs"][4]["experiment"]["schedule"][1]["start_generation"].get<long>(), 9);
}
