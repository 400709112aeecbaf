// PNG output, bitmap text and contact sheets: plain CPU code on Image.
#include "softgait/render/image.h"

// stb functions are made static so that other libraries may embed their own copies.
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_easy_font.h>
#include <stb_image_write.h>
#include <unistd.h>  // getpid

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "softgait/error.h"

namespace softgait::render {
namespace {

constexpr int kMaxSide = 16384;
constexpr int kLineStep = 12;     // stb_easy_font's line advance
constexpr int kGlyphHeight = 10;  // rows a line of glyphs covers, descenders included

uint8_t to_byte(float v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }

void check_image(const Image& image, const std::string& what) {
  if (image.width < 1 || image.height < 1 || image.width > kMaxSide || image.height > kMaxSide)
    throw Error(what + ": image size " + std::to_string(image.width) + " x " + std::to_string(image.height) +
                " outside 1.." + std::to_string(kMaxSide));
  size_t expected = static_cast<size_t>(image.width) * image.height * 4;
  if (image.rgba.size() != expected)
    throw Error(what + ": image has " + std::to_string(image.rgba.size()) + " bytes, expected " +
                std::to_string(expected) + " (width x height x 4)");
}

// stb_easy_font indexes its tables by (c - 32): keep to printable ASCII.
std::string printable(const std::string& text) {
  std::string out = text;
  for (char& c : out)
    if (c != '\n' && (c < 32 || c > 126)) c = '?';
  return out;
}

void append(std::vector<uint8_t>* out, const void* data, int size) {
  const auto* bytes = static_cast<const uint8_t*>(data);
  out->insert(out->end(), bytes, bytes + size);
}

}  // namespace

Image make_image(int width, int height, Colour fill) {
  Image image;
  image.width = width;
  image.height = height;
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide)
    throw Error("make_image: size " + std::to_string(width) + " x " + std::to_string(height) +
                " outside 1.." + std::to_string(kMaxSide));
  image.rgba.resize(static_cast<size_t>(width) * height * 4);
  const uint8_t px[4] = {to_byte(fill.r), to_byte(fill.g), to_byte(fill.b), to_byte(fill.a)};
  for (size_t i = 0; i < image.rgba.size(); i += 4) std::memcpy(&image.rgba[i], px, 4);
  return image;
}

void write_png(const std::string& path, const Image& image) {
  check_image(image, path);
  std::vector<uint8_t> png;
  int ok = stbi_write_png_to_func(
      [](void* context, void* data, int size) {
        append(static_cast<std::vector<uint8_t>*>(context), data, size);
      },
      &png, image.width, image.height, 4, image.rgba.data(), image.width * 4);
  if (!ok || png.empty()) throw Error(path + ": PNG encoding failed");

  const std::string tmp = path + ".tmp-" + std::to_string(static_cast<long>(getpid()));
  std::FILE* file = std::fopen(tmp.c_str(), "wb");
  if (!file) throw Error(path + ": cannot create " + tmp + ": " + std::strerror(errno));
  bool written = std::fwrite(png.data(), 1, png.size(), file) == png.size();
  int write_errno = errno;
  if (std::fclose(file) != 0 && written) {
    written = false;
    write_errno = errno;
  }
  if (!written) {
    std::remove(tmp.c_str());
    throw Error(path + ": cannot write " + tmp + ": " + std::strerror(write_errno));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    int rename_errno = errno;
    std::remove(tmp.c_str());
    throw Error(path + ": cannot rename " + tmp + " into place: " + std::strerror(rename_errno));
  }
}

void text_size(const std::string& text, int scale, int* width, int* height) {
  std::string s = printable(text);
  int lines = 1 + static_cast<int>(std::count(s.begin(), s.end(), '\n'));
  int w = s.empty() ? 0 : stb_easy_font_width(s.data());
  if (width) *width = w * std::max(scale, 1);
  if (height) *height = (kLineStep * (lines - 1) + kGlyphHeight) * std::max(scale, 1);
}

void draw_text(Image& image, int x, int y, const std::string& text, Colour colour, int scale) {
  check_image(image, "draw_text");
  if (text.empty()) return;
  scale = std::max(scale, 1);
  std::string s = printable(text);
  // Each glyph is a set of axis-aligned unit rectangles, 4 vertices of 16 bytes each.
  std::vector<char> quads(s.size() * 64 * 40 + 64);
  int count = stb_easy_font_print(0, 0, s.data(), nullptr, quads.data(), static_cast<int>(quads.size()));
  const float a = std::clamp(colour.a, 0.0f, 1.0f);
  const float rgb[3] = {colour.r, colour.g, colour.b};
  for (int q = 0; q < count; ++q) {
    float corner[2][2];
    for (int k = 0; k < 2; ++k)  // vertices 0 and 2 are opposite corners
      std::memcpy(corner[k], quads.data() + q * 64 + k * 32, 2 * sizeof(float));
    int x0 = x + static_cast<int>(std::lround(corner[0][0])) * scale;
    int y0 = y + static_cast<int>(std::lround(corner[0][1])) * scale;
    int x1 = x + static_cast<int>(std::lround(corner[1][0])) * scale;
    int y1 = y + static_cast<int>(std::lround(corner[1][1])) * scale;
    x0 = std::max(x0, 0), y0 = std::max(y0, 0);
    x1 = std::min(x1, image.width), y1 = std::min(y1, image.height);
    for (int py = y0; py < y1; ++py)
      for (int px = x0; px < x1; ++px) {
        uint8_t* p = image.pixel(px, py);
        for (int c = 0; c < 3; ++c) p[c] = to_byte(rgb[c] * a + (p[c] / 255.0f) * (1.0f - a));
      }
  }
}

Image contact_sheet(const std::vector<Image>& panels, const std::vector<std::string>& labels, int columns,
                    const SheetStyle& style) {
  if (panels.empty()) throw Error("contact_sheet: no panels");
  if (!labels.empty() && labels.size() != panels.size())
    throw Error("contact_sheet: " + std::to_string(labels.size()) + " labels for " +
                std::to_string(panels.size()) + " panels (expected one per panel, or none)");
  if (columns < 1) throw Error("contact_sheet: columns = " + std::to_string(columns) + ", expected >= 1");
  if (style.gap < 0 || style.label_scale < 1)
    throw Error("contact_sheet: gap must be >= 0 and label_scale >= 1");
  int cell_w = 0, cell_h = 0;
  for (size_t i = 0; i < panels.size(); ++i) {
    check_image(panels[i], "contact_sheet: panel " + std::to_string(i));
    cell_w = std::max(cell_w, panels[i].width);
    cell_h = std::max(cell_h, panels[i].height);
  }
  const int n = static_cast<int>(panels.size());
  const int cols = std::min(columns, n);
  const int rows = (n + cols - 1) / cols;
  int text_h = 0;  // the tallest label's: a caption of two lines gets a strip of two lines
  for (const std::string& label : labels) {
    int h = 0;
    text_size(label, style.label_scale, nullptr, &h);
    text_h = std::max(text_h, h);
  }
  const int label_h = labels.empty() ? 0 : text_h + style.gap / 2;
  const long long width = static_cast<long long>(cols) * cell_w + (cols + 1LL) * style.gap;
  const long long height = static_cast<long long>(rows) * (cell_h + label_h) + (rows + 1LL) * style.gap;
  if (width > kMaxSide || height > kMaxSide)
    throw Error("contact_sheet: sheet would be " + std::to_string(width) + " x " + std::to_string(height) +
                ", more than " + std::to_string(kMaxSide) + " a side");
  Image sheet = make_image(static_cast<int>(width), static_cast<int>(height), style.background);
  for (int i = 0; i < n; ++i) {
    const Image& panel = panels[i];
    const int cx = style.gap + (i % cols) * (cell_w + style.gap);
    const int cy = style.gap + (i / cols) * (cell_h + label_h + style.gap);
    const int ox = cx + (cell_w - panel.width) / 2, oy = cy + (cell_h - panel.height) / 2;
    for (int y = 0; y < panel.height; ++y)
      std::memcpy(sheet.pixel(ox, oy + y), panel.pixel(0, y), static_cast<size_t>(panel.width) * 4);
    if (!labels.empty()) {
      int tw = 0;
      text_size(labels[i], style.label_scale, &tw, nullptr);
      // A label wider than its cell starts at the cell's left edge.
      const int tx = cx + std::max(0, (cell_w - tw) / 2);
      draw_text(sheet, tx, cy + cell_h + style.gap / 2, labels[i], style.text, style.label_scale);
    }
  }
  return sheet;
}

}  // namespace softgait::render
