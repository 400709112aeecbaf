#include "softgait/evolve/report.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <sstream>
#include <system_error>
#include <vector>

#include "process.h"
#include "softgait/bundle.h"
#include "softgait/error.h"
#include "softgait/evolve/material.h"
#include "softgait/evolve/plot.h"
#include "softgait/file_io.h"
#include "softgait/json_reader.h"
#include "softgait/render/renderer.h"
#include "softgait/version.h"

namespace softgait::evolve {

namespace {

namespace fs = std::filesystem;

std::string html_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::string& bytes) {
  static const char* const kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) | (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string png_img(const std::string& png_bytes, const std::string& alt, const std::string& cls = {}) {
  return "<img" + (cls.empty() ? std::string() : " class=\"" + cls + "\"") + " alt=\"" + html_escape(alt) +
         "\" src=\"data:image/png;base64," + base64(png_bytes) + "\">";
}

std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "&ndash;";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

bool exists(const std::string& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

// A JSON file as read: its text and, when it parses, its value (null when it does not).
struct JsonFile {
  std::string text;
  json::Json value;
};
JsonFile read_json_file(const std::string& path) {
  JsonFile f{read_file(path, 16LL << 20), nullptr};
  try {
    f.value = json::parse(f.text, path);
  } catch (const Error&) {
    f.value = nullptr;
  }
  return f;
}
// Pretty-printed, or its text as it is when it does not parse (a report shows what is there).
std::string pretty(const JsonFile& f) { return f.value.is_null() ? f.text : json::dump(f.value); }

// The best genome's properties (kMaterialProperties) with their units and where each lies in its
// evolution bounds, or nothing when best.json holds none that parse (a report shows what is there).
std::string properties_table(const json::Json& best) {
  if (!best.is_object() || !best.contains("properties") || !best["properties"].is_object()) return {};
  const json::Json& p = best["properties"];
  std::ostringstream h;
  h << "<table class=\"properties\">\n<tr><th>property</th><th>value</th><th>unit</th><th>bounds</th>"
       "<th>place in the bounds</th></tr>\n";
  for (const MaterialProperty& m : kMaterialProperties) {
    if (!p.contains(m.name) || !p[m.name].is_number()) return {};
    const double v = p[m.name].get<double>(), place = (v - m.bounds.lo) / (m.bounds.hi - m.bounds.lo);
    h << "<tr><td>" << m.name << "</td><td class=\"num\">" << fmt(v, "%.6g") << "</td><td>" << m.unit << "</td><td>"
      << fmt(m.bounds.lo, "%.6g") << " .. " << fmt(m.bounds.hi, "%.6g") << "</td><td class=\"num\">" << fmt(100 * place, "%.0f")
      << "%</td></tr>\n";
  }
  h << "</table>\n<p class=\"note\">Place in the bounds: 0% at the lower bound, 100% at the upper one. "
       "A property evolution keeps at a bound is one the fitness would push further.</p>\n";
  return h.str();
}

// Densities in the order the run used them: the log's density column, then the mesh switches.
std::vector<std::string> densities_used(const RunData& run) {
  std::vector<std::string> out;
  auto add = [&](const std::string& d) {
    if (!d.empty() && std::find(out.begin(), out.end(), d) == out.end()) out.push_back(d);
  };
  for (const LogRow& r : run.log) add(r.density);
  for (const SwitchEvent& s : run.mesh_switches) {
    add(s.from);
    add(s.to);
  }
  return out;
}

// An iso view of one density with its muscles (as the author's previews draw it).
std::string render_density_png(const Density& d, render::Renderer& renderer, const std::string& tmp_dir) {
  render::Scene scene;
  scene.add_mesh(d.surface);
  for (const Muscle& m : d.muscles) {
    const Vec3 a = d.tet.vertices[static_cast<size_t>(m.vertices[0])], b = d.tet.vertices[static_cast<size_t>(m.vertices[1])];
    scene.add_line(a, b, render::palette::kMuscle, 4.0f);
    scene.add_marker(a, render::palette::kMarker, 7.0f);
    scene.add_marker(b, render::palette::kMarker, 7.0f);
  }
  render::Ground ground;
  ground.height = bounding_box(d.tet.vertices).lo.y;
  scene.ground = ground;
  render::Camera camera;
  camera.width = 480;
  camera.height = 360;
  const std::string path = tmp_dir + "/" + d.name + "-iso.png";
  render::write_png(path, renderer.render(scene, camera));
  return read_file(path);
}

const char* kStyle = R"(
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; color: #1a1a1f; margin: 2em auto; max-width: 1400px; padding: 0 1.5em; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.2em; border-bottom: 1px solid #ddd; padding-bottom: 0.2em; margin-top: 2em; }
.sub { color: #666; margin-top: 0; }
img { max-width: 100%; height: auto; border: 1px solid #eee; }
video { max-width: 100%; border: 1px solid #eee; background: #fff; }
pre { background: #f7f7f9; border: 1px solid #e4e4e8; padding: 0.8em; overflow: auto; max-height: 32em; font-size: 0.85em; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 0.3em 0.7em; text-align: left; vertical-align: top; }
th { background: #f2f2f5; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.json { font-family: "DejaVu Sans Mono", monospace; font-size: 0.85em; word-break: break-all; }
.densities { display: flex; flex-wrap: wrap; gap: 1em; }
.densities figure { margin: 0; }
.densities img { width: 420px; }
figcaption { text-align: center; color: #444; font-size: 0.9em; }
.note { color: #777; font-style: italic; }
)";

// The page's head, its heading and the line under it (folder, generations, evaluations, hours).
void write_heading(std::ostream& h, const std::string& title, const std::string& run_dir, const RunData& run) {
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" << html_escape(title)
    << "</title>\n<style>" << kStyle << "</style>\n</head>\n<body>\n";
  h << "<h1>" << html_escape(title) << "</h1>\n<p class=\"sub\">" << html_escape(fs::absolute(run_dir).string());
  if (!run.log.empty()) {
    const LogRow& last = run.log.back();
    h << " &middot; " << run.log.size() << " generations logged (last: " << last.generation << ")";
    if (last.evaluations > 0) h << " &middot; " << last.evaluations << " evaluations";
    if (last.wall_seconds >= 0) h << " &middot; " << fmt(last.wall_seconds / 3600.0, "%.2f") << " h";
  }
  h << "</p>\n";
}

void write_fitness(std::ostream& h, const RunData& run, const std::string& run_dir, const std::string& tmp_dir) {
  h << "<h2>Fitness</h2>\n";
  if (run.log.empty()) {
    h << "<p class=\"note\">log.csv has no generations yet.</p>\n";
    return;
  }
  PlotOptions po;
  po.out = tmp_dir + "/fitness.png";
  po.by_hours = run.log.front().wall_seconds >= 0;
  po.width = 1400;
  po.height = 500;
  plot_runs({run_dir}, po);
  h << png_img(read_file(po.out), "best and mean fitness against generations and hours", "plot") << "\n";
}

// The <video> source for `video`: a data URI up to `embed_limit_bytes`, else the name of a copy
// beside `out_html`.
std::string video_source(const std::string& video, const std::string& out_html, long long embed_limit_bytes) {
  std::error_code ec;
  const auto size = static_cast<long long>(fs::file_size(video, ec));
  if (!ec && size <= embed_limit_bytes)
    return "data:video/mp4;base64," + base64(read_file(video, embed_limit_bytes + 1));
  // Too large to embed: a copy beside the page, referenced by its relative name.
  const fs::path page(out_html);
  const std::string name = page.stem().string() + ".mp4";
  const fs::path beside = page.parent_path().empty() ? fs::path(name) : page.parent_path() / name;
  const std::string part = beside.string() + ".tmp-" + std::to_string(::getpid());
  fs::copy_file(video, part, fs::copy_options::overwrite_existing, ec);
  if (!ec) fs::rename(part, beside, ec);
  if (ec) {
    std::error_code ignore;
    fs::remove(part, ignore);
    throw Error(beside.string(), 0, "cannot copy the replay video here: " + ec.message());
  }
  return name;
}

// The replay's filmstrip and video, then best.json with its properties table.
void write_best_gait(std::ostream& h, const RunFolder& folder, const ReportOptions& options,
                     const std::string& out_html) {
  h << "<h2>Best gait</h2>\n";
  const std::string replay_dir = options.replay_dir.empty() ? folder.replay_dir() : options.replay_dir;
  const std::string strip = replay_dir + "/filmstrip.png", video = replay_dir + "/replay.mp4";
  if (exists(strip)) h << png_img(read_file(strip), "filmstrip of the best gait", "filmstrip") << "\n";
  if (exists(video)) {
    const std::string src = video_source(video, out_html, options.embed_limit_bytes);
    h << "<p><video controls loop muted playsinline preload=\"metadata\" src=\"" << html_escape(src)
      << "\">the best gait's replay (your browser cannot play MP4)</video></p>\n";
  }
  if (!exists(strip) && !exists(video))
    h << "<p class=\"note\">No replay in " << html_escape(replay_dir)
      << " (render one with the replay command to see the best gait here).</p>\n";
  if (exists(folder.best_file())) {
    const JsonFile best = read_json_file(folder.best_file());
    h << properties_table(best.value);
    h << "<p>best.json:</p>\n<pre>" << html_escape(pretty(best)) << "</pre>\n";
  }
}

// One figure per density used: the bundle's preview (or one rendered from the bundle) with its
// size, or only the name without a bundle.
void write_densities(std::ostream& h, const RunData& run, const std::string& bundle_dir, const std::string& tmp_dir) {
  const std::vector<std::string> densities = densities_used(run);
  h << "<h2>Mesh densities used</h2>\n";
  if (densities.empty()) {
    h << "<p class=\"note\">log.csv names no density.</p>\n";
    return;
  }
  std::optional<Bundle> bundle;
  std::unique_ptr<render::Renderer> renderer;
  h << "<div class=\"densities\">\n";
  for (const std::string& d : densities) {
    std::string png, caption = d;
    if (!bundle_dir.empty()) {
      const std::string preview = bundle_dir + "/previews/" + d + "-iso.png";
      if (exists(preview)) png = read_file(preview);
      if (!bundle) bundle = read_bundle(bundle_dir);
      const Density& den = bundle->density(d);
      caption += " (" + std::to_string(den.tet.vertices.size()) + " vertices, " + std::to_string(den.tet.tets.size()) +
                 " tets, " + std::to_string(den.muscles.size()) + " muscles)";
      if (png.empty()) {
        if (!renderer) renderer = std::make_unique<render::Renderer>();
        png = render_density_png(den, *renderer, tmp_dir);
      }
    }
    h << "<figure>" << (png.empty() ? std::string() : png_img(png, "density " + d, "density")) << "<figcaption>"
      << html_escape(caption) << "</figcaption></figure>\n";
  }
  h << "</div>\n";
  if (bundle_dir.empty()) h << "<p class=\"note\">No bundle given: densities listed without previews.</p>\n";
}

void write_switches(std::ostream& h, const RunData& run) {
  h << "<h2>Mesh switches</h2>\n";
  if (run.mesh_switches.empty()) {
    h << "<p class=\"note\">The run stayed on one mesh.</p>\n";
  } else {
    h << "<table class=\"switches\">\n<tr><th>generation</th><th>from</th><th>to</th><th>best before</th>"
         "<th>best after</th><th>transfer ratio</th><th>rank correlation</th><th>source</th></tr>\n";
    for (const SwitchEvent& s : run.mesh_switches)
      h << "<tr><td class=\"num\">" << s.generation << "</td><td>" << html_escape(s.from) << "</td><td>"
        << html_escape(s.to) << "</td><td class=\"num\">" << fmt(s.best_before) << "</td><td class=\"num\">"
        << fmt(s.best_after) << "</td><td class=\"num\">" << fmt(s.transfer_ratio, "%.3f") << "</td><td class=\"num\">"
        << fmt(s.rank_correlation, "%.3f") << "</td><td>" << (s.from_log ? "log.csv" : "events.jsonl") << "</td></tr>\n";
    h << "</table>\n<p class=\"note\">Transfer ratio: best fitness on the new mesh / best on the old one.</p>\n";
  }
  if (!run.phase_switches.empty()) {
    h << "<h2>Phase switches</h2>\n<table class=\"phases\">\n<tr><th>generation</th><th>from</th><th>to</th></tr>\n";
    for (const SwitchEvent& s : run.phase_switches)
      h << "<tr><td class=\"num\">" << s.generation << "</td><td>" << html_escape(s.from) << "</td><td>"
        << html_escape(s.to) << "</td></tr>\n";
    h << "</table>\n";
  }
}

void write_config(std::ostream& h, const RunFolder& folder) {
  h << "<h2>Configuration</h2>\n";
  if (exists(folder.config_file()))
    h << "<pre>" << html_escape(pretty(read_json_file(folder.config_file()))) << "</pre>\n";
  else
    h << "<p class=\"note\">No config.json in the run folder.</p>\n";
}

void write_events(std::ostream& h, const RunData& run) {
  h << "<h2>Event log</h2>\n";
  if (run.events.empty()) {
    h << "<p class=\"note\">No events.jsonl, or it is empty.</p>\n";
    return;
  }
  constexpr size_t kMaxEvents = 2000;
  h << "<table class=\"events\">\n<tr><th>line</th><th>generation</th><th>event</th><th>record</th></tr>\n";
  for (size_t i = 0; i < run.events.size() && i < kMaxEvents; ++i) {
    const RunEvent& e = run.events[i];
    h << "<tr><td class=\"num\">" << e.line << "</td><td class=\"num\">"
      << (e.generation >= 0 ? std::to_string(e.generation) : std::string("&ndash;")) << "</td><td>"
      << html_escape(e.type) << "</td><td class=\"json\">" << html_escape(e.json) << "</td></tr>\n";
  }
  h << "</table>\n";
  if (run.events.size() > kMaxEvents)
    h << "<p class=\"note\">" << run.events.size() - kMaxEvents << " more events in events.jsonl.</p>\n";
}

}  // namespace

void write_report(const std::string& run_dir, const std::string& bundle_dir, const std::string& out_html,
                  const ReportOptions& options) {
  if (out_html.empty()) throw Error("report: no output file given");
  const RunFolder folder(run_dir);
  const RunData run = folder.data();
  detail::TempDir tmp("softgait-report");

  std::ostringstream h;
  write_heading(h, options.title.empty() ? "softgait run " + run.name : options.title, run_dir, run);
  write_fitness(h, run, run_dir, tmp.path());
  write_best_gait(h, folder, options, out_html);
  write_densities(h, run, bundle_dir, tmp.path());
  write_switches(h, run);
  write_config(h, folder);
  write_events(h, run);
  h << "<p class=\"sub\">written by softgait " << kVersion << " (commit " << build_commit() << ")</p>\n</body>\n</html>\n";
  write_file_atomic(out_html, h.str());
}

}  // namespace softgait::evolve
