#pragma once
// Helpers shared by the viewing-tool tests: small run folders in the run module's format, PNG reading.
#include <stb_image.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "softgait/error.h"

namespace softgait::evolve::test {

struct Png {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;  // width x height x 3
};

inline Png read_png(const std::string& path) {
  Png p;
  int n = 0;
  unsigned char* data = stbi_load(path.c_str(), &p.width, &p.height, &n, 3);
  if (!data) throw Error(path + ": cannot read PNG");
  p.rgb.assign(data, data + static_cast<size_t>(p.width) * p.height * 3);
  stbi_image_free(data);
  return p;
}

/// Fraction of pixels that are not white.
inline double non_white_fraction(const Png& p) {
  long n = 0;
  for (size_t i = 0; i < p.rgb.size(); i += 3) n += !(p.rgb[i] == 255 && p.rgb[i + 1] == 255 && p.rgb[i + 2] == 255);
  return double(n) / (double(p.width) * p.height);
}

/// Pixels within `tol` per channel of the colour #rrggbb.
inline long count_rgb(const Png& p, unsigned rgb, int tol = 24) {
  const int r = (rgb >> 16) & 255, g = (rgb >> 8) & 255, b = rgb & 255;
  long n = 0;
  for (size_t i = 0; i < p.rgb.size(); i += 3)
    n += std::abs(p.rgb[i] - r) <= tol && std::abs(p.rgb[i + 1] - g) <= tol && std::abs(p.rgb[i + 2] - b) <= tol;
  return n;
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  if (!f) throw Error(path + ": cannot write");
}

/// A run folder as softgait's run module writes it: `generations` rows of log.csv (60 s each),
/// the phase switching from "gait" to "joint" at `phase_at` and the density from "low" to
/// "medium" at `mesh_at` (no switch when < 0), with or without the matching events.jsonl.
inline void write_fixture_run(const std::string& dir, int generations, int phase_at, int mesh_at, bool events,
                              double scale = 1.0) {
  std::filesystem::create_directories(dir);
  std::string log = "generation,phase,density,best,mean,diverged,evaluations,wall_seconds\n";
  for (int g = 0; g < generations; ++g) {
    const bool after = mesh_at >= 0 && g >= mesh_at;
    const double best = scale * (after ? 0.4 + 0.05 * (g - mesh_at) : 0.5 + 0.08 * g);
    char row[256];
    std::snprintf(row, sizeof row, "%d,%s,%s,%.17g,%.17g,%d,%d,%.3f\n", g, g >= phase_at ? "joint" : "gait",
                  after ? "medium" : "low", best, 0.6 * best, g % 3, 20 * (g + 1), 60.0 * (g + 1));
    log += row;
  }
  write_text(dir + "/log.csv", log);
  write_text(dir + "/config.json", "{\n  \"mode\": \"coevolution\",\n  \"population\": 20,\n  \"seed\": 7\n}\n");
  if (events) {
    std::string ev = "{\"generation\":0,\"event\":\"start\",\"seed\":7}\n";
    if (phase_at < generations)
      ev += "{\"generation\":" + std::to_string(phase_at) + ",\"event\":\"phase\",\"from\":\"gait\",\"to\":\"joint\",\"best_so_far\":1.2}\n";
    if (mesh_at >= 0)
      ev += "{\"generation\":" + std::to_string(mesh_at) +
            ",\"event\":\"mesh\",\"from\":\"low\",\"to\":\"medium\",\"population\":\"joint\",\"best_before\":1.6,"
            "\"best_after\":0.8,\"transfer_ratio\":0.5,\"rank_correlation\":0.75}\n";
    ev += "{\"generation\":3,\"event\":\"diverged\",\"population\":\"gait\",\"ids\":[4,9]}\n";
    write_text(dir + "/events.jsonl", ev);
  }
}

}  // namespace softgait::evolve::test
