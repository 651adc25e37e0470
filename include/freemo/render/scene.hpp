// What a rendering shows: panels of 2D skeleton motion side by side, one fit-to-frame mapping shared by all of them,
// and, per frame, the list of strokes (bones, head) in pixels. No drawing library here: the Cairo frames
// (freemo/render/cairo_frame.hpp) and the web page (freemo/render/html_page.hpp) both draw from this list.
//
// Mapping. The official visualisation (TheTempAccount/Co-Speech-Motion-Generation b721f97,
// src/visualise/draw_utils.py) maps the localised coordinates by x 80 px + (694.51, 319.64) on a 1280x720 canvas,
// which crops motions that move far. Here the scale and offset are fitted instead: the bounding box of every present
// point (confidence > 0) of every frame of every panel is scaled uniformly to fill the panel minus a margin, and
// centred. All panels share the one mapping, so sizes stay comparable between samples and between ground truth and
// generated motion.
//
// 3D motions (BVH) are projected first with freemo::motion::project_2d (frontal view, y down).
// Parts, for colours: freemo54 / body25_hands hands are told by their joint names (LHand..., LThumb1, ...: left
// hand; R...: right hand), everything else is the body. The placeholder head is a circle round the nose of radius
// head_radius x |nose - neck| (a skeleton without Nose and Neck gets none); FreeMo models no face (official code
// copies the ground-truth face, issue #7).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/project.hpp"

namespace freemo::render {

/// Which part a bone belongs to (sets its colour).
enum class Part : int { body = 0, left_hand = 1, right_hand = 2 };

/// One panel: a 2D motion and its caption.
struct Panel {
  std::string label;
  motion::Motion<double> motion;  ///< 2D, (frames, points, 2)
};

/// Sizes and look of a rendering (per-call state lives elsewhere; a Layout made from these is const).
struct LayoutOptions {
  int panel_width = 480;     ///< pixels of one panel
  int panel_height = 540;
  double margin = 0.08;      ///< fraction of the panel left free on each side of the motion's bounding box
  double head_radius = 0.6;  ///< placeholder head radius in units of |nose - neck|
  double line_width = 3.0;   ///< body bone width in pixels (hands: 2/3 of it)

  void validate() const {
    if (panel_width < 16 || panel_height < 16 || panel_width > 8192 || panel_height > 8192)
      throw value_error("render: panel size must be 16 to 8192 pixels, not " + std::to_string(panel_width) + "x" +
                        std::to_string(panel_height));
    if (panel_width % 2 || panel_height % 2)
      throw value_error("render: panel width and height must be even (the video's 4:2:0 chroma needs it)");
    if (!(margin >= 0 && margin < 0.45)) throw value_error("render: margin must be in [0, 0.45)");
    if (!(head_radius >= 0 && head_radius <= 3)) throw value_error("render: head_radius must be in [0, 3]");
    if (!(line_width > 0 && line_width <= 50)) throw value_error("render: line_width must be in (0, 50]");
  }
};

/// pixel = offset + scale * coordinate (same for x and y; y keeps the motion's y-down convention).
struct Mapping {
  double scale = 1, offset_x = 0, offset_y = 0;
  double x(double v) const { return offset_x + scale * v; }
  double y(double v) const { return offset_y + scale * v; }
};

struct Line {
  double x0, y0, x1, y1;
  Part part;
  int panel;
};
struct Circle {
  double x, y, r;
  int panel;
};
/// What one frame shows, in canvas pixels.
struct FrameStrokes {
  std::vector<Line> lines;
  std::vector<Circle> heads;
};

namespace detail {
inline Part part_of(const std::string& joint) {
  auto starts = [&](const char* p) { return joint.rfind(p, 0) == 0; };
  for (const char* f : {"Hand", "Thumb", "Index", "Middle", "Ring", "Pinky"}) {
    if (starts((std::string("L") + f).c_str())) return Part::left_hand;
    if (starts((std::string("R") + f).c_str())) return Part::right_hand;
  }
  return Part::body;
}
}  // namespace detail

/// The panels of a rendering, their shared mapping and their bones; const once made, safe to share between threads.
class Layout {
 public:
  /// Throws value_error / shape_error when the panels are empty, differ in frame rate, frame count or skeleton.
  Layout(std::vector<Panel> panels, const LayoutOptions& options = {}) : options_(options), panels_(std::move(panels)) {
    options_.validate();
    if (panels_.empty()) throw value_error("render: nothing to draw (no panels)");
    for (auto& p : panels_) {
      p.motion.validate();
      if (p.motion.dims() == 3) p.motion = motion::project_2d(p.motion);
    }
    const auto& first = panels_[0].motion;
    if (first.frames() == 0) throw value_error("render: the motion '" + panels_[0].label + "' has no frames");
    for (const auto& p : panels_) {
      if (p.motion.frames() != first.frames())
        throw shape_error("render: panel '" + p.label + "' has " + std::to_string(p.motion.frames()) +
                          " frames, panel '" + panels_[0].label + "' has " + std::to_string(first.frames()));
      if (!motion::same_layout(p.motion.skeleton, first.skeleton))
        throw shape_error("render: panel '" + p.label + "' has another skeleton (" +
                          std::to_string(p.motion.points()) + " points) than panel '" + panels_[0].label + "' (" +
                          std::to_string(first.points()) + " points)");
      if (std::abs(p.motion.fps - first.fps) > 1e-9)
        throw value_error("render: the panels differ in frame rate");
    }
    bones_ = first.skeleton.bones();
    for (const auto& [a, b] : bones_) parts_.push_back(detail::part_of(first.skeleton.joints[b]));
    if (auto n = first.skeleton.find("Nose"), k = first.skeleton.find("Neck"); n && k) {
      nose_ = static_cast<int>(*n);
      neck_ = static_cast<int>(*k);
    }
    fit();
  }

  const LayoutOptions& options() const { return options_; }
  const std::vector<Panel>& panels() const { return panels_; }
  const Mapping& mapping() const { return mapping_; }
  std::size_t frames() const { return panels_[0].motion.frames(); }
  double fps() const { return panels_[0].motion.fps; }
  int width() const { return options_.panel_width * static_cast<int>(panels_.size()); }
  int height() const { return options_.panel_height; }
  const std::vector<std::pair<std::size_t, std::size_t>>& bones() const { return bones_; }
  const std::vector<Part>& parts() const { return parts_; }
  int nose() const { return nose_; }
  int neck() const { return neck_; }

  /// Canvas pixel of point `p` of panel `panel` at frame `f` (panels sit left to right).
  double px(int panel, std::size_t f, std::size_t p) const {
    return panel * options_.panel_width + mapping_.x(panels_[static_cast<std::size_t>(panel)].motion.at(f, p, 0));
  }
  double py(int panel, std::size_t f, std::size_t p) const {
    return mapping_.y(panels_[static_cast<std::size_t>(panel)].motion.at(f, p, 1));
  }
  bool present(int panel, std::size_t f, std::size_t p) const {
    return panels_[static_cast<std::size_t>(panel)].motion.conf(f, p) > 0;
  }

  /// The strokes of frame `f` (bones whose two ends are present; heads where nose and neck are present).
  FrameStrokes strokes(std::size_t f) const {
    if (f >= frames()) throw value_error("render: frame " + std::to_string(f) + " of " + std::to_string(frames()));
    FrameStrokes s;
    for (int k = 0; k < static_cast<int>(panels_.size()); ++k) {
      for (std::size_t b = 0; b < bones_.size(); ++b) {
        const auto [i, j] = bones_[b];
        if (present(k, f, i) && present(k, f, j))
          s.lines.push_back({px(k, f, i), py(k, f, i), px(k, f, j), py(k, f, j), parts_[b], k});
      }
      if (nose_ >= 0 && present(k, f, static_cast<std::size_t>(nose_)) &&
          present(k, f, static_cast<std::size_t>(neck_))) {
        const auto n = static_cast<std::size_t>(nose_), c = static_cast<std::size_t>(neck_);
        const double r = options_.head_radius * std::hypot(px(k, f, n) - px(k, f, c), py(k, f, n) - py(k, f, c));
        if (r > 0) s.heads.push_back({px(k, f, n), py(k, f, n), r, k});
      }
    }
    return s;
  }

 private:
  void fit() {
    double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x, hi_x = -lo_x, hi_y = -lo_x;
    for (const auto& p : panels_) {
      const auto& m = p.motion;
      for (std::size_t f = 0; f < m.frames(); ++f)
        for (std::size_t q = 0; q < m.points(); ++q) {
          if (!(m.conf(f, q) > 0)) continue;
          lo_x = std::min(lo_x, m.at(f, q, 0));
          hi_x = std::max(hi_x, m.at(f, q, 0));
          lo_y = std::min(lo_y, m.at(f, q, 1));
          hi_y = std::max(hi_y, m.at(f, q, 1));
        }
      // The head circle reaches above the nose: include it so it is not cut off.
      if (nose_ >= 0)
        for (std::size_t f = 0; f < m.frames(); ++f) {
          const auto n = static_cast<std::size_t>(nose_), c = static_cast<std::size_t>(neck_);
          if (!(m.conf(f, n) > 0 && m.conf(f, c) > 0)) continue;
          const double r = options_.head_radius * std::hypot(m.at(f, n, 0) - m.at(f, c, 0), m.at(f, n, 1) - m.at(f, c, 1));
          lo_x = std::min(lo_x, m.at(f, n, 0) - r);
          hi_x = std::max(hi_x, m.at(f, n, 0) + r);
          lo_y = std::min(lo_y, m.at(f, n, 1) - r);
          hi_y = std::max(hi_y, m.at(f, n, 1) + r);
        }
    }
    const double W = options_.panel_width, H = options_.panel_height;
    if (!(lo_x <= hi_x)) {  // no point present anywhere: an empty drawing, any mapping will do
      mapping_ = {1.0, W / 2, H / 2};
      return;
    }
    const double w = hi_x - lo_x, h = hi_y - lo_y;
    const double avail_w = W * (1 - 2 * options_.margin), avail_h = H * (1 - 2 * options_.margin);
    double s = std::min(w > 0 ? avail_w / w : std::numeric_limits<double>::infinity(),
                        h > 0 ? avail_h / h : std::numeric_limits<double>::infinity());
    if (!std::isfinite(s)) s = 1.0;  // a single point: unit scale, centred
    mapping_ = {s, W / 2 - s * (lo_x + hi_x) / 2, H / 2 - s * (lo_y + hi_y) / 2};
  }

  LayoutOptions options_;
  std::vector<Panel> panels_;
  Mapping mapping_;
  std::vector<std::pair<std::size_t, std::size_t>> bones_;
  std::vector<Part> parts_;
  int nose_ = -1, neck_ = -1;
};

/// Colours (RGB in [0, 1]) of the parts and of the head, the same in the video and on the web page.
struct Palette {
  double background[3] = {1.0, 1.0, 1.0};
  double part[3][3] = {{0.16, 0.24, 0.45}, {0.85, 0.33, 0.10}, {0.13, 0.55, 0.27}};  // body, left hand, right hand
  double head[3] = {0.45, 0.45, 0.50};
  double text[3] = {0.25, 0.25, 0.25};
};

}  // namespace freemo::render
