// Two views of motion windows that separate where a window is from how it moves, for asking what a real-versus-
// generated classifier (quality.hpp) tells the windows apart by (`freemo eval --quality-views`):
//
//   mean_pose_windows  every frame of a window replaced by the window's mean pose: its place, no motion
//   motion_windows     each window minus its mean pose: its motion, every window centred on zero
//
// Both take and return (N, frames, dims); mean_pose + motion is the window again.
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

namespace detail {
template <class T, class F>
Tensor<T> per_window(const char* who, const Tensor<T>& windows, F&& write) {
  require_shape(who, "windows", windows, {0, 0, 0});
  const std::size_t n = windows.shape()[0], frames = windows.shape()[1], d = windows.shape()[2];
  if (frames == 0) throw shape_error(std::string(who) + ": windows of 0 frames");
  Tensor<T> out = Tensor<T>::from_shape({n, frames, d});
  std::vector<double> mean(d);
  for (std::size_t i = 0; i < n; ++i) {
    const T* w = windows.data() + i * frames * d;
    std::fill(mean.begin(), mean.end(), 0.0);
    for (std::size_t t = 0; t < frames; ++t)
      for (std::size_t k = 0; k < d; ++k) mean[k] += w[t * d + k];
    for (auto& m : mean) m /= double(frames);
    T* o = out.data() + i * frames * d;
    for (std::size_t t = 0; t < frames; ++t)
      for (std::size_t k = 0; k < d; ++k) o[t * d + k] = static_cast<T>(write(double(w[t * d + k]), mean[k]));
  }
  return out;
}
}  // namespace detail

/// Each window's frames replaced by its mean pose.
template <class T>
Tensor<T> mean_pose_windows(const Tensor<T>& windows) {
  return detail::per_window("freemo::eval::mean_pose_windows", windows, [](double, double m) { return m; });
}

/// Each window minus its mean pose.
template <class T>
Tensor<T> motion_windows(const Tensor<T>& windows) {
  return detail::per_window("freemo::eval::motion_windows", windows, [](double x, double m) { return x - m; });
}

}  // namespace freemo::eval
