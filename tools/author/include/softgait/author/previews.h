#pragma once
/// Preview pictures of a bundle's densities: shaded surface with its edges, muscles as bold yellow
/// lines with their endpoints marked, and a contact sheet with one panel per density.
#include <string>
#include <vector>

#include "softgait/bundle.h"

namespace softgait::author {

/// PNG of one density seen from `view` (side, top, front or iso), width x height pixels.
void write_density_preview(const Density& density, const std::string& view, int width, int height,
                           const std::string& png_path);

/// PNG contact sheet: one labelled panel per density (name, vertex and tet counts), each panel
/// width x height, all from `view`.
void write_contact_sheet(const std::vector<Density>& densities, const std::string& view, int width, int height,
                         const std::string& png_path);

}  // namespace softgait::author
