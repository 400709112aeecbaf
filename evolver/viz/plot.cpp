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

// The wall-clock axis's unit: seconds for runs of up to two minutes, minutes up to two hours,
// hours beyond, so that a short run's axis does not read 0.0004 hours.
struct TimeUnit {
  double seconds;     // one unit in seconds
  const char* label;  // the axis label
};
TimeUnit time_unit(const std::vector<RunData>& runs) {
  double longest = 0;
  for (const RunData& r : runs)
    for (const LogRow& row : r.log) longest = std::max(longest, row.wall_seconds);
  if (longest <= 120) return {1, "wall-clock time (s)"};
  if (longest <= 7200) return {60, "wall-clock time (min)"};
  return {3600, "wall-clock time (hours)"};
}

// The wall time (in `unit`) at which `generation` ended.
double time_at(const RunData& run, long generation, const TimeUnit& unit) {
  for (const LogRow& r : run.log)
    if (r.generation >= generation) return r.wall_seconds / unit.seconds;
  return run.log.empty() ? 0.0 : run.log.back().wall_seconds / unit.seconds;
}

// How each run is drawn: its colour, and whether and under which name (may be empty) it is in the
// legend.
struct RunStyle {
  const char* colour;
  bool in_legend;
  std::string name;
};

// Points on the curves: every one on short runs (a run of one generation is a point), about 25 a
// curve on long ones.
std::string points(const std::vector<RunData>& runs) {
  size_t longest = 1;
  for (const RunData& r : runs) longest = std::max(longest, r.log.size());
  return " pt 7 ps 0.55 pi " + std::to_string(std::max<size_t>(1, longest / 25));
}

// One panel: against the generation, or (`time`) against the wall-clock time in `unit`.
std::string panel(const std::vector<RunData>& runs, const std::vector<RunStyle>& styles,
                  const std::vector<std::string>& data_files, const TimeUnit* time, bool mean) {
  const bool hours = time != nullptr;
  std::ostringstream s;
  s << "unset arrow\nunset label\n";
  s << "set xlabel " << gq(hours ? time->label : "generation") << "\n";
  s << "set ylabel 'fitness: distance travelled (m)'\n";
  int tag = 1;
  // Runs that switch at the same place (seeds of one configuration, phases of equal length) get
  // one marker, not one per run.
  std::set<std::string> drawn;
  for (size_t r = 0; r < runs.size(); ++r) {
    const char* colour = styles[r].colour;
    for (const SwitchEvent& e : runs[r].mesh_switches) {
      const double x = hours ? time_at(runs[r], e.generation, *time) : double(e.generation);
      if (!drawn.insert("m " + num(x) + " " + e.to + " " + colour).second) continue;
      s << "set arrow " << tag << " from first " << num(x) << ", graph 0 to first " << num(x)
        << ", graph 1 nohead lw 1.5 dt (10,4,2,4) lc rgb '" << colour << "' back\n";
      s << "set label " << tag << " " << gq(e.to.empty() ? "mesh switch" : e.to) << " at first " << num(x)
        << ", graph 0.98 rotate by 90 right offset character -1.0, 0 font ',9' tc rgb '" << colour << "'\n";
      ++tag;
    }
    for (const SwitchEvent& e : runs[r].phase_switches) {
      const double x = hours ? time_at(runs[r], e.generation, *time) : double(e.generation);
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
    s << (r ? ", \\\n     " : "") << gq(data_files[r]) << " using " << x_col << ":3 with linespoints lw 2.2" << points(runs) << " lc rgb '"
      << st.colour << "' " << best_title;
    if (mean)
      s << ", \\\n     " << gq(data_files[r]) << " using " << x_col << ":4 with linespoints lw 1.6 dt (6,4)" << points(runs) << " lc rgb '"
        << st.colour << "' " << (st.in_legend ? "title " + gq(prefix + "mean") : "notitle");
  }
  if (any_mesh) s << ", \\\n     NaN with lines lw 1.5 dt (10,4,2,4) lc rgb '#444444' title 'mesh switch'";
  if (any_phase) s << ", \\\n     NaN with lines lw 1.2 dt (2,3) lc rgb '#777777' title 'phase switch'";
  s << "\n";
  return s.str();
}

// Checks the options that need no run folder; returns the figure format (the output's extension).
std::string check_options(const std::vector<std::string>& run_dirs, const PlotOptions& o) {
  if (run_dirs.empty()) throw Error("plot: no run folders given");
  if (o.out.empty()) throw Error("plot: no output file given");
  const std::string format = fs::path(o.out).extension().string();
  if (format != ".png" && format != ".svg" && format != ".pdf")
    throw Error(o.out, 0, "unknown figure format \"" + format + "\", expected .png, .svg or .pdf");
  if (!o.by_generation && !o.by_hours) throw Error("plot: neither the generation nor the hours axis is selected");
  if (o.width < 200 || o.width > 8000 || o.height < 200 || o.height > 8000)
    throw Error("plot: figure size " + std::to_string(o.width) + " x " + std::to_string(o.height) +
                " outside [200, 8000]");
  if (!o.labels.empty() && o.labels.size() != run_dirs.size())
    throw Error("plot: " + std::to_string(o.labels.size()) + " labels for " + std::to_string(run_dirs.size()) + " runs");
  return format;
}

// The runs, each with at least one generation (and the wall-clock column for the hours axis).
std::vector<RunData> read_runs(const std::vector<std::string>& run_dirs, const PlotOptions& o) {
  std::vector<RunData> runs;
  for (const std::string& d : run_dirs) {
    const RunFolder folder(d);
    runs.push_back(folder.data());
    if (runs.back().log.empty()) throw Error(folder.log_file(), 0, "has no generations yet");
    if (o.by_hours && runs.back().log.front().wall_seconds < 0)
      throw Error(folder.log_file(), 1, "no wall-clock seconds column, needed for the hours axis");
  }
  return runs;
}

// Colours: one per run, or one per group (in order of first appearance), whose first run carries
// the group's legend entry.
std::vector<RunStyle> run_styles(const std::vector<RunData>& runs, const PlotOptions& o) {
  if (!o.groups.empty() && o.groups.size() != runs.size())
    throw Error("plot: " + std::to_string(o.groups.size()) + " groups for " + std::to_string(runs.size()) + " runs");
  const std::vector<std::string> labels = o.labels.empty() ? [&] {
    std::vector<std::string> l;
    for (const RunData& r : runs) l.push_back(r.name);
    return l;
  }() : o.labels;
  std::vector<RunStyle> styles;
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
  return styles;
}

// A run's gnuplot data: generation, time in `unit`, best, mean ('?' when missing).
std::string data_text(const RunData& run, const TimeUnit& unit) {
  std::ostringstream d;
  d << "# " << RunFolder(run.dir).log_file() << "\n# generation\t" << unit.label << "\tbest\tmean\n";
  // A blank line breaks the curves at a mesh switch: fitness on two meshes is not one series.
  size_t next_switch = 0;
  const std::vector<SwitchEvent>& sw = run.mesh_switches;
  for (size_t i = 0; i < run.log.size(); ++i) {
    const LogRow& row = run.log[i];
    bool gap = false;
    while (next_switch < sw.size() && sw[next_switch].generation <= row.generation) {
      gap = i > 0;
      ++next_switch;
    }
    if (gap) d << '\n';
    d << row.generation << '\t' << (row.wall_seconds >= 0 ? num(row.wall_seconds / unit.seconds) : "?") << '\t'
      << (std::isnan(row.best) ? "?" : num(row.best)) << '\t' << (std::isnan(row.mean) ? "?" : num(row.mean)) << '\n';
  }
  return d.str();
}

// The gnuplot script drawing the figure into `tmp_out`.
std::string script_text(const std::vector<RunData>& runs, const std::vector<RunStyle>& styles,
                        const std::vector<std::string>& data_files, const TimeUnit& unit, const PlotOptions& o,
                        const std::string& format, const std::string& tmp_out) {
  const int panels = (o.by_generation ? 1 : 0) + (o.by_hours ? 1 : 0);
  std::ostringstream s;
  s << "# softgait fitness plot: re-run with `gnuplot plot.gp`\n";
  if (format == ".svg") {
    s << "set terminal svg size " << o.width << "," << o.height
      << " dynamic noenhanced font 'DejaVu Sans,11' linewidth 1.2 background '#ffffff'\n";
  } else if (format == ".pdf") {  // sized as the PNG would be at 100 pixels an inch
    s << "set terminal pdfcairo size " << o.width / 100.0 << "in," << o.height / 100.0
      << "in noenhanced font 'DejaVu Sans,8' linewidth 1.2\n";
  } else {
    s << "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
      << "  set terminal pngcairo size " << o.width << "," << o.height
      << " noenhanced font 'DejaVu Sans,11' linewidth 1.2 background '#ffffff'\n"
      << "} else {\n  set terminal png size " << o.width << "," << o.height << " noenhanced\n}\n";
  }
  s << "set output " << gq(tmp_out) << "\n";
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
  if (o.by_generation) s << panel(runs, styles, data_files, nullptr, o.mean);
  if (o.by_hours) s << panel(runs, styles, data_files, &unit, o.mean);
  if (panels > 1 || !o.title.empty()) s << "unset multiplot\n";
  s << "set output\n";
  return s.str();
}

// Runs gnuplot on `script`, which writes `tmp_out`, and renames that to `out_abs` (`out` as given,
// for the messages).
void run_gnuplot(const std::string& script, const std::string& tmp_out, const std::string& out_abs,
                 const std::string& out) {
  detail::ProcessResult r;
  try {
    r = detail::run_process({"gnuplot", script});
  } catch (const Error& e) {
    throw Error(out, 0, std::string("cannot plot: ") + e.what() + " (install gnuplot-nox)");
  }
  std::error_code ec;
  if (!r.ok() || !fs::exists(tmp_out, ec) || fs::file_size(tmp_out, ec) == 0) {
    fs::remove(tmp_out, ec);
    const std::string how = r.signal ? "killed by signal " + std::to_string(r.signal) : "exit " + std::to_string(r.exit_code);
    throw Error(out, 0, "gnuplot failed (" + how + "): " + detail::last_line(r.err));
  }
  fs::rename(tmp_out, out_abs, ec);
  if (ec) {
    std::error_code ignore;
    fs::remove(tmp_out, ignore);
    throw Error(out, 0, "cannot rename the plot into place: " + ec.message());
  }
}

}  // namespace

void plot_runs(const std::vector<std::string>& run_dirs, const PlotOptions& o) {
  const std::string format = check_options(run_dirs, o);
  const std::vector<RunData> runs = read_runs(run_dirs, o);
  const std::vector<RunStyle> styles = run_styles(runs, o);

  std::unique_ptr<detail::TempDir> tmp;
  std::string work = o.work_dir;
  if (work.empty()) {
    tmp = std::make_unique<detail::TempDir>("softgait-plot");
    work = tmp->path();
  } else {
    detail::make_dirs(work);
  }
  work = fs::absolute(work).string();
  const TimeUnit unit = time_unit(runs);
  std::vector<std::string> data_files;
  for (size_t r = 0; r < runs.size(); ++r) {
    data_files.push_back(work + "/run" + std::to_string(r) + ".dat");
    write_file_atomic(data_files.back(), data_text(runs[r], unit));
  }

  const std::string out_abs = fs::absolute(o.out).string();
  const std::string tmp_out = out_abs + ".tmp-" + std::to_string(::getpid());
  const std::string script = work + "/plot.gp";
  write_file_atomic(script, script_text(runs, styles, data_files, unit, o, format, tmp_out));
  run_gnuplot(script, tmp_out, out_abs, o.out);
}

}  // namespace softgait::evolve
