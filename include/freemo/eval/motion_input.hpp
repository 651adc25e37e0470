// Motion as the metrics take it: checks and reshapes shared by every metric of freemo/eval.
//
// A metric takes generated motion as (samples, frames, dims) or (frames, dims) (one sample) and ground truth as
// (frames, dims); dims are interleaved coordinates x0, y0, x1, y1, ... (FreeMo's 54 points: 108 dims). Every value
// must be finite. The functions here turn the two accepted ranks into one, select a subset of points, and cut
// sequences into fixed-length windows; none of them does I/O, so a caller (freemo metrics, a trainer's validation
// loop) passes tensors it already holds.
//
// The arm-and-hand point set is the one of the official LVD (TheTempAccount/Co-Speech-Motion-Generation b721f97,
// src/evaluation/metrics.py `hand_points`: BODY_25 points 1-7 and the 42 hand points, after `cvt25` puts the
// prediction into the GT's BODY_25+hands layout). In FreeMo's 54-point layout (freemo/motion/skeleton.hpp) those
// are neck 1, shoulders/elbows/wrists 2-7 and the hands 12-53: 49 points, 98 dims.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::eval {

/// FreeMo-54 indices of the official LVD's 49 arm and hand points (see the top of this file).
inline std::vector<std::size_t> arm_hand_points() {
  std::vector<std::size_t> p;
  for (std::size_t i = motion::freemo54_index::neck; i <= motion::freemo54_index::l_wrist; ++i) p.push_back(i);
  for (std::size_t i = motion::freemo54_index::left_hand; i < motion::freemo54_index::count; ++i) p.push_back(i);
  return p;
}

/// All points 0 .. n-1.
inline std::vector<std::size_t> all_points(std::size_t n) {
  std::vector<std::size_t> p(n);
  for (std::size_t i = 0; i < n; ++i) p[i] = i;
  return p;
}

/// Throws value_error naming `who`/`what` and the first bad element unless every value of `x` is finite.
template <class T>
void require_finite(std::string_view who, std::string_view what, const Tensor<T>& x) {
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(static_cast<double>(x.data()[i])))
      throw value_error(std::string(who) + ": " + std::string(what) + " holds a non-finite value (" +
                        std::to_string(static_cast<double>(x.data()[i])) + ") at flat index " + std::to_string(i));
}

/// Generated motion as (samples, frames, dims): a (frames, dims) tensor becomes one sample. Checks rank, finiteness
/// and (when dims != 0) the width.
template <class T>
Tensor<T> as_samples(std::string_view who, std::string_view what, const Tensor<T>& x, std::size_t dims = 0) {
  if (x.dimension() != 2 && x.dimension() != 3)
    throw shape_error(std::string(who) + ": " + std::string(what) + " has shape " + shape_string(x.shape()) +
                      ", expected (samples, frames, dims) or (frames, dims)");
  if (dims) require_last_dim(who, what, x, dims);
  require_finite(who, what, x);
  if (x.dimension() == 3) return x;
  Tensor<T> y = x;
  y.reshape({std::size_t{1}, x.shape()[0], x.shape()[1]});
  return y;
}

/// Ground truth as (frames, dims), checked like as_samples.
template <class T>
void require_sequence(std::string_view who, std::string_view what, const Tensor<T>& x, std::size_t dims = 0) {
  require_shape(who, what, x, {0, dims});
  require_finite(who, what, x);
}

/// The coordinates of `points` (2-D points: dims 2p, 2p+1) of a (..., dims) tensor, in the order given.
template <class T>
Tensor<T> select_points(const Tensor<T>& x, std::span<const std::size_t> points, std::size_t point_dim = 2) {
  if (x.dimension() == 0) throw shape_error("freemo::eval::select_points: a scalar has no points");
  const std::size_t d = x.shape().back();
  for (auto p : points)
    if ((p + 1) * point_dim > d)
      throw shape_error("freemo::eval::select_points: point " + std::to_string(p) + " is outside a motion of " +
                        std::to_string(d) + " dims (" + std::to_string(d / point_dim) + " points)");
  Shape shape = shape_of(x);
  shape.back() = points.size() * point_dim;
  Tensor<T> y = Tensor<T>::from_shape(shape);
  const std::size_t rows = d ? x.size() / d : 0, w = shape.back();
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t j = 0; j < points.size(); ++j)
      for (std::size_t c = 0; c < point_dim; ++c) y.data()[r * w + j * point_dim + c] = x.data()[r * d + points[j] * point_dim + c];
  return y;
}

/// The points (2-D: dims 2p, 2p+1) whose coordinates are NaN in every row of a (..., dims) tensor: points a file marks
/// missing throughout, as `freemo generate` writes the points a model never saw in training (model/generate.hpp) and
/// the .npy writer writes missing points (motion/npy_motion.hpp). Ascending; empty for an empty tensor.
template <class T>
std::vector<std::size_t> missing_points(const Tensor<T>& x, std::size_t point_dim = 2) {
  std::vector<std::size_t> out;
  if (x.dimension() == 0 || x.size() == 0 || point_dim == 0) return out;
  const std::size_t d = x.shape().back(), rows = x.size() / d;
  for (std::size_t p = 0; p < d / point_dim; ++p) {
    bool all = true;
    for (std::size_t r = 0; r < rows && all; ++r)
      for (std::size_t c = 0; c < point_dim && all; ++c)
        all = std::isnan(static_cast<double>(x.data()[r * d + p * point_dim + c]));
    if (all) out.push_back(p);
  }
  return out;
}

/// Sets the coordinates of `points` to 0 in every row of a (..., dims) tensor: a point missing on either side of a
/// comparison is compared as the same constant on both, so it adds nothing to any metric.
template <class T>
void clear_points(Tensor<T>& x, std::span<const std::size_t> points, std::size_t point_dim = 2) {
  if (x.dimension() == 0 || x.size() == 0) return;
  const std::size_t d = x.shape().back(), rows = x.size() / d;
  for (auto p : points) {
    if ((p + 1) * point_dim > d)
      throw shape_error("freemo::eval::clear_points: point " + std::to_string(p) + " is outside a motion of " +
                        std::to_string(d) + " dims");
    for (std::size_t r = 0; r < rows; ++r)
      for (std::size_t c = 0; c < point_dim; ++c) x.data()[r * d + p * point_dim + c] = T(0);
  }
}

/// Windows of `length` frames every `stride` frames of each sample of a (samples, frames, dims) tensor (or of a
/// (frames, dims) sequence), as (windows, length, dims); a tail shorter than `length` is dropped.
template <class T>
Tensor<T> cut_windows(const Tensor<T>& x, std::size_t length, std::size_t stride) {
  if (length == 0 || stride == 0) throw value_error("freemo::eval::cut_windows: length and stride must be >= 1");
  const Tensor<T> s = as_samples("freemo::eval::cut_windows", "motion", x);
  const std::size_t n = s.shape()[0], frames = s.shape()[1], d = s.shape()[2];
  const std::size_t per = frames >= length ? (frames - length) / stride + 1 : 0;
  Tensor<T> w = Tensor<T>::from_shape({n * per, length, d});
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < per; ++k)
      std::copy_n(s.data() + (i * frames + k * stride) * d, length * d, w.data() + ((i * per + k) * length) * d);
  return w;
}

}  // namespace freemo::eval
