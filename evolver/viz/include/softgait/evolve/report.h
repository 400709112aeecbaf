#pragma once
/// One self-contained HTML page about a run folder: config, fitness plot, the densities used, the
/// best gait's filmstrip and video, the mesh switches with their transfer ratios, and the event log.
#include <string>

namespace softgait::evolve {

struct ReportOptions {
  /// Folder holding the best gait's replay (filmstrip.png, replay.mp4, as replay() writes them);
  /// empty: `<run_dir>/replay`. When it has neither file the page says so.
  std::string replay_dir;
  /// A video larger than this is copied beside the page (`<page stem>.mp4`) instead of embedded.
  long long embed_limit_bytes = 20LL << 20;
  std::string title;  ///< page heading; empty: "softgait run <folder name>"
};

/// Write `out_html` (atomically). Images are embedded as base64 data URIs and so is the video up to
/// embed_limit_bytes. Density previews come from `bundle_dir`/previews/<density>-iso.png when the
/// bundle has them, else are rendered from the bundle; with an empty `bundle_dir` the densities
/// are only listed. Throws Error naming the file that is missing or malformed (log.csv is required;
/// config.json, events.jsonl and best.json are shown when present), or when gnuplot fails.
void write_report(const std::string& run_dir, const std::string& bundle_dir, const std::string& out_html,
                  const ReportOptions& options = {});

}  // namespace softgait::evolve
