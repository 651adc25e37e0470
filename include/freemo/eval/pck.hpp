// Metrics against the one ground truth: PCK and the mean L1 distance (Speech2Gesture, Ginosar et al. 2019;
// amirbar/speech2gesture common/evaluation.py `compute_pck`).
//
//   PCK   for each frame t of the ground truth, r_t = alpha * max(w_t, h_t), where w_t and h_t are the width and
//         height of the bounding box of the GT frame's points; a predicted point is correct when its Euclidean
//         distance to the GT point is <= r_t. PCK = the fraction of correct points, averaged over points, frames and
//         samples. alpha = 0.2 as the code calls it (its docstring says 0.1).
//   L1    mean over samples, frames and dims of |x - y| (S2G's L1 on keypoints).
//
// Both compare frame by frame, so the prediction must have the ground truth's frames and dims (shape_error
// otherwise). Points are 2-D (x, y interleaved).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

struct PckOptions {
  double alpha = 0.2;  ///< radius as a fraction of the larger side of the GT frame's bounding box
  void validate() const {
    if (!(std::isfinite(alpha) && alpha > 0)) throw value_error("freemo::eval::PckOptions: alpha must be > 0");
  }
};

namespace detail {
template <class T>
Tensor<T> framewise_pred(const char* who, const Tensor<T>& pred, const Tensor<T>& gt) {
  require_sequence(who, "ground truth", gt);
  Tensor<T> p = as_samples(who, "prediction", pred, gt.shape()[1]);
  if (p.shape()[1] != gt.shape()[0])
    throw shape_error(std::string(who) + ": the prediction has " + std::to_string(p.shape()[1]) +
                      " frames, the ground truth " + std::to_string(gt.shape()[0]) + " (they are compared frame by frame)");
  if (p.shape()[0] == 0 || gt.shape()[0] == 0) throw shape_error(std::string(who) + ": no frames to compare");
  return p;
}
}  // namespace detail

/// PCK of `pred` against `gt` (2-D points); see the top of this file.
template <class T>
double pck(const Tensor<T>& pred, const Tensor<T>& gt, const PckOptions& o = {}) {
  const char* who = "freemo::eval::pck";
  o.validate();
  const Tensor<T> p = detail::framewise_pred(who, pred, gt);
  const std::size_t n = p.shape()[0], f = gt.shape()[0], d = gt.shape()[1];
  if (d % 2 || d == 0) throw shape_error(std::string(who) + ": " + std::to_string(d) + " dims are not 2-D points");
  const std::size_t j = d / 2;
  std::size_t correct = 0;
  for (std::size_t t = 0; t < f; ++t) {
    const T* g = gt.data() + t * d;
    double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
    for (std::size_t k = 0; k < j; ++k) {
      x0 = std::min(x0, double(g[2 * k])), x1 = std::max(x1, double(g[2 * k]));
      y0 = std::min(y0, double(g[2 * k + 1])), y1 = std::max(y1, double(g[2 * k + 1]));
    }
    const double r = o.alpha * std::max(x1 - x0, y1 - y0);
    for (std::size_t s = 0; s < n; ++s) {
      const T* x = p.data() + (s * f + t) * d;
      for (std::size_t k = 0; k < j; ++k)
        if (std::hypot(double(x[2 * k]) - g[2 * k], double(x[2 * k + 1]) - g[2 * k + 1]) <= r) ++correct;
    }
  }
  return double(correct) / double(n * f * j);
}

/// Mean absolute difference between `pred` and `gt`, frame by frame.
template <class T>
double l1_distance(const Tensor<T>& pred, const Tensor<T>& gt) {
  const Tensor<T> p = detail::framewise_pred("freemo::eval::l1_distance", pred, gt);
  const std::size_t m = gt.size();
  double sum = 0;
  for (std::size_t s = 0; s < p.shape()[0]; ++s)
    for (std::size_t k = 0; k < m; ++k) sum += std::abs(double(p.data()[s * m + k]) - double(gt.data()[k]));
  return sum / double(p.size());
}

}  // namespace freemo::eval
