// Diversity metrics of a set of generated motions.
//
//   diversity  FreeMo's (paper §4 "Diversity and Quality"; official TheTempAccount/Co-Speech-Motion-Generation
//              b721f97, src/evaluation/metrics.py `diversity`): the mean over all pairs i < j of the N samples (64 in
//              the paper, generated from the same initial pose) of mean_{t,d} |x_i - x_j|, the L1 distance averaged
//              over frames and dims. N(N-1)/2 pairs (2016 for 64); at least 2 samples.
//   l1div      BEAT / EMAGE's L1div (scripts/BEAT_2022/utils/metric.py `L1div`): for each sample, the mean pose over
//              its frames m; L1div = sum over all frames of sum_d |x_{t,d} - m_d|, divided by the number of frames
//              (summed over dims, averaged over frames: the mean absolute deviation from the mean pose).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

/// FreeMo's pairwise diversity of `samples` (samples, frames, dims); see the top of this file.
template <class T>
double diversity(const Tensor<T>& samples) {
  const char* who = "freemo::eval::diversity";
  require_shape(who, "samples", samples, {0, 0, 0});
  require_finite(who, "samples", samples);
  const std::size_t n = samples.shape()[0], m = samples.shape()[1] * samples.shape()[2];
  if (n < 2) throw shape_error(std::string(who) + ": needs at least 2 samples, got " + std::to_string(n));
  if (m == 0) throw shape_error(std::string(who) + ": the samples are empty");
  const T* x = samples.data();
  double total = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      double s = 0;
      for (std::size_t k = 0; k < m; ++k) s += std::abs(double(x[i * m + k]) - double(x[j * m + k]));
      total += s / double(m);
    }
  return total / (double(n) * double(n - 1) / 2);
}

/// BEAT's L1div of `motion` ((samples, frames, dims) or (frames, dims)); see the top of this file.
template <class T>
double l1div(const Tensor<T>& motion) {
  const char* who = "freemo::eval::l1div";
  const Tensor<T> s = as_samples(who, "motion", motion);
  const std::size_t n = s.shape()[0], f = s.shape()[1], d = s.shape()[2];
  if (n * f == 0) throw shape_error(std::string(who) + ": the motion has no frames");
  double total = 0;
  std::vector<double> mean(d);
  for (std::size_t i = 0; i < n; ++i) {
    const T* x = s.data() + i * f * d;
    std::fill(mean.begin(), mean.end(), 0.0);
    for (std::size_t t = 0; t < f; ++t)
      for (std::size_t k = 0; k < d; ++k) mean[k] += x[t * d + k];
    for (auto& v : mean) v /= double(f);
    for (std::size_t t = 0; t < f; ++t)
      for (std::size_t k = 0; k < d; ++k) total += std::abs(double(x[t * d + k]) - mean[k]);
  }
  return total / double(n * f);
}

}  // namespace freemo::eval
