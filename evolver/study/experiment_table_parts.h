#pragma once
// The experiment table's parts (experiment_table.cpp and its _spec, _plan, _stats and _output files): the
// parsed spec, the helpers they share, and what one part calls in another. Internal to evolver/study.
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "softgait/evolve/experiment_table.h"
#include "softgait/json_reader.h"

namespace softgait::evolve::table_detail {

using json::Json;

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr long long kNoGenerationLimit = 100000000;  // parse_experiment's largest generation budget
inline constexpr const char* kPlanFormat = "softgait-table-plan";
inline constexpr const char* kEvalFormat = "softgait-table-eval";

inline std::string join(const std::string& dir, const std::string& name) { return (std::filesystem::path(dir) / name).string(); }

inline std::string fmt(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

// Folder names: lower-case letters and digits, anything else one '-'.
inline std::string slug_of(const std::string& name) {
  std::string out;
  for (unsigned char c : name) {
    if (std::isalnum(c) && c < 0x80) out += static_cast<char>(std::tolower(c));
    else if (!out.empty() && out.back() != '-') out += '-';
  }
  while (!out.empty() && out.back() == '-') out.pop_back();
  return out;
}

// ---- the spec (experiment_table_spec.cpp) -------------------------------------------------------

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

/// Read and check TABLE.json; errors name the file and the element.
Spec parse_spec(const std::string& path);

// ---- the statistics (experiment_table_stats.cpp) -----------------------------------------------

/// One row per configuration of `plan`: each measure's mean and standard deviation over its seeds.
std::vector<TableRow> summarise(const TablePlan& plan, const std::vector<TableRunResult>& runs);

// ---- the outputs (experiment_table_output.cpp) --------------------------------------------------

/// table.csv, table.md, runs.csv and fitness.png of a finished table, each written atomically (the
/// plot first: it is the step that can fail).
void write_outputs(const std::string& dir, const TableResult& t);

}  // namespace softgait::evolve::table_detail
