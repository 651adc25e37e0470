// Draws one frame of a Layout (freemo/render/scene.hpp) with Cairo, antialiased: white background, bones coloured by
// part (body, left hand, right hand), a placeholder head circle, panel captions and a thin time bar at the bottom.
//
// Needs Cairo (Debian libcairo2-dev; CMake: cmake/FindCairo.cmake, target Cairo::cairo). Only the render programs
// include this header, so the rest of the kit does not depend on Cairo.
// The frame is Cairo's ARGB32: 4 bytes per pixel, native-endian 0xAARRGGBB words (on little-endian machines the
// bytes are B, G, R, A: ffmpeg's "bgra"), rows of width*4 bytes, opaque.
#pragma once

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/render/scene.hpp"

namespace freemo::render {

struct FrameOptions {
  bool captions = true;  ///< draw each panel's label at its top left
  bool time_bar = true;  ///< a 3-pixel bar at the bottom showing how far the frame is into the motion
  Palette palette;
};

/// One frame's pixels (the per-call buffer of a FrameRenderer).
struct FrameImage {
  int width = 0, height = 0;
  std::vector<std::uint32_t> pixels;  ///< 0xAARRGGBB, row-major, width*height
  std::uint32_t at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
  /// Red, green, blue of pixel (x, y) in 0-255.
  int red(int x, int y) const { return static_cast<int>((at(x, y) >> 16) & 255u); }
  int green(int x, int y) const { return static_cast<int>((at(x, y) >> 8) & 255u); }
  int blue(int x, int y) const { return static_cast<int>(at(x, y) & 255u); }
};

/// Draws frames of a layout. Const after construction; draw() may run on several threads, each with its own image.
class FrameRenderer {
 public:
  explicit FrameRenderer(const Layout& layout, FrameOptions options = {}) : layout_(layout), options_(options) {}

  /// Draws frame `f` into `out` (resized as needed).
  void draw(std::size_t f, FrameImage& out) const {
    const int W = layout_.width(), H = layout_.height();
    out.width = W;
    out.height = H;
    out.pixels.assign(static_cast<std::size_t>(W) * H, 0u);
    const int stride = cairo_format_stride_for_width(CAIRO_FORMAT_ARGB32, W);
    if (stride != W * 4) throw value_error("render: unexpected Cairo stride");
    cairo_surface_t* surface = cairo_image_surface_create_for_data(reinterpret_cast<unsigned char*>(out.pixels.data()),
                                                                   CAIRO_FORMAT_ARGB32, W, H, stride);
    cairo_t* cr = cairo_create(surface);
    const cairo_status_t st = cairo_status(cr);
    if (st != CAIRO_STATUS_SUCCESS) {
      cairo_destroy(cr);
      cairo_surface_destroy(surface);
      throw value_error(std::string("render: Cairo: ") + cairo_status_to_string(st));
    }
    paint(cr, f);
    cairo_surface_flush(surface);
    cairo_destroy(cr);
    cairo_surface_destroy(surface);
  }

 private:
  static void rgb(cairo_t* cr, const double (&c)[3]) { cairo_set_source_rgb(cr, c[0], c[1], c[2]); }

  void paint(cairo_t* cr, std::size_t f) const {
    const Palette& pal = options_.palette;
    const LayoutOptions& lo = layout_.options();
    rgb(cr, pal.background);
    cairo_paint(cr);
    cairo_set_antialias(cr, CAIRO_ANTIALIAS_BEST);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    const FrameStrokes s = layout_.strokes(f);
    // Heads first (filled lightly, outlined), then the bones over them.
    for (const auto& h : s.heads) {
      cairo_new_path(cr);
      cairo_arc(cr, h.x, h.y, h.r, 0, 6.283185307179586);
      cairo_set_source_rgba(cr, pal.head[0], pal.head[1], pal.head[2], 0.18);
      cairo_fill_preserve(cr);
      rgb(cr, pal.head);
      cairo_set_line_width(cr, lo.line_width * 0.75);
      cairo_stroke(cr);
    }
    for (const auto& l : s.lines) {
      cairo_new_path(cr);
      cairo_move_to(cr, l.x0, l.y0);
      cairo_line_to(cr, l.x1, l.y1);
      rgb(cr, pal.part[static_cast<int>(l.part)]);
      cairo_set_line_width(cr, l.part == Part::body ? lo.line_width : lo.line_width * 2.0 / 3.0);
      cairo_stroke(cr);
    }
    const int n = static_cast<int>(layout_.panels().size());
    if (n > 1) {  // thin separators between panels
      cairo_set_source_rgb(cr, 0.85, 0.85, 0.85);
      cairo_set_line_width(cr, 1.0);
      for (int k = 1; k < n; ++k) {
        cairo_move_to(cr, k * lo.panel_width + 0.5, 0);
        cairo_line_to(cr, k * lo.panel_width + 0.5, lo.panel_height);
      }
      cairo_stroke(cr);
    }
    if (options_.captions) {
      cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
      cairo_set_font_size(cr, std::max(10.0, lo.panel_height / 36.0));
      rgb(cr, pal.text);
      for (int k = 0; k < n; ++k) {
        cairo_move_to(cr, k * lo.panel_width + 8, 8 + lo.panel_height / 36.0);
        cairo_show_text(cr, layout_.panels()[static_cast<std::size_t>(k)].label.c_str());
      }
    }
    if (options_.time_bar && layout_.frames() > 1) {
      const double frac = static_cast<double>(f) / static_cast<double>(layout_.frames() - 1);
      cairo_set_source_rgb(cr, 0.80, 0.80, 0.80);
      cairo_rectangle(cr, 0, layout_.height() - 3, layout_.width(), 3);
      cairo_fill(cr);
      rgb(cr, pal.part[0]);
      cairo_rectangle(cr, 0, layout_.height() - 3, frac * layout_.width(), 3);
      cairo_fill(cr);
    }
  }

  const Layout& layout_;
  FrameOptions options_;
};

}  // namespace freemo::render
