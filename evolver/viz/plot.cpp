#include "softgait/evolve/plot.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <system_error>

#include "process.h"
#include "softgait/error.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"

namespace softgait::evolve {

namespace {

namespace fs = std::filesystem;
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

// gnuplot single-quoted string ('' is a quote).
std::string gq(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else if (c == '\n' || c == '\r') out += ' ';
    else out += c;
  }
  return out + "'";
}

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// Colour-blind-safe, print-friendly line colours (Okabe-Ito, without yellow).
const char* const kRunColours[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"};

double hours_at(const RunData& run, long generation) {
  for (const LogRow& r : run.log)
    if (r.generation >= generation) return r.wall_seconds / 3600.0;
  return run.log.empty() ? 0.0 : run.log.back().wall_seconds / 3600.0;
}

// How each run is drawn: its colour, and whether and under which name (may be empty) it is in the
// legend.
struct RunStyle {
  const char* colour;
  bool in_legend;
  std::string name;
};

std::string panel(const std::vector<RunData>& runs, const std::vector<RunStyle>& styles,
                  const std::vector<std::string>& data_files, bool hours, bool mean) {
  std::ostringstream s;
  s << "unset arrow\nunset label\n";
  s << "set xlabel " << gq(hours ? "wall-clock time (hours)" : "generation") << "\n";
  s << "set ylabel 'fitness: distance travelled (m)'\n";
  int tag = 1;
  // Runs that switch at the same place (seeds of one configuration, phases of equal length) get
  // one marker, not one per run.
  std::set<std::string> drawn;
  for (size_t r = 0; r < runs.size(); ++r) {
    const char* colour = styles[r].colour;
    for (const SwitchEvent& e : runs[r].mesh_switches) {
      const double x = hours ? hours_at(runs[r], e.generation) : double(e.generation);
      if (!drawn.insert("m " + num(x) + " " + e.to + " " + colour).second) continue;
      s << "set arrow " << tag << " from first " << num(x) << ", graph 0 to first " << num(x)
        << ", graph 1 nohead lw 1.5 dt (10,4,2,4) lc rgb '" << colour << "' back\n";
      s << "set label " << tag << " " << gq(e.to.empty() ? "mesh switch" : e.to) << " at first " << num(x)
        << ", graph 0.98 rotate by 90 right offset character -1.0, 0 font ',9' tc rgb '" << colour << "'\n";
      ++tag;
    }
    for (const SwitchEvent& e : runs[r].phase_switches) {
      const double x = hours ? hours_at(runs[r], e.generation) : double(e.generation);
      if (!drawn.insert("p " + num(x)).second) continue;
      s << "set arrow " << tag << " from first " << num(x) << ", graph 0 to first " << num(x)
        << ", graph 1 nohead lw 1.2 dt (2,3) lc rgb '#777777' back\n";
      s << "set label " << tag << " " << gq(e.to.empty() ? "phase" : e.to) << " at first " << num(x)
        << ", graph 0.02 rotate by 90 left offset character -1.0, 0 font ',9' tc rgb '#555555'\n";
      ++tag;
    }
  }
  bool any_mesh = false, any_phase = false;
  for (const RunData& r : runs) {
    any_mesh = any_mesh || !r.mesh_switches.empty();
    any_phase = any_phase || !r.phase_switches.empty();
  }
  s << "plot ";
  const int x_col = hours ? 2 : 1;
  for (size_t r = 0; r < runs.size(); ++r) {
    const RunStyle& st = styles[r];
    const std::string prefix = st.name.empty() ? "" : st.name + " ";
    const std::string best_title = !st.in_legend ? "notitle"
                                   : mean        ? "title " + gq(prefix + "best")
                                                 : "title " + gq(st.name.empty() ? "best" : st.name);
    s << (r ? ", \\\n     " : "") << gq(data_files[r]) << " using " << x_col << ":3 with lines lw 2.2 lc rgb '"
      << st.colour << "' " << best_title;
    if (mean)
      s << ", \\\n     " << gq(data_files[r]) << " using " << x_col << ":4 with lines lw 1.6 dt (6,4) lc rgb '"
        << st.colour << "' " << (st.in_legend ? "title " + gq(prefix + "mean") : "notitle");
  }
  if (any_mesh) s << ", \\\n     NaN with lines lw 1.5 dt (10,4,2,4) lc rgb '#444444' title 'mesh switch'";
  if (any_phase) s << ", \\\n     NaN with lines lw 1.2 dt (2,3) lc rgb '#777777' title 'phase switch'";
  s << "\n";
  return s.str();
}

}  // namespace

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
  const std::string log = dir + "/log.csv";
  if (!fs::exists(log, ec)) throw Error(log, 0, "not found (is " + dir + " a run folder?)");
  run.log = read_run_log(log);
  const std::string events = dir + "/events.jsonl";
  if (fs::exists(events, ec)) run.events = read_run_events(events);
  find_switches(run);
  return run;
}

void plot_runs(const std::vector<std::string>& run_dirs, const PlotOptions& o) {
  if (run_dirs.empty()) throw Error("plot: no run folders given");
  if (o.out_png.empty()) throw Error("plot: no output file given");
  if (!o.by_generation && !o.by_hours) throw Error("plot: neither the generation nor the hours axis is selected");
  if (o.width < 200 || o.width > 8000 || o.height < 200 || o.height > 8000)
    throw Error("plot: figure size " + std::to_string(o.width) + " x " + std::to_string(o.height) +
                " outside [200, 8000]");
  if (!o.labels.empty() && o.labels.size() != run_dirs.size())
    throw Error("plot: " + std::to_string(o.labels.size()) + " labels for " + std::to_string(run_dirs.size()) + " runs");
  std::vector<RunData> runs;
  for (const std::string& d : run_dirs) {
    runs.push_back(read_run(d));
    if (runs.back().log.empty()) throw Error(d + "/log.csv", 0, "has no generations yet");
    if (o.by_hours && runs.back().log.front().wall_seconds < 0)
      throw Error(d + "/log.csv", 1, "no wall-clock seconds column, needed for the hours axis");
  }
  const std::vector<std::string> labels = o.labels.empty() ? [&] {
    std::vector<std::string> l;
    for (const RunData& r : runs) l.push_back(r.name);
    return l;
  }() : o.labels;
  if (!o.groups.empty() && o.groups.size() != run_dirs.size())
    throw Error("plot: " + std::to_string(o.groups.size()) + " groups for " + std::to_string(run_dirs.size()) + " runs");
  // Colours: one per run, or one per group (in order of first appearance), whose first run carries
  // the group's legend entry.
  std::vector<RunStyle> styles;
  {
    const size_t palette = sizeof kRunColours / sizeof *kRunColours;
    std::map<std::string, size_t> group_index;
    for (size_t r = 0; r < runs.size(); ++r) {
      if (o.groups.empty()) {
        styles.push_back({kRunColours[r % palette], true, runs.size() > 1 ? labels[r] : std::string()});
        continue;
      }
      const auto [it, first] = group_index.emplace(o.groups[r], group_index.size());
      styles.push_back({kRunColours[it->second % palette], first, o.groups[r]});
    }
  }

  std::unique_ptr<detail::TempDir> tmp;
  std::string work = o.work_dir;
  if (work.empty()) {
    tmp = std::make_unique<detail::TempDir>("softgait-plot");
    work = tmp->path();
  } else {
    detail::make_dirs(work);
  }
  work = fs::absolute(work).string();
  std::vector<std::string> data_files;
  for (size_t r = 0; r < runs.size(); ++r) {
    std::ostringstream d;
    d << "# " << runs[r].dir << "/log.csv\n# generation\thours\tbest\tmean\n";
    // A blank line breaks the curves at a mesh switch: fitness on two meshes is not one series.
    size_t next_switch = 0;
    const std::vector<SwitchEvent>& sw = runs[r].mesh_switches;
    for (size_t i = 0; i < runs[r].log.size(); ++i) {
      const LogRow& row = runs[r].log[i];
      bool gap = false;
      while (next_switch < sw.size() && sw[next_switch].generation <= row.generation) {
        gap = i > 0;
        ++next_switch;
      }
      if (gap) d << '\n';
      d << row.generation << '\t' << (row.wall_seconds >= 0 ? num(row.wall_seconds / 3600.0) : "?") << '\t'
        << (std::isnan(row.best) ? "?" : num(row.best)) << '\t' << (std::isnan(row.mean) ? "?" : num(row.mean)) << '\n';
    }
    data_files.push_back(work + "/run" + std::to_string(r) + ".dat");
    write_file_atomic(data_files.back(), d.str());
  }

  const std::string out_abs = fs::absolute(o.out_png).string();
  const std::string tmp_png = out_abs + ".tmp-" + std::to_string(::getpid());
  const int panels = (o.by_generation ? 1 : 0) + (o.by_hours ? 1 : 0);
  std::ostringstream s;
  s << "# softgait fitness plot: re-run with `gnuplot plot.gp`\n";
  s << "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
    << "  set terminal pngcairo size " << o.width << "," << o.height
    << " noenhanced font 'DejaVu Sans,11' linewidth 1.2 background '#ffffff'\n"
    << "} else {\n  set terminal png size " << o.width << "," << o.height << " noenhanced\n}\n";
  s << "set output " << gq(tmp_png) << "\n";
  s << "set datafile separator '\\t'\nset datafile missing '?'\n";
  s << "set border 3 lw 1.2\nset xtics nomirror out\nset ytics nomirror out\n";
  s << "set grid xtics ytics lw 0.8 lc rgb '#e4e4e4' dt 1\n";
  s << "set key top left opaque box lc rgb '#cccccc' samplen 3 spacing 1.1\n";
  s << "set autoscale xfix\nset offsets 0, 0, graph 0.06, graph 0.06\n";
  if (panels > 1 || !o.title.empty()) {
    s << "set multiplot layout 1," << panels;
    if (!o.title.empty()) s << " title " << gq(o.title) << " font ',13'";
    s << " margins 0.07, 0.98, 0.13, " << (o.title.empty() ? "0.95" : "0.88") << " spacing 0.08, 0.1\n";
  }
  if (o.by_generation) s << panel(runs, styles, data_files, false, o.mean);
  if (o.by_hours) s << panel(runs, styles, data_files, true, o.mean);
  if (panels > 1 || !o.title.empty()) s << "unset multiplot\n";
  s << "set output\n";
  const std::string script = work + "/plot.gp";
  write_file_atomic(script, s.str());

  detail::ProcessResult r;
  try {
    r = detail::run_process({"gnuplot", script});
  } catch (const Error& e) {
    throw Error(o.out_png, 0, std::string("cannot plot: ") + e.what() + " (install gnuplot-nox)");
  }
  std::error_code ec;
  if (!r.ok() || !fs::exists(tmp_png, ec) || fs::file_size(tmp_png, ec) == 0) {
    fs::remove(tmp_png, ec);
    const std::string how = r.signal ? "killed by signal " + std::to_string(r.signal) : "exit " + std::to_string(r.exit_code);
    throw Error(o.out_png, 0, "gnuplot failed (" + how + "): " + detail::last_line(r.err));
  }
  fs::rename(tmp_png, out_abs, ec);
  if (ec) {
    std::error_code ignore;
    fs::remove(tmp_png, ignore);
    throw Error(o.out_png, 0, "cannot rename the plot into place: " + ec.message());
  }
}

}  // namespace softgait::evolve
