#include "softgait/evolve/run_folder.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <system_error>

#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {

namespace {

namespace fs = std::filesystem;
using json::Json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string base_name(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const size_t slash = p.rfind('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

// "Wall Seconds" -> "wall_seconds".
std::string normalise(const std::string& name) {
  std::string out;
  for (char c : name) {
    if (c == ' ' || c == '-' || c == '_') {
      if (!out.empty() && out.back() != '_') out += '_';
    } else if (!std::isspace(static_cast<unsigned char>(c))) {
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out;
}

// One CSV record (RFC 4180 quotes; no newlines inside fields). False when a quote is unbalanced.
bool split_csv(const std::string& line, std::vector<std::string>& fields) {
  fields.clear();
  std::string cur;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  fields.push_back(cur);
  for (std::string& f : fields) {
    const size_t a = f.find_first_not_of(" \t"), b = f.find_last_not_of(" \t");
    f = a == std::string::npos ? std::string() : f.substr(a, b - a + 1);
  }
  return !quoted;
}

double parse_number(const std::string& text, bool* ok) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  *ok = !text.empty() && end == text.c_str() + text.size() && errno != ERANGE;
  return v;
}

// Splits text into lines; `complete` tells whether the last one ended with a newline.
std::vector<std::string> split_lines(const std::string& text, bool* complete) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) {
      lines.push_back(text.substr(start));
      *complete = false;
      return lines;
    }
    std::string l = text.substr(start, end - start);
    if (!l.empty() && l.back() == '\r') l.pop_back();
    lines.push_back(l);
    start = end + 1;
  }
  *complete = true;
  return lines;
}

}  // namespace

std::vector<std::string> complete_lines(const std::string& text) {
  bool complete = true;
  std::vector<std::string> lines = split_lines(text, &complete);
  if (!complete) lines.pop_back();
  return lines;
}

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A field of an event as text (strings as they are, numbers printed), "" when absent.
std::string text_field(const json::Json& obj, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    auto it = obj.find(k);
    if (it == obj.end() || it->is_null()) continue;
    if (it->is_string()) return it->get<std::string>();
    if (it->is_number() || it->is_boolean()) return it->dump();
  }
  return {};
}

double number_field(const json::Json& obj, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    auto it = obj.find(k);
    if (it != obj.end() && it->is_number()) return it->get<double>();
  }
  return kNaN;
}

bool is_mesh_switch(const std::string& type) {
  const std::string t = lower(type);
  return t.find("mesh") != std::string::npos || t.find("density") != std::string::npos;
}
bool is_phase_switch(const std::string& type) { return lower(type).find("phase") != std::string::npos; }

// Best of the last row before generation g and of the first row at or after it.
void bests_around(const std::vector<LogRow>& log, long g, double* before, double* after) {
  *before = *after = kNaN;
  for (const LogRow& r : log) {
    if (r.generation < g) *before = r.best;
    if (r.generation >= g) {
      *after = r.best;
      break;
    }
  }
}

double ratio(double after, double before) {
  return std::isfinite(after) && std::isfinite(before) && before > 0 ? after / before : kNaN;
}

void find_switches(RunData& run) {
  for (const RunEvent& e : run.events) {
    const bool mesh = is_mesh_switch(e.type), phase = !mesh && is_phase_switch(e.type);
    if (!mesh && !phase) continue;
    const json::Json obj = json::Json::parse(e.json);
    SwitchEvent s;
    s.generation = std::max(0L, e.generation);
    if (mesh) {
      s.from = text_field(obj, {"from", "from_density", "old_density", "previous", "old"});
      s.to = text_field(obj, {"to", "to_density", "new_density", "density", "mesh", "new"});
      s.best_before = number_field(obj, {"best_before", "fitness_before", "before", "old_best", "best_old"});
      s.best_after = number_field(obj, {"best_after", "fitness_after", "after", "new_best", "best_new"});
      s.transfer_ratio = number_field(obj, {"transfer_ratio", "ratio", "transfer"});
      s.rank_correlation = number_field(obj, {"rank_correlation", "spearman"});
      const double on_from = number_field(obj, {"simulations_from"});
      if (std::isfinite(on_from) && on_from >= 0) s.simulations_from = static_cast<long>(on_from);
      if (std::isnan(s.best_before) || std::isnan(s.best_after)) {
        double b = kNaN, a = kNaN;
        bests_around(run.log, s.generation, &b, &a);
        if (std::isnan(s.best_before)) s.best_before = b;
        if (std::isnan(s.best_after)) s.best_after = a;
      }
      if (std::isnan(s.transfer_ratio)) s.transfer_ratio = ratio(s.best_after, s.best_before);
      run.mesh_switches.push_back(s);
    } else {
      s.from = text_field(obj, {"from", "from_phase", "previous", "old"});
      s.to = text_field(obj, {"to", "to_phase", "phase", "name", "new"});
      s.transfer_ratio = s.best_before = s.best_after = s.rank_correlation = kNaN;
      run.phase_switches.push_back(s);
    }
  }
  // Without such events, a change in the log's density / phase column is the switch.
  auto from_log = [&](std::vector<SwitchEvent>& out, bool mesh) {
    if (!out.empty()) return;
    for (size_t i = 1; i < run.log.size(); ++i) {
      const std::string& a = mesh ? run.log[i - 1].density : run.log[i - 1].phase;
      const std::string& b = mesh ? run.log[i].density : run.log[i].phase;
      if (a == b || b.empty()) continue;
      SwitchEvent s;
      s.generation = run.log[i].generation;
      s.from = a;
      s.to = b;
      s.from_log = true;
      s.rank_correlation = kNaN;
      s.best_before = mesh ? run.log[i - 1].best : kNaN;
      s.best_after = mesh ? run.log[i].best : kNaN;
      s.transfer_ratio = mesh ? ratio(s.best_after, s.best_before) : kNaN;
      out.push_back(s);
    }
  };
  from_log(run.mesh_switches, true);
  from_log(run.phase_switches, false);
  auto by_gen = [](const SwitchEvent& a, const SwitchEvent& b) { return a.generation < b.generation; };
  std::stable_sort(run.mesh_switches.begin(), run.mesh_switches.end(), by_gen);
  std::stable_sort(run.phase_switches.begin(), run.phase_switches.end(), by_gen);
}

Json number_or_null(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

std::string format_event(long long generation, const GenerationEvent& event) {
  Json e = Json::object();
  e["generation"] = generation;
  if (const auto* p = std::get_if<PhaseSwitchEvent>(&event)) {
    e["event"] = "phase";
    e["from"] = to_string(p->from);
    e["to"] = to_string(p->to);
    e["best_so_far"] = p->best_so_far ? Json(*p->best_so_far) : Json(nullptr);
  } else if (const auto* m = std::get_if<MeshSwitchEvent>(&event)) {
    e["event"] = "mesh";
    e["from"] = m->from;
    e["to"] = m->to;
    e["population"] = to_string(m->population);
    e["best_before"] = m->best_before;
    e["best_after"] = m->best_after;
    e["transfer_ratio"] = number_or_null(m->transfer_ratio);
    e["rank_correlation"] = m->rank_correlation;
    e["simulations_from"] = m->simulations_from;
  } else if (const auto* d = std::get_if<DivergedEvent>(&event)) {
    e["event"] = "diverged";
    e["population"] = to_string(d->population);
    e["count"] = static_cast<long long>(d->ids.size());
    e["population_diverged"] = d->population_diverged;
    e["ids"] = d->ids;
    e["reasons"] = d->reasons;
  } else {
    const auto& r = std::get<RetriedEvent>(event);
    long long lost = 0;
    for (long long steps : r.discarded_steps) lost += steps;
    e["event"] = "retried";
    e["population"] = to_string(r.population);
    e["count"] = static_cast<long long>(r.ids.size());
    e["ids"] = r.ids;
    e["densities"] = r.densities;
    e["substeps"] = r.substeps;
    e["discarded_steps"] = r.discarded_steps;
    e["discarded_steps_total"] = lost;
  }
  return e.dump();
}

std::vector<LogRow> read_run_log(const std::string& path) {
  const std::string file = base_name(path);
  const std::string text = read_file(path, 256LL << 20);
  bool complete = true;
  std::vector<std::string> lines = split_lines(text, &complete);
  size_t header_at = 0;
  while (header_at < lines.size() && lines[header_at].find_first_not_of(" \t") == std::string::npos) ++header_at;
  if (header_at == lines.size()) throw Error(path, 0, "empty, expected a header line naming generation, best and mean");
  std::vector<std::string> names;
  split_csv(lines[header_at], names);
  std::map<std::string, int> col;
  for (size_t i = 0; i < names.size(); ++i) col.emplace(normalise(names[i]), static_cast<int>(i));
  auto find = [&](std::initializer_list<const char*> keys) {
    for (const char* k : keys) {
      auto it = col.find(k);
      if (it != col.end()) return it->second;
    }
    return -1;
  };
  const int c_gen = find({"generation", "gen"}), c_best = find({"best", "best_fitness"}),
            c_mean = find({"mean", "mean_fitness"}), c_phase = find({"phase"}),
            c_density = find({"density", "mesh"}), c_evals = find({"evaluations", "evals"}),
            c_wall = find({"wall_seconds", "wall_s", "wall", "seconds", "elapsed_seconds", "wall_time"});
  for (auto [c, what] : {std::pair{c_gen, "generation"}, {c_best, "best"}, {c_mean, "mean"}})
    if (c < 0)
      throw Error(path, static_cast<long>(header_at) + 1,
                  std::string("header has no \"") + what + "\" column (header: " + lines[header_at] + ")");

  std::vector<LogRow> rows;
  std::vector<std::string> f;
  for (size_t i = header_at + 1; i < lines.size(); ++i) {
    const long line_no = static_cast<long>(i) + 1;
    const std::string& line = lines[i];
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const bool cut_short = i + 1 == lines.size() && !complete;
    const bool balanced = split_csv(line, f);
    if (!balanced || f.size() != names.size()) {
      if (cut_short) break;  // the writer is mid-line
      if (!balanced) throw Error(file, line_no, "unbalanced quote");
      throw Error(file, line_no, "expected " + std::to_string(names.size()) + " fields (as in the header), got " +
                                     std::to_string(f.size()));
    }
    auto number = [&](int c, const char* what) {
      bool ok = false;
      const double v = parse_number(f[static_cast<size_t>(c)], &ok);
      if (!ok || std::isnan(v))
        throw Error(file, line_no, std::string("column \"") + what + "\": expected a number, got \"" +
                                       f[static_cast<size_t>(c)] + "\"");
      return v;
    };
    LogRow r;
    const double g = number(c_gen, "generation");
    if (g < 0 || g != std::floor(g) || g > 1e12)
      throw Error(file, line_no, "column \"generation\": expected a non-negative integer, got \"" +
                                     f[static_cast<size_t>(c_gen)] + "\"");
    r.generation = static_cast<long>(g);
    if (!rows.empty() && r.generation < rows.back().generation)
      throw Error(file, line_no, "generation " + std::to_string(r.generation) + " after generation " +
                                     std::to_string(rows.back().generation) + ": expected ascending generations");
    // Diverged individuals score -1e9: kept out of the axes' range.
    r.best = number(c_best, "best");
    r.mean = number(c_mean, "mean");
    if (!(r.best > -1e8)) r.best = kNaN;
    if (!(r.mean > -1e8)) r.mean = kNaN;
    if (c_phase >= 0) r.phase = f[static_cast<size_t>(c_phase)];
    if (c_density >= 0) r.density = f[static_cast<size_t>(c_density)];
    if (c_evals >= 0) r.evaluations = static_cast<long>(number(c_evals, "evaluations"));
    if (c_wall >= 0) {
      r.wall_seconds = number(c_wall, "wall seconds");
      if (r.wall_seconds < 0) throw Error(file, line_no, "column \"wall seconds\": negative");
    }
    rows.push_back(r);
  }
  return rows;
}

std::vector<RunEvent> read_run_events(const std::string& path) {
  const std::string file = base_name(path);
  bool complete = true;
  const std::vector<std::string> lines = split_lines(read_file(path, 256LL << 20), &complete);
  std::vector<RunEvent> events;
  for (size_t i = 0; i < lines.size(); ++i) {
    const long line_no = static_cast<long>(i) + 1;
    if (lines[i].find_first_not_of(" \t") == std::string::npos) continue;
    json::Json obj;
    try {
      obj = json::Json::parse(lines[i]);
    } catch (const std::exception& e) {
      if (i + 1 == lines.size() && !complete) break;  // the writer is mid-line
      throw Error(file, line_no, std::string("not valid JSON: ") + e.what());
    }
    if (!obj.is_object()) throw Error(file, line_no, "expected a JSON object");
    RunEvent e;
    e.line = line_no;
    e.json = lines[i];
    e.type = text_field(obj, {"type", "event", "kind"});
    auto g = obj.find("generation");
    if (g != obj.end() && g->is_number()) e.generation = static_cast<long>(g->get<double>());
    events.push_back(e);
  }
  return events;
}

RunData read_run(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(dir, 0, "run folder not found");
  RunData run;
  run.dir = dir;
  run.name = base_name(dir);
  const RunFolder folder(dir);
  const std::string log = folder.log_file();
  if (!fs::exists(log, ec)) throw Error(log, 0, "not found (is " + dir + " a run folder?)");
  run.log = read_run_log(log);
  const std::string events = folder.events_file();
  if (fs::exists(events, ec)) run.events = read_run_events(events);
  find_switches(run);
  return run;
}

RunConfig read_run_config(const std::string& path) {
  const Json root = json::read(path);
  if (!root.is_object()) throw Error(path, 0, "top level: expected an object");
  Json experiment = root;
  RunConfig rc;
  json::Object o(root, path, "");
  rc.recorded_bundle = rc.bundle = o.string("bundle");
  rc.bundle_hash = o.string("bundle_hash");
  rc.version = o.string("version");
  std::error_code ec;
  if (root.contains("bundle_relative")) {
    const fs::path relative = fs::path(path).parent_path() / o.string("bundle_relative");
    if (!fs::exists(fs::path(rc.bundle) / "bundle.json", ec) && fs::exists(relative / "bundle.json", ec))
      rc.bundle = fs::absolute(relative).lexically_normal().string();
  }
  experiment.erase("bundle_relative");
  experiment.erase("bundle");
  experiment.erase("bundle_hash");
  experiment.erase("version");
  // Every revision key any build records (read below for the settings they apply to).
  std::map<std::string, long long> revisions;
  for (const ModelRevision& r : all_model_revisions()) {
    if (root.contains(r.key)) revisions[r.key] = o.integer(r.key, 0, 1000);
    experiment.erase(r.key);
  }
  rc.commit = root.contains("commit") ? o.string("commit") : std::string();
  experiment.erase("commit");
  // A config.json holds every key of the settings since the key existed. One without it was
  // written before, under a behaviour this version no longer has (the default then): refused,
  // naming the commit that added the key, rather than read as something it did not run.
  static const struct {
    const char* key;
    const char* since;
  } kRecordedSince[] = {{"linear_solver", "ead739a"}, {"elasticity", "0d5d6e7"}, {"ground_contact", "208e535"}};
  for (const auto& r : kRecordedSince)
    if (!root.contains(r.key))
      throw Error(path, 0,
                  std::string("no \"") + r.key + "\": made by a softgait before commit " + r.since +
                      ", so the run cannot continue or replay as it ran (expected a run made since; to reproduce it, " +
                      "build a commit before " + r.since + ")");
  rc.settings = parse_experiment(experiment.dump(), path);
  for (const ModelRevision& r : model_revisions(rc.settings.sim)) {
    const auto found = revisions.find(r.key);
    if ((found == revisions.end() ? r.unrecorded : found->second) != r.revision)
      throw Error(path, 0,
                  std::string(r.setting) + " was recorded without " + r.key + " " + std::to_string(r.revision) +
                      ", by a softgait before commit " + r.since + ", whose " + r.changed +
                      " may move differently: the run cannot continue or replay as it ran "
                      "(expected a run made since; start it again with this version)");
  }
  return rc;
}

std::string bundle_relative_to(const std::string& run_dir, const std::string& bundle_dir) {
  const fs::path run = fs::absolute(run_dir).lexically_normal(), bundle = fs::absolute(bundle_dir).lexically_normal();
  return bundle.lexically_relative(run).generic_string();
}

GenomeContext genome_context(const std::string& genome_file) {
  GenomeContext c;
  const Json g = json::read(genome_file);
  if (g.is_object() && g.contains("density") && g["density"].is_string()) c.density = g["density"].get<std::string>();
  if (g.is_object() && g.contains("fitness") && g["fitness"].is_number()) c.fitness = g["fitness"].get<double>();
  const RunFolder run(fs::path(genome_file).parent_path().string());
  std::error_code ec;
  if (fs::exists(run.config_file(), ec)) {
    const Json config = json::read(run.config_file());
    if (config.is_object() && config.contains("bundle_hash")) c.config = run.config_file();
  }
  return c;
}

}  // namespace softgait::evolve
