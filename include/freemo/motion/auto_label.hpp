// Switch pseudo-labels c_i for training: FreeMo's `auto_label` votes five hand cues on a 2T-frame window
// (M_{i-1}, M_i) and labels it 1 (pose mode, "trans"), 0 (rhythm mode, "zero") or -1 (dropped from training).
//
// Official code: TheTempAccount/Co-Speech-Motion-Generation b721f97, src/data_utils/checker.py `auto_label` and its
// cues finger_distance / finger_angle / finger_offset / finger_position / finger_velocity, thresholds from
// src/data_utils/consts.py `checker_stats`. The window is in localised units (neck-centred, divided by
// the neck-nose distance; NOT z-scored), FreeMo's 54-point layout, frames (2T, 108) interleaved x, y; T = 25 there.
// "his" = the last 10 frames of M_{i-1} (frames 15-24), "fut" = the last 10 of M_i (40-49); L = left-hand points
// 12-32, R = right-hand points 33-53, paired by index k = 0..20.
//   1. distance  d_tk = |L_k - R_k|_2; Δ = |mean_fut d - mean_his d| (means over frames and k); pos Δ > 0.9,
//                neg = !pos.
//   2. angle     a_tk = atan(|R_k - L_k|_y / (|R_k - L_k|_x + 1e-9)), NaN -> 1; per-frame mean over k; Δ of the
//                his/fut means; pos Δ > 0.3, neg Δ < 0.2.
//   3. offset    per frame mean_k |R_k - L_k|_y and mean_k |R_k - L_k|_x; Δy, Δx of the his/fut means;
//                pos Δy > 1.5 or Δx > 1.5; neg Δy < 1 and Δx < 1.
//   4. position  per-frame centroids of L and R (mean of 21 points); his/fut means; Δ of Lx, Ly, Rx, Ry;
//                pos if any > 1.5; neg if all < 1.
//   5. velocity  |p_{t+1} - p_t| of the 42 hand points for t = T .. T+9 (the first 10 transitions of M_i); means of
//                Lx, Ly, Rx, Ry over those (a mean > 1 is an outlier and becomes 0); soft = any mean > 0.08;
//                pos += soft, neg += 1 - soft. (The official "hard label", floor 0.06, is computed but unused:
//                omitted.)
//   label = 1 if positives > positive_threshold, else 0 if negatives > negative_threshold, else -1.
// Comparisons are strict as in the official code, and NaN compares false as in numpy (a non-finite input gives the
// same votes as the official code; it is not rejected). Arithmetic is in double whatever the input scalar.
// Thresholds per speaker (checker_stats): every TED speaker uses the cue thresholds above; (positive, negative)
// thresholds Bill_Gates (3, 2), Dan_Ariely (3, 2), daniel_susskind (2, 2), Keller_Rinaudo (3, -1); any other speaker
// gets the function defaults, which are the same cue thresholds and (3, 2).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::motion {

/// The cue thresholds and vote thresholds (defaults: the official function defaults = the TED speakers' values).
struct AutoLabelOptions {
  double distance = 0.9;                              ///< finger_distance: positive if Δ > this
  double angle = 0.3;                                 ///< finger_angle: positive if Δ > this
  double angle_negative = 0.2;                        ///< finger_angle: negative if Δ < this
  std::array<double, 2> offset{1.5, 1.5};             ///< finger_offset: [y, x] (official thres_list order)
  double offset_negative = 1.0;                       ///< finger_offset: negative if both Δ < this
  std::array<double, 4> position{1.5, 1.5, 1.5, 1.5}; ///< finger_position: [Lx, Ly, Rx, Ry]
  double position_negative = 1.0;                     ///< finger_position: negative if all Δ < this
  std::array<double, 4> velocity{0.08, 0.08, 0.08, 0.08};  ///< finger_velocity: [Lx, Ly, Rx, Ry]
  double velocity_outlier = 1.0;                      ///< a mean velocity above this is set to 0
  double angle_epsilon = 1e-9;                        ///< added to |Δx| in the angle's tangent
  int positive_threshold = 3;                         ///< label 1 if positives > this
  int negative_threshold = 2;                         ///< else label 0 if negatives > this
  std::size_t cue_frames = 10;                        ///< length of "his" and "fut" and number of velocity steps
  std::size_t left_hand = 12;                         ///< first left-hand point (FreeMo layout)
  std::size_t right_hand = 33;                        ///< first right-hand point
  std::size_t hand_points = 21;                       ///< points per hand

  /// Throws value_error for NaN thresholds or a zero/overlapping hand layout.
  void validate() const {
    auto finite = [](double v, const char* what) {
      if (std::isnan(v)) throw value_error(std::string("AutoLabelOptions: ") + what + " is NaN");
    };
    finite(distance, "distance");
    finite(angle, "angle");
    finite(angle_negative, "angle_negative");
    for (double v : offset) finite(v, "offset");
    finite(offset_negative, "offset_negative");
    for (double v : position) finite(v, "position");
    finite(position_negative, "position_negative");
    for (double v : velocity) finite(v, "velocity");
    finite(velocity_outlier, "velocity_outlier");
    finite(angle_epsilon, "angle_epsilon");
    if (cue_frames == 0) throw value_error("AutoLabelOptions: cue_frames must be positive");
    if (hand_points == 0) throw value_error("AutoLabelOptions: hand_points must be positive");
    if (left_hand < right_hand ? left_hand + hand_points > right_hand : right_hand + hand_points > left_hand)
      throw value_error("AutoLabelOptions: the left-hand points " + std::to_string(left_hand) +
                        ".. and the right-hand points " + std::to_string(right_hand) + ".. overlap (" +
                        std::to_string(hand_points) + " points each)");
  }
};

/// The official per-speaker thresholds (consts.py checker_stats) for the four released TED speakers, by their official
/// names ("Bill_Gates", "Dan_Ariely", "daniel_susskind", "Keller_Rinaudo", case-sensitive); any other name gets the
/// defaults (3, 2), as auto_label does for a speaker not in checker_stats.
inline AutoLabelOptions auto_label_options_for(std::string_view speaker) {
  AutoLabelOptions o;
  if (speaker == "daniel_susskind") {
    o.positive_threshold = 2;
    o.negative_threshold = 2;
  } else if (speaker == "Keller_Rinaudo") {
    o.positive_threshold = 3;
    o.negative_threshold = -1;
  }  // Bill_Gates, Dan_Ariely and the default: (3, 2)
  return o;
}

/// True when `speaker` is one of the speakers with an entry in the official table.
inline bool auto_label_known_speaker(std::string_view speaker) {
  return speaker == "Bill_Gates" || speaker == "Dan_Ariely" || speaker == "daniel_susskind" ||
         speaker == "Keller_Rinaudo";
}

/// Every cue's measured value and vote, and the label.
struct AutoLabelResult {
  double distance = 0;                 ///< |Δ mean finger distance|
  double angle = 0;                    ///< |Δ mean finger angle| (radians)
  double offset_y = 0, offset_x = 0;   ///< |Δ mean |R - L|_y|, |Δ mean |R - L|_x|
  std::array<double, 4> position{};    ///< |Δ centroid| Lx, Ly, Rx, Ry
  std::array<double, 4> velocity{};    ///< mean |velocity| Lx, Ly, Rx, Ry (after outlier zeroing)
  std::array<bool, 5> cue_positive{};  ///< distance, angle, offset, position, velocity
  std::array<bool, 5> cue_negative{};
  int positives = 0;
  int negatives = 0;
  int label = -1;  ///< 1, 0 or -1
};

/// Runs the five cues on one window: frames (2T, D) in localised units, T > cue_frames (T = 25 officially; D must
/// hold both hands, 108 for FreeMo). Throws shape_error for another shape, value_error for invalid options.
template <class T>
AutoLabelResult auto_label_detail(const Tensor<T>& window, const AutoLabelOptions& opt = {}) {
  opt.validate();
  if (window.dimension() != 2 || window.shape()[0] % 2 != 0 || window.shape()[1] % 2 != 0)
    throw shape_error("auto_label: window has shape " + shape_string(window.shape()) +
                      ", expected (2T, D): M_{i-1} and M_i, D = 2 * points");
  const std::size_t frames = window.shape()[0], half = frames / 2, d = window.shape()[1], points = d / 2;
  const std::size_t q = opt.cue_frames, hp = opt.hand_points;
  if (half <= q)
    throw shape_error("auto_label: window has " + std::to_string(frames) + " frames; each half needs more than " +
                      std::to_string(q) + " (cue_frames)");
  if (opt.left_hand + hp > points || opt.right_hand + hp > points)
    throw shape_error("auto_label: window has " + std::to_string(points) + " points; the hands need points " +
                      std::to_string(opt.left_hand) + ".." + std::to_string(opt.left_hand + hp - 1) + " and " +
                      std::to_string(opt.right_hand) + ".." + std::to_string(opt.right_hand + hp - 1));
  auto at = [&](std::size_t t, std::size_t p, std::size_t axis) {
    return static_cast<double>(window.data()[t * d + 2 * p + axis]);
  };
  const std::size_t his0 = half - q, fut0 = frames - q;  // 15 and 40 for T = 25
  // Per-frame quantities for the his and fut frames; summed over the q frames of each part.
  double dist[2] = {0, 0}, ang[2] = {0, 0}, offy[2] = {0, 0}, offx[2] = {0, 0};
  double cen[2][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}};
  for (int part = 0; part < 2; ++part)
    for (std::size_t t = (part ? fut0 : his0), e = t + q; t < e; ++t) {
      double fd = 0, fa = 0, fy = 0, fx = 0, c[4] = {0, 0, 0, 0};
      for (std::size_t k = 0; k < hp; ++k) {
        const double lx = at(t, opt.left_hand + k, 0), ly = at(t, opt.left_hand + k, 1);
        const double rx = at(t, opt.right_hand + k, 0), ry = at(t, opt.right_hand + k, 1);
        const double ax = std::abs(rx - lx), ay = std::abs(ry - ly);
        fd += std::sqrt((lx - rx) * (lx - rx) + (ly - ry) * (ly - ry));
        double a = std::atan(ay / (ax + opt.angle_epsilon));
        if (std::isnan(a)) a = 1;
        fa += a;
        fy += ay;
        fx += ax;
        c[0] += lx;
        c[1] += ly;
        c[2] += rx;
        c[3] += ry;
      }
      const double n = static_cast<double>(hp);
      dist[part] += fd;  // distance: one mean over frames x points (the same as the mean of frame means)
      ang[part] += fa / n;
      offy[part] += fy / n;
      offx[part] += fx / n;
      for (int j = 0; j < 4; ++j) cen[part][j] += c[j] / n;
    }
  const double nq = static_cast<double>(q);
  AutoLabelResult r;
  r.distance = std::abs(dist[1] / (nq * static_cast<double>(hp)) - dist[0] / (nq * static_cast<double>(hp)));
  r.angle = std::abs(ang[1] / nq - ang[0] / nq);
  r.offset_y = std::abs(offy[0] / nq - offy[1] / nq);
  r.offset_x = std::abs(offx[0] / nq - offx[1] / nq);
  for (int j = 0; j < 4; ++j) r.position[j] = std::abs(cen[1][j] / nq - cen[0][j] / nq);
  // Velocity: transitions t -> t+1 for t = half .. half+q-1.
  double vel[4] = {0, 0, 0, 0};
  for (std::size_t t = half; t < half + q; ++t)
    for (std::size_t k = 0; k < hp; ++k) {
      vel[0] += std::abs(at(t + 1, opt.left_hand + k, 0) - at(t, opt.left_hand + k, 0));
      vel[1] += std::abs(at(t + 1, opt.left_hand + k, 1) - at(t, opt.left_hand + k, 1));
      vel[2] += std::abs(at(t + 1, opt.right_hand + k, 0) - at(t, opt.right_hand + k, 0));
      vel[3] += std::abs(at(t + 1, opt.right_hand + k, 1) - at(t, opt.right_hand + k, 1));
    }
  for (int j = 0; j < 4; ++j) {
    const double v = vel[j] / (nq * static_cast<double>(hp));
    r.velocity[j] = v > opt.velocity_outlier ? 0.0 : v;
  }

  r.cue_positive[0] = r.distance > opt.distance;
  r.cue_negative[0] = !r.cue_positive[0];
  r.cue_positive[1] = r.angle > opt.angle;
  r.cue_negative[1] = r.angle < opt.angle_negative;
  r.cue_positive[2] = r.offset_y > opt.offset[0] || r.offset_x > opt.offset[1];
  r.cue_negative[2] = r.offset_y < opt.offset_negative && r.offset_x < opt.offset_negative;
  r.cue_positive[3] = false;
  r.cue_negative[3] = true;
  for (int j = 0; j < 4; ++j) {
    r.cue_positive[3] = r.cue_positive[3] || r.position[j] > opt.position[j];
    r.cue_negative[3] = r.cue_negative[3] && r.position[j] < opt.position_negative;
  }
  bool soft = false;
  for (int j = 0; j < 4; ++j) soft = soft || r.velocity[j] > opt.velocity[j];
  r.cue_positive[4] = soft;
  r.cue_negative[4] = !soft;
  for (int c = 0; c < 5; ++c) {
    r.positives += r.cue_positive[c] ? 1 : 0;
    r.negatives += r.cue_negative[c] ? 1 : 0;
  }
  r.label = r.positives > opt.positive_threshold ? 1 : r.negatives > opt.negative_threshold ? 0 : -1;
  return r;
}

/// The label of one window (see auto_label_detail): 1 (pose mode), 0 (rhythm mode) or -1 (not used for training).
template <class T>
int auto_label(const Tensor<T>& window, const AutoLabelOptions& opt = {}) {
  return auto_label_detail(window, opt).label;
}

}  // namespace freemo::motion
