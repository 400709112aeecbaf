#pragma once
/// Fitness plots of run folders (thesis figs. 8/9 style), drawn by the gnuplot program.
#include <string>
#include <vector>

#include "softgait/evolve/run_folder.h"

namespace softgait::evolve {

/// A fitness figure of one or more runs.
struct PlotOptions {
  /// The figure file, written atomically; its extension chooses the format: .png, .svg or .pdf.
  std::string out;
  bool by_generation = true;   ///< a panel of fitness against generation
  bool by_hours = true;        ///< a panel of fitness against wall-clock time (s, min or hours by the longest run; side by side)
  int width = 1400, height = 520;  ///< pixels of the whole figure, each in [200, 8000]
  std::vector<std::string> labels;  ///< legend name per run; empty: folder names
  /// Optional group per run (e.g. the configuration of a run in an experiment table): runs of one
  /// group share a colour and one legend entry named by the group; empty: one colour per run.
  std::vector<std::string> groups;
  bool mean = true;            ///< also draw each run's population mean (dashed)
  std::string title;           ///< above the panels; empty for none
  /// When set, the data files and plot.gp are written here and kept (re-run `gnuplot plot.gp` to
  /// restyle the figure); otherwise they live in a temporary folder.
  std::string work_dir;
};

/// Plot best (solid) and mean (dashed) fitness of each run, lines through points (so a run of one
/// generation shows), overlaid in distinct colours with a
/// legend, marking mesh switches (dash-dot lines in the run's colour, labelled with the new
/// density) and phase switches (grey dotted lines, labelled with the phase). Throws Error when a
/// run cannot be read, a run has no wall-clock column for the hours panel, the output's extension is
/// not .png, .svg or .pdf, or gnuplot is missing or fails.
void plot_runs(const std::vector<std::string>& run_dirs, const PlotOptions& options);

}  // namespace softgait::evolve
