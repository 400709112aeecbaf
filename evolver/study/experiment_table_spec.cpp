// The experiment table's spec (TABLE.json): parsed and checked, errors naming the file and element.
#include <algorithm>
#include <set>

#include "experiment_table_parts.h"
#include "softgait/error.h"

namespace softgait::evolve::table_detail {

namespace fs = std::filesystem;

namespace {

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

}  // namespace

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

}  // namespace softgait::evolve::table_detail
