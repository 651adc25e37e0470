// Switch pseudo-labels (freemo/motion/auto_label.hpp) on project-made synthetic windows whose hand moves are designed
// to trigger or not trigger each cue: the cue values are checked against hand computations, and every value and label
// against the goldens of the numpy reference (tests/reference/auto_label_reference.py, tests/golden/auto_label/).
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "freemo/io/npy.hpp"
#include "freemo/motion/auto_label.hpp"

#ifndef FREEMO_GOLDEN_DIR
#define FREEMO_GOLDEN_DIR "tests/golden"
#endif

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_auto_label {

using namespace freemo;
using namespace freemo::motion;
namespace fs = std::filesystem;

namespace {
// The window generator of tests/reference/auto_label_reference.py (window_from_params), operation for operation, so
// both produce the same doubles. Parameters: see the script.
const double body[12][2] = {{0.1, -1.0}, {0.0, 0.0},  {-1.5, 0.6},  {-1.7, 2.0}, {-1.2, 2.5},  {1.5, 0.6},
                            {1.7, 2.0},  {1.3, 2.5},  {-0.2, -1.3}, {0.2, -1.3}, {-0.5, -1.2}, {0.5, -1.2}};
double triangle(int n) { return (static_cast<double>(n % 10) - 4.5) / 4.5; }

Tensor<double> window_from_params(const double* q) {
  Tensor<double> w = Tensor<double>::from_shape({50, 108});
  const double s0 = q[8], s1 = q[9];
  for (int t = 0; t < 50; ++t) {
    const double frac = t <= s0 ? 0.0 : (t >= s1 ? 1.0 : (t - s0) / (s1 - s0));
    double* f = w.data() + t * 108;
    for (int j = 0; j < 12; ++j) {
      f[2 * j] = body[j][0];
      f[2 * j + 1] = body[j][1];
    }
    const double lx = q[0] + (q[2] - q[0]) * frac, ly = q[1] + (q[3] - q[1]) * frac;
    const double rx = q[4] + (q[6] - q[4]) * frac, ry = q[5] + (q[7] - q[5]) * frac;
    double jit = 0.0;
    if (q[11] <= t && t < q[12]) jit = (t - static_cast<int>(q[11])) % 2 == 0 ? q[10] : -q[10];
    const double grow = 1.0 + q[13] * frac;
    for (int k = 0; k < 21; ++k) {
      const double ox = (((k * 37) % 11) - 5) * 0.02, oy = (((k * 53) % 13) - 6) * 0.015;
      f[2 * (12 + k)] = lx + ox + jit + q[14] * triangle(t * 7 + k * 3);
      f[2 * (12 + k) + 1] = ly + oy + q[14] * triangle(t * 3 + k * 7 + 1);
      f[2 * (33 + k)] = rx + ox * grow + q[14] * triangle(t * 9 + k * 5 + 2);
      f[2 * (33 + k) + 1] = ry + oy * grow + q[14] * triangle(t * 11 + k + 3);
    }
    if (q[15] >= 0 && static_cast<int>(q[15]) == t) {
      f[2 * 33] = std::numeric_limits<double>::infinity();
      f[2 * 33 + 1] = std::numeric_limits<double>::infinity();
    }
  }
  return w;
}

struct Golden {
  Tensor<double> params, result;
};
const Golden& golden() {
  static const Golden g = [] {
    const fs::path dir = fs::path(FREEMO_GOLDEN_DIR) / "auto_label";
    return Golden{io::load_npy<double>(dir / "params.npy"), io::load_npy<double>(dir / "result.npy")};
  }();
  return g;
}
Tensor<double> fixture(std::size_t i) { return window_from_params(golden().params.data() + i * 16); }

bool close(double a, double g) {
  if (std::isinf(g)) return a == g;
  return std::abs(a - g) <= 1e-12 * (1 + std::abs(g));
}
}  // namespace

TEST_CASE("the goldens are there and the generator makes the script's windows") {
  REQUIRE_MESSAGE(fs::exists(fs::path(FREEMO_GOLDEN_DIR) / "auto_label" / "params.npy"),
                  "missing tests/golden/auto_label (made by /usr/bin/python3 tests/reference/auto_label_reference.py "
                  "fixtures)");
  REQUIRE(golden().params.shape() == std::vector<std::size_t>{15, 16});
  REQUIRE(golden().result.shape() == std::vector<std::size_t>{15, 17});
  // The still window is exactly the body and two rigid hands.
  const Tensor<double> w = fixture(0);
  CHECK(w(7, 2 * 12) == 1.0 + (((0 * 37) % 11) - 5) * 0.02);
  CHECK(w(49, 2 * 1) == 0.0);
}

TEST_CASE("each designed cue, by hand") {
  // Both hands share their finger offsets, so R_k - L_k = (right centre) - (left centre) for every k: each cue's value
  // follows from the centres alone.
  SUBCASE("0: nothing moves: five negative votes -> 0") {
    const auto r = auto_label_detail(fixture(0));
    CHECK(r.distance == 0.0);
    CHECK(r.angle == 0.0);
    CHECK(r.velocity[0] == 0.0);
    CHECK(r.positives == 0);
    CHECK(r.negatives == 5);
    CHECK(r.label == 0);
  }
  SUBCASE("1: hands 0.6 apart each over frames 25-40: distance only") {
    const auto r = auto_label_detail(fixture(1));
    CHECK(r.distance == doctest::Approx(1.2).epsilon(1e-12));  // |R-L| 2 -> 3.2
    CHECK(r.offset_x == doctest::Approx(1.2).epsilon(1e-12));  // neither > 1.5 nor < 1: no vote
    CHECK(r.position[0] == doctest::Approx(0.6).epsilon(1e-12));
    CHECK(r.velocity[0] == doctest::Approx(0.6 / 15).epsilon(1e-12));  // below 0.08
    CHECK(r.cue_positive == std::array<bool, 5>{true, false, false, false, false});
    CHECK(r.cue_negative == std::array<bool, 5>{false, true, false, true, true});
    CHECK(r.label == 0);
  }
  SUBCASE("2: R - L turns from (-1, 0) to (-0.6, 0.8): angle only") {
    const auto r = auto_label_detail(fixture(2));
    CHECK(r.angle == doctest::Approx(std::atan(0.8 / (0.6 + 1e-9))).epsilon(1e-12));
    CHECK(r.distance == doctest::Approx(0.0).epsilon(1e-12));
    CHECK(r.offset_y == doctest::Approx(0.8).epsilon(1e-12));
    CHECK(r.offset_x == doctest::Approx(0.4).epsilon(1e-12));
    CHECK(r.cue_positive == std::array<bool, 5>{false, true, false, false, false});
    CHECK(r.positives == 1);
    CHECK(r.negatives == 4);
    CHECK(r.label == 0);
  }
  SUBCASE("3: the left hand shakes by +-0.1 in frames 25-35: velocity only") {
    const auto r = auto_label_detail(fixture(3));
    CHECK(r.velocity[0] == doctest::Approx(0.2).epsilon(1e-12));
    CHECK(r.velocity[1] == 0.0);
    CHECK(r.distance == 0.0);  // frames 15-24 and 40-49 are still
    CHECK(r.cue_positive == std::array<bool, 5>{false, false, false, false, true});
    CHECK(r.label == 0);
  }
  SUBCASE("4: a shake of +-0.6 (mean |v| 1.2 > 1) is an outlier and counts as no motion") {
    const auto r = auto_label_detail(fixture(4));
    CHECK(r.velocity[0] == 0.0);
    CHECK(r.negatives == 5);
    CHECK(r.label == 0);
  }
  SUBCASE("5: the left hand sweeps (1, 2) -> (3.5, 0.4) in frames 25-35: all five -> 1") {
    const auto r = auto_label_detail(fixture(5));
    CHECK(r.distance == doctest::Approx(std::hypot(4.5, 1.6) - 2.0).epsilon(1e-12));
    CHECK(r.angle == doctest::Approx(std::atan(1.6 / (4.5 + 1e-9))).epsilon(1e-12));
    CHECK(r.offset_x == doctest::Approx(2.5).epsilon(1e-12));
    CHECK(r.velocity[0] == doctest::Approx(0.25).epsilon(1e-12));
    CHECK(r.velocity[1] == doctest::Approx(0.16).epsilon(1e-12));
    CHECK(r.positives == 5);
    CHECK(r.label == 1);
  }
  SUBCASE("6: hands 0.8 apart each: distance and offset vote positive, three cues negative -> 0") {
    const auto r = auto_label_detail(fixture(6));
    CHECK(r.offset_x == doctest::Approx(1.6).epsilon(1e-12));
    CHECK(r.position[0] == doctest::Approx(0.8).epsilon(1e-12));
    CHECK(r.cue_positive == std::array<bool, 5>{true, false, true, false, false});
    CHECK(r.cue_negative == std::array<bool, 5>{false, true, false, true, true});
    CHECK(r.label == 0);
    CHECK(auto_label(fixture(6), auto_label_options_for("daniel_susskind")) == 0);  // 2 positives are not > 2
  }
  SUBCASE("7: three positives (the move is after the velocity frames): -1 by default, 1 for daniel_susskind") {
    const auto r = auto_label_detail(fixture(7));
    CHECK(r.velocity[0] == 0.0);
    CHECK(r.positives == 3);
    CHECK(r.negatives == 2);
    CHECK(r.label == -1);
    CHECK(auto_label(fixture(7), auto_label_options_for("daniel_susskind")) == 1);
    CHECK(auto_label(fixture(7), auto_label_options_for("Bill_Gates")) == -1);
    CHECK(auto_label(fixture(7), auto_label_options_for("Dan_Ariely")) == -1);
    CHECK(auto_label(fixture(7), auto_label_options_for("Keller_Rinaudo")) == 0);
  }
  SUBCASE("8: the same move during the velocity frames: four positives -> 1") {
    const auto r = auto_label_detail(fixture(8));
    CHECK(r.velocity[0] == doctest::Approx(1.6 / 15).epsilon(1e-12));
    CHECK(r.positives == 4);
    CHECK(r.label == 1);
  }
  SUBCASE("9: an infinite point in frame 20 makes one angle NaN, which counts as 1") {
    const auto r = auto_label_detail(fixture(9));
    CHECK(r.angle == doctest::Approx(1.0 / 21.0 / 10.0).epsilon(1e-12));
    CHECK(std::isinf(r.distance));
    CHECK(r.cue_positive == std::array<bool, 5>{true, false, true, true, false});
    CHECK(r.label == -1);
  }
  SUBCASE("13: the left hand drops by 1.8 after the velocity frames: offset, position and angle") {
    const auto r = auto_label_detail(fixture(13));
    CHECK(r.offset_y == doctest::Approx(1.8).epsilon(1e-12));
    CHECK(r.distance == doctest::Approx(std::hypot(2.0, 1.8) - 2.0).epsilon(1e-12));
    CHECK(r.cue_positive == std::array<bool, 5>{false, true, true, true, false});
    CHECK(r.label == -1);
  }
}

TEST_CASE("every value and label agrees with the numpy reference's goldens") {
  const auto& g = golden();
  const AutoLabelOptions opts[3] = {AutoLabelOptions{}, auto_label_options_for("daniel_susskind"),
                                    auto_label_options_for("Keller_Rinaudo")};
  int counts[3] = {0, 0, 0};
  for (std::size_t i = 0; i < g.params.shape()[0]; ++i) {
    CAPTURE(i);
    const Tensor<double> w = fixture(i);
    const auto r = auto_label_detail(w);
    const double* e = g.result.data() + i * 17;
    const double got[14] = {r.distance,    r.angle,       r.offset_y,    r.offset_x,    r.position[0],
                            r.position[1], r.position[2], r.position[3], r.velocity[0], r.velocity[1],
                            r.velocity[2], r.velocity[3], double(r.positives), double(r.negatives)};
    for (int c = 0; c < 14; ++c) {
      CAPTURE(c);
      CHECK(close(got[c], e[c]));
    }
    for (int s = 0; s < 3; ++s) {
      const int label = auto_label(w, opts[s]);
      CHECK(label == static_cast<int>(e[14 + s]));
      if (s == 0) ++counts[label + 1];
    }
    // float input: the same labels (no fixture sits within float rounding of a threshold).
    CHECK(auto_label(Tensor<float>(xt::cast<float>(w))) == static_cast<int>(e[14]));
  }
  MESSAGE("fixture labels (default thresholds): -1: " << counts[0] << ", 0: " << counts[1] << ", 1: " << counts[2]);
  CHECK(counts[0] > 0);
  CHECK(counts[1] > 0);
  CHECK(counts[2] > 0);
}

TEST_CASE("thresholds are options") {
  AutoLabelOptions o;
  o.distance = 1.3;  // fixture 1's distance 1.2 no longer votes
  const auto r = auto_label_detail(fixture(1), o);
  CHECK_FALSE(r.cue_positive[0]);
  CHECK(r.negatives == 4);
  o = {};
  o.velocity = {0.25, 0.08, 0.08, 0.08};  // fixture 3's 0.2 shake is now slow
  CHECK_FALSE(auto_label_detail(fixture(3), o).cue_positive[4]);
  o = {};
  o.velocity_outlier = 2.0;  // fixture 4's shake is no longer an outlier
  CHECK(auto_label_detail(fixture(4), o).velocity[0] == doctest::Approx(1.2));
  o = {};
  o.positive_threshold = 0;  // one positive vote is enough
  CHECK(auto_label(fixture(1), o) == 1);
  CHECK(auto_label_known_speaker("Bill_Gates"));
  CHECK_FALSE(auto_label_known_speaker("bill"));
  const auto def = auto_label_options_for("someone else");
  CHECK(def.positive_threshold == 3);
  CHECK(def.negative_threshold == 2);
  CHECK(def.distance == 0.9);
}

TEST_CASE("bad windows and options are clear errors") {
  CHECK_THROWS_AS(auto_label(Tensor<double>::from_shape({49, 108})), shape_error);
  CHECK_THROWS_AS(auto_label(Tensor<double>::from_shape({50, 106})), shape_error);
  CHECK_THROWS_AS(auto_label(Tensor<double>::from_shape({20, 108})), shape_error);  // halves of 10 <= cue_frames
  CHECK_THROWS_AS(auto_label(Tensor<double>::from_shape({50, 108, 1})), shape_error);
  Tensor<double> w = Tensor<double>::from_shape({60, 108});  // T = 30 works
  w.fill(0.5);
  CHECK(auto_label(w) == 0);
  AutoLabelOptions o;
  o.angle = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(auto_label(fixture(0), o), value_error);
  o = {};
  o.right_hand = 20;
  CHECK_THROWS_AS(auto_label(fixture(0), o), value_error);
  o = {};
  o.cue_frames = 0;
  CHECK_THROWS_AS(auto_label(fixture(0), o), value_error);
}

}  // namespace test_auto_label
