// LVD, landmark velocity difference: FreeMo's syncing metric (paper §4 "Syncing"; official code
// TheTempAccount/Co-Speech-Motion-Generation b721f97, src/evaluation/metrics.py `LVD` / `Batch_LVD`).
//
//   L      = min(frames of the prediction, frames of the ground truth)
//   keep frames [begin, L - end_trim)            (defaults 25 and 10: the 1 s seed and the last 10 frames)
//   v_t    = |x_{t+1} - x_t| per coordinate      (absolute per-axis speed, not a vector norm; `signed_velocity`
//                                                 selects x_{t+1} - x_t instead, as EMAGE's LVDFace)
//   LVD    = mean over samples x kept velocities x dims of |v_pred - v_gt|
//
// The official code compares each of the 64 samples with the one ground truth and averages; so does this. It takes
// the shorter length when the two differ (the official L = min rule); a kept range with fewer than two frames (L <
// begin + end_trim + 2) is an error, as are different widths and non-finite values. Pass the 98 arm-and-hand dims
// (eval::select_points with eval::arm_hand_points()) to reproduce the official number; any width works.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

struct LvdOptions {
  std::size_t begin = 25;        ///< first kept frame (the official 1 s seed at 25 fps is dropped)
  std::size_t end_trim = 10;     ///< frames dropped at the end
  bool signed_velocity = false;  ///< false: |x_{t+1} - x_t| (official); true: x_{t+1} - x_t
};

/// The shortest sequence an LVD accepts under `o`: begin + end_trim + 2 frames (37 by default).
inline std::size_t lvd_min_frames(const LvdOptions& o) { return o.begin + o.end_trim + 2; }

/// LVD of `pred` ((samples, frames, dims) or (frames, dims)) against `gt` ((frames, dims)); see the top of this file.
template <class T>
double lvd(const Tensor<T>& pred, const Tensor<T>& gt, const LvdOptions& o = {}) {
  const char* who = "freemo::eval::lvd";
  require_sequence(who, "ground truth", gt);
  const Tensor<T> p = as_samples(who, "prediction", pred, gt.shape()[1]);
  const std::size_t n = p.shape()[0], d = gt.shape()[1];
  const std::size_t len = std::min(p.shape()[1], gt.shape()[0]);
  if (len < lvd_min_frames(o))
    throw shape_error(std::string(who) + ": " + std::to_string(len) + " frames (the shorter of prediction " +
                      std::to_string(p.shape()[1]) + " and ground truth " + std::to_string(gt.shape()[0]) +
                      ") leave fewer than 2 frames in the kept range [" + std::to_string(o.begin) + ", L - " +
                      std::to_string(o.end_trim) + "); at least " + std::to_string(lvd_min_frames(o)) +
                      " frames are needed");
  if (n == 0) throw shape_error(std::string(who) + ": the prediction has no samples");
  const std::size_t end = len - o.end_trim, pf = p.shape()[1];
  auto vel = [&](double a, double b) { return o.signed_velocity ? b - a : std::abs(b - a); };
  double sum = 0;
  for (std::size_t s = 0; s < n; ++s) {
    const T* x = p.data() + s * pf * d;
    for (std::size_t t = o.begin; t + 1 < end; ++t)
      for (std::size_t k = 0; k < d; ++k) {
        const double vp = vel(x[t * d + k], x[(t + 1) * d + k]);
        const double vg = vel(gt.data()[t * d + k], gt.data()[(t + 1) * d + k]);
        sum += std::abs(vp - vg);
      }
  }
  return sum / (double(n) * double(end - o.begin - 1) * double(d));
}

}  // namespace freemo::eval
