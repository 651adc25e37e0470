// The renderer's geometry and pixels, without external programs: the fit-to-frame mapping (hand-computed cases),
// sample lists and panel pairing, base64 (RFC 4648 test vectors), and a pixel test of one Cairo frame (every bone
// is drawn at its joints' pixels; far from every bone and head the frame is background).
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "freemo/motion/skeleton.hpp"
#include "freemo/render/cairo_frame.hpp"
#include "freemo/render/html_page.hpp"
#include "freemo/render/panels.hpp"
#include "freemo/render/scene.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_render {

using namespace freemo;
using namespace freemo::render;

namespace {

motion::Skeleton two_points() {
  motion::Skeleton s;
  s.name = "pair";
  s.joints = {"A", "B"};
  s.parents = {-1, 0};
  return s;
}

motion::Motion<double> pair_motion(std::vector<double> xy_per_frame) {  // frames of (ax, ay, bx, by)
  const std::size_t F = xy_per_frame.size() / 4;
  auto m = motion::Motion<double>::zeros(two_points(), F);
  for (std::size_t k = 0; k < xy_per_frame.size(); ++k) m.positions.data()[k] = xy_per_frame[k];
  return m;
}

/// A still FreeMo 54-point pose in localised units (neck (0,0), y down), hands fanned below the wrists.
motion::Motion<double> pose54(std::size_t frames = 3) {
  auto m = motion::Motion<double>::zeros(motion::freemo54(), frames);
  const double body[12][2] = {{0.05, -1.0}, {0, 0},      {-1.6, 0.7},  {-1.9, 2.0}, {-1.5, 3.1}, {1.6, 0.7},
                              {1.9, 2.0},   {1.5, 3.1},  {-0.2, -1.2}, {0.3, -1.2}, {-0.55, -1.05}, {0.65, -1.05}};
  for (std::size_t f = 0; f < frames; ++f) {
    for (std::size_t p = 0; p < 12; ++p) {
      m.at(f, p, 0) = body[p][0] + 0.1 * static_cast<double>(f);
      m.at(f, p, 1) = body[p][1];
    }
    for (int side = 0; side < 2; ++side) {
      const std::size_t base = side == 0 ? 12 : 33;
      const double wx = side == 0 ? 1.5 : -1.5, wy = 3.1;
      m.at(f, base, 0) = wx + 0.1 * static_cast<double>(f);
      m.at(f, base, 1) = wy;
      for (int finger = 0; finger < 5; ++finger)
        for (int k = 1; k <= 4; ++k) {
          const double a = 1.5708 + (finger - 2) * 0.3, r = 0.15 * k;
          m.at(f, base + 1 + 4 * finger + (k - 1), 0) = wx + 0.1 * static_cast<double>(f) + r * std::cos(a);
          m.at(f, base + 1 + 4 * finger + (k - 1), 1) = wy + r * std::sin(a);
        }
    }
  }
  return m;
}

double segment_distance(double px, double py, const Line& l) {
  const double dx = l.x1 - l.x0, dy = l.y1 - l.y0, len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((px - l.x0) * dx + (py - l.y0) * dy) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(px - (l.x0 + t * dx), py - (l.y0 + t * dy));
}

int colour_distance(const FrameImage& im, int x, int y, const double (&c)[3]) {
  return std::abs(im.red(x, y) - static_cast<int>(std::lround(c[0] * 255))) +
         std::abs(im.green(x, y) - static_cast<int>(std::lround(c[1] * 255))) +
         std::abs(im.blue(x, y) - static_cast<int>(std::lround(c[2] * 255)));
}

}  // namespace

TEST_CASE("fit-to-frame mapping: the bounding box of all frames fills the panel minus the margin, centred") {
  // Frame 0: A (0,0), B (2,1); frame 1: A (0,0), B (1,0.5). Box x [0,2], y [0,1]. Panel 100x100, margin 0.1:
  // 80x80 free, scale = min(80/2, 80/1) = 40; offset_x = 50 - 40*1 = 10, offset_y = 50 - 40*0.5 = 30.
  LayoutOptions o;
  o.panel_width = 100;
  o.panel_height = 100;
  o.margin = 0.1;
  const Layout one({{"a", pair_motion({0, 0, 2, 1, 0, 0, 1, 0.5})}}, o);
  CHECK(one.mapping().scale == doctest::Approx(40));
  CHECK(one.mapping().offset_x == doctest::Approx(10));
  CHECK(one.mapping().offset_y == doctest::Approx(30));
  CHECK(one.width() == 100);
  CHECK(one.px(0, 0, 1) == doctest::Approx(90));  // B at x=2 -> 10 + 80
  CHECK(one.py(0, 0, 1) == doctest::Approx(70));  // y=1 -> 30 + 40
  CHECK(one.nose() == -1);                        // no Nose/Neck: no head

  // A second panel reaching x=4: the box is [0,4] x [0,1] for both, scale = min(80/4, 80/1) = 20,
  // offset_x = 50 - 20*2 = 10, offset_y = 50 - 20*0.5 = 40. Panel 1 sits 100 px to the right.
  const Layout two({{"a", pair_motion({0, 0, 2, 1, 0, 0, 1, 0.5})}, {"b", pair_motion({0, 0, 4, 1, 0, 0, 4, 1})}}, o);
  CHECK(two.mapping().scale == doctest::Approx(20));
  CHECK(two.mapping().offset_x == doctest::Approx(10));
  CHECK(two.mapping().offset_y == doctest::Approx(40));
  CHECK(two.width() == 200);
  CHECK(two.px(1, 0, 1) == doctest::Approx(100 + 10 + 80));

  // A missing point (confidence 0) takes no part in the box and draws no bone.
  auto m = pair_motion({0, 0, 2, 1, 0, 0, 50, 50});
  m.conf(1, 1) = 0;
  const Layout miss({{"a", m}}, o);
  CHECK(miss.mapping().scale == doctest::Approx(40));
  CHECK(miss.strokes(0).lines.size() == 1);
  CHECK(miss.strokes(1).lines.empty());
}

TEST_CASE("the head circle is part of the box; 3D motions are projected (x, -y)") {
  LayoutOptions o;
  o.panel_width = 200;
  o.panel_height = 200;
  o.margin = 0;
  o.head_radius = 0.5;
  motion::Skeleton s;
  s.name = "head";
  s.joints = {"Neck", "Nose"};
  s.parents = {-1, 0};
  auto m = motion::Motion<double>::zeros(s, 1);
  m.at(0, 1, 1) = -1.0;  // nose 1 above the neck: head radius 0.5 round (0,-1); box x [-0.5,0.5], y [-1.5,0]
  const Layout l({{"h", m}}, o);
  CHECK(l.mapping().scale == doctest::Approx(200 / 1.5));
  const auto st = l.strokes(0);
  REQUIRE(st.heads.size() == 1);
  CHECK(st.heads[0].r == doctest::Approx(0.5 * 200 / 1.5));
  CHECK(st.heads[0].y - st.heads[0].r == doctest::Approx(0).epsilon(1e-9));  // touches the top edge

  motion::Skeleton s3 = two_points();
  s3.dims = 3;
  auto m3 = motion::Motion<double>::zeros(s3, 1);
  m3.at(0, 1, 0) = 2;
  m3.at(0, 1, 1) = 1;   // up 1 -> image y -1
  m3.at(0, 1, 2) = 9;   // depth: dropped
  const Layout l3({{"3d", m3}}, o);
  CHECK(l3.panels()[0].motion.dims() == 2);
  CHECK(l3.panels()[0].motion.at(0, 1, 1) == doctest::Approx(-1));
  CHECK(l3.mapping().scale == doctest::Approx(100));  // box 2 x 1 in 200 x 200
}

TEST_CASE("bad layouts are clear errors") {
  const auto a = pair_motion({0, 0, 1, 1, 0, 0, 1, 1});
  const auto b = pair_motion({0, 0, 1, 1});
  CHECK_THROWS_AS(Layout({{"a", a}, {"b", b}}), shape_error);
  CHECK_THROWS_AS(Layout({{"a", a}, {"p", pose54(2)}}), shape_error);
  CHECK_THROWS_AS(Layout({}), value_error);
  LayoutOptions odd;
  odd.panel_width = 101;
  CHECK_THROWS_AS(Layout({{"a", a}}, odd), value_error);
  CHECK_THROWS_AS(Layout({{"a", a}}).strokes(2), value_error);
}

TEST_CASE("sample lists and pairing with --compare") {
  CHECK(parse_sample_list("", 3) == std::vector<std::size_t>{0, 1, 2});
  CHECK(parse_sample_list("2,0", 3) == std::vector<std::size_t>{2, 0});
  CHECK(parse_sample_list("1-3,5", 6) == std::vector<std::size_t>{1, 2, 3, 5});
  CHECK_THROWS_WITH_AS(parse_sample_list("0,3", 3),
                       "--samples '0,3': sample 3 does not exist (the file has 3 samples, 0 to 2)", value_error);
  CHECK_THROWS_AS(parse_sample_list("1,1", 3), value_error);
  CHECK_THROWS_AS(parse_sample_list("a", 3), value_error);
  CHECK_THROWS_AS(parse_sample_list("1,", 3), value_error);
  CHECK_THROWS_AS(parse_sample_list("2-1", 3), value_error);
  CHECK_THROWS_AS(parse_sample_list("-1", 3), value_error);

  motion::MotionSet<float> main(3, motion::Motion<float>::zeros(motion::freemo54(), 4));
  motion::MotionSet<float> truth(1, motion::Motion<float>::zeros(motion::freemo54(), 4));
  main[2].at(0, 0, 0) = 7.f;
  const Selection s = select_panels(main, {2, 0}, truth, "sample", "truth");
  REQUIRE(s.panels.size() == 4);
  CHECK(s.panels[0].label == "sample 2");
  CHECK(s.panels[0].motion.at(0, 0, 0) == 7.0);
  CHECK(s.panels[1].label == "truth");
  REQUIRE(s.views.size() == 3);  // "all side by side", then one per sample
  CHECK(s.views[0].panels == std::vector<int>{0, 1, 2, 3});
  CHECK(s.views[1].label == "sample 2 + truth");
  CHECK(s.views[2].panels == std::vector<int>{2, 3});
  motion::MotionSet<float> wrong(1, motion::Motion<float>::zeros(motion::freemo54(), 5));
  CHECK_THROWS_AS(select_panels(main, {0}, wrong), shape_error);
  motion::MotionSet<float> two(2, motion::Motion<float>::zeros(motion::freemo54(), 4));
  CHECK_THROWS_AS(select_panels(main, {0}, two), shape_error);
}

TEST_CASE("base64 matches the RFC 4648 test vectors") {
  CHECK(base64("") == "");
  CHECK(base64("f") == "Zg==");
  CHECK(base64("fo") == "Zm8=");
  CHECK(base64("foo") == "Zm9v");
  CHECK(base64("foob") == "Zm9vYg==");
  CHECK(base64("fooba") == "Zm9vYmE=");
  CHECK(base64("foobar") == "Zm9vYmFy");
  CHECK(base64(std::string("\xff\x00\x80", 3)) == "/wCA");
}

TEST_CASE("pixel test: each bone is drawn at its joints, the rest of the frame is background") {
  LayoutOptions o;
  o.panel_width = 240;
  o.panel_height = 270;
  auto m = pose54(3);
  m.conf(1, motion::freemo54_index::l_elbow) = 0;  // frame 1: left elbow missing, its two bones vanish
  const Layout layout({{"a", m}, {"b", pose54(3)}}, o);
  FrameOptions fo;
  fo.captions = false;
  const FrameRenderer r(layout, fo);
  const Palette pal;
  for (std::size_t f : {std::size_t(0), std::size_t(1)}) {
    FrameImage im;
    r.draw(f, im);
    REQUIRE(im.width == 480);
    REQUIRE(im.height == 270);
    const FrameStrokes st = layout.strokes(f);
    CHECK(st.lines.size() == 2 * 51 - (f == 1 ? 2 : 0));
    CHECK(st.heads.size() == 2);
    // The midpoint of every long enough bone has its part's colour (the centre of an antialiased 2-3 px line is
    // fully covered; 30 = sum of |dR|+|dG|+|dB| tolerance for where a bone crosses another).
    int checked = 0;
    for (const auto& l : st.lines) {
      if (std::hypot(l.x1 - l.x0, l.y1 - l.y0) < 6) continue;
      const int x = static_cast<int>(std::floor((l.x0 + l.x1) / 2)), y = static_cast<int>(std::floor((l.y0 + l.y1) / 2));
      bool near_other = false;  // skip midpoints where a bone of another part passes within 3 px
      for (const auto& o2 : st.lines)
        if (o2.part != l.part && segment_distance(x + 0.5, y + 0.5, o2) < 3) near_other = true;
      if (near_other) continue;
      int best = 1000;  // the line's centre may fall between pixel centres: take the best of the 3x3 block
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) best = std::min(best, colour_distance(im, x + dx, y + dy, pal.part[static_cast<int>(l.part)]));
      CHECK_MESSAGE(best <= 30, "frame " << f << " bone at (" << x << ", " << y << ")");
      ++checked;
    }
    CHECK(checked >= 60);
    // The missing elbow's bones are not drawn: the middle of where they would be is background.
    if (f == 1) {
      const double ex = layout.px(0, 1, motion::freemo54_index::l_elbow), ey = layout.py(0, 1, motion::freemo54_index::l_elbow);
      const double sx = layout.px(0, 1, motion::freemo54_index::l_shoulder), sy = layout.py(0, 1, motion::freemo54_index::l_shoulder);
      const int x = static_cast<int>((ex + sx) / 2), y = static_cast<int>((ey + sy) / 2);
      CHECK(colour_distance(im, x, y, pal.background) == 0);
    }
    // Every pixel farther than line width + 2 px from every bone and head outline (and off the time bar) is
    // exactly the background; the pixels within 1 px of a body bone are not.
    long far = 0, far_bad = 0, near = 0, near_bad = 0;
    for (int y = 0; y < im.height - 4; y += 2)
      for (int x = 0; x < im.width; x += 2) {
        if (x == 240 || x == 241) continue;  // the panel separator
        double d = 1e9, db = 1e9;
        for (const auto& l : st.lines) {
          const double dl = segment_distance(x + 0.5, y + 0.5, l);
          d = std::min(d, dl);
          if (l.part == Part::body) db = std::min(db, dl);
        }
        for (const auto& h : st.heads) d = std::min(d, std::abs(std::hypot(x + 0.5 - h.x, y + 0.5 - h.y) - h.r));
        bool inside_head = false;
        for (const auto& h : st.heads) inside_head |= std::hypot(x + 0.5 - h.x, y + 0.5 - h.y) < h.r;
        if (d > o.line_width + 2 && !inside_head) {
          ++far;
          far_bad += colour_distance(im, x, y, pal.background) != 0;
        }
        if (db < 0.5) {
          ++near;
          near_bad += colour_distance(im, x, y, pal.background) < 60;
        }
      }
    CHECK(far > 20000);
    CHECK(far_bad == 0);
    CHECK(near > 100);
    CHECK(near_bad == 0);
  }
}

}  // namespace test_render
