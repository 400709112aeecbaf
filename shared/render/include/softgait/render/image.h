#pragma once
/// RGBA images: PNG output, text labels and contact sheets (CPU only, no GL context needed).
#include <cstdint>
#include <string>
#include <vector>

namespace softgait::render {

/// An sRGB colour with alpha, each channel in [0, 1] (stored as the byte round(v * 255)).
struct Colour {
  float r = 0, g = 0, b = 0, a = 1;
};

/// 8-bit RGBA pixels, rows top to bottom: rgba holds width x height x 4 bytes.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;
  /// Pointer to the 4 bytes of pixel (x, y), y = 0 the top row; no bounds check.
  uint8_t* pixel(int x, int y) { return rgba.data() + (static_cast<size_t>(y) * width + x) * 4; }
  const uint8_t* pixel(int x, int y) const { return rgba.data() + (static_cast<size_t>(y) * width + x) * 4; }
};

/// A width x height image filled with `fill` (opaque unless fill.a < 1); throws Error if a side is
/// outside [1, 16384].
Image make_image(int width, int height, Colour fill);

/// Write `image` as a PNG: encoded in memory, written to `path.tmp-<pid>` and renamed over `path`.
/// Throws Error naming the path when the image is malformed or the file cannot be written.
void write_png(const std::string& path, const Image& image);

/// Width and height in pixels of `text` drawn by draw_text at `scale` (lines separated by '\n').
void text_size(const std::string& text, int scale, int* width, int* height);
/// Draw `text` (printable ASCII, '\n' starts a line) with its top-left corner at pixel (x, y) in a
/// blocky bitmap font, each font pixel `scale` x `scale` image pixels; clipped to the image.
void draw_text(Image& image, int x, int y, const std::string& text, Colour colour, int scale = 2);

/// Layout of a contact sheet.
struct SheetStyle {
  int gap = 16;         ///< pixels between cells and around the sheet
  int label_scale = 2;  ///< font scale of the labels
  Colour background{1, 1, 1, 1};
  Colour text{0.1f, 0.1f, 0.12f, 1};
};

/// Panels laid out row by row in `columns` columns (capped at the panel count), each panel centred
/// in a cell of the largest panel's size with its label centred in a strip below it.
/// Sheet size: width = c * W + (c + 1) * gap, height = r * (H + L) + (r + 1) * gap, where W x H
/// is the largest panel, r = ceil(n / c) and L = label strip height (text height + gap / 2, 0
/// when `labels` is empty). `labels` is empty or one per panel; throws Error on bad arguments.
Image contact_sheet(const std::vector<Image>& panels, const std::vector<std::string>& labels, int columns,
                    const SheetStyle& style = {});

}  // namespace softgait::render
