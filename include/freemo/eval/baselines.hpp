// Model-free baselines of FreeMo's evaluation (paper §4 "Syncing", Tables 1-2, after MT-VAE [30]'s "last-step
// motion" and "sequence motion"), as motion sequences so that every metric applies to them.
//
//   last_step_velocity  the first `seed` frames are the ground truth's (the model's seed; 25 = 1 s); after them the
//                       motion moves on at the seed's last velocity v = y_{seed-1} - y_{seed-2}:
//                       x_t = y_{seed-1} + (t - seed + 1) v.       ("uses the initial velocity of the ground truth")
//   mean_velocity       the same with v = the average velocity of the whole ground-truth sequence,
//                       mean_t (y_{t+1} - y_t) = (y_{T-1} - y_0) / (T - 1) (signed, per coordinate: the kit's
//                       reading of "the average velocity of the ground-truth motion sequence"). With
//                       `absolute = true`, v = mean_t |y_{t+1} - y_t| instead, which under LVD's absolute per-axis
//                       speeds is the mean speed (the motion then drifts in the + direction of every axis).
//   random_real_window  a real motion that ignores the speech: frames taken from randomly chosen windows of the
//                       training split, one draw per sample from a seeded freemo::Rng. A window at least as long as
//                       the sequence gives a random crop; shorter windows are concatenated, each new one shifted so
//                       that it starts where the previous one ended (no jump at the seams: the velocity across a
//                       seam is the new window's first velocity).
// The deterministic-regression baseline needs a trained model and is not here.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

namespace detail {
template <class T>
Tensor<T> constant_velocity(const Tensor<T>& gt, std::size_t seed, const std::vector<double>& v) {
  const std::size_t f = gt.shape()[0], d = gt.shape()[1];
  Tensor<T> x = gt;
  for (std::size_t t = seed; t < f; ++t)
    for (std::size_t k = 0; k < d; ++k)
      x(t, k) = static_cast<T>(double(gt(seed - 1, k)) + double(t - seed + 1) * v[k]);
  return x;
}
template <class T>
void require_seeded(const char* who, const Tensor<T>& gt, std::size_t seed) {
  require_sequence(who, "ground truth", gt);
  if (seed < 2 || seed > gt.shape()[0])
    throw value_error(std::string(who) + ": the seed of " + std::to_string(seed) + " frames must be >= 2 and at most " +
                      "the ground truth's " + std::to_string(gt.shape()[0]) + " frames");
}
}  // namespace detail

/// The Last-step Velocity baseline for ground truth `gt` (frames, dims); see the top of this file.
template <class T>
Tensor<T> last_step_velocity(const Tensor<T>& gt, std::size_t seed = 25) {
  detail::require_seeded("freemo::eval::last_step_velocity", gt, seed);
  std::vector<double> v(gt.shape()[1]);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = double(gt(seed - 1, k)) - double(gt(seed - 2, k));
  return detail::constant_velocity(gt, seed, v);
}

/// The Mean Velocity baseline for ground truth `gt` (frames, dims); see the top of this file.
template <class T>
Tensor<T> mean_velocity(const Tensor<T>& gt, std::size_t seed = 25, bool absolute = false) {
  detail::require_seeded("freemo::eval::mean_velocity", gt, seed);
  const std::size_t f = gt.shape()[0];
  std::vector<double> v(gt.shape()[1], 0.0);
  for (std::size_t t = 0; t + 1 < f; ++t)
    for (std::size_t k = 0; k < v.size(); ++k) {
      const double dv = double(gt(t + 1, k)) - double(gt(t, k));
      v[k] += absolute ? std::abs(dv) : dv;
    }
  for (auto& e : v) e /= double(f - 1);
  return detail::constant_velocity(gt, seed, v);
}

/// `samples` sequences of `frames` frames made of random training windows `train` (windows, length, dims); see the
/// top of this file. Returns (samples, frames, dims).
template <class T>
Tensor<T> random_real_window(const Tensor<T>& train, std::size_t frames, std::size_t samples, Rng& rng) {
  const char* who = "freemo::eval::random_real_window";
  require_shape(who, "training windows", train, {0, 0, 0});
  require_finite(who, "training windows", train);
  const std::size_t n = train.shape()[0], w = train.shape()[1], d = train.shape()[2];
  if (n == 0 || w < 2) throw shape_error(std::string(who) + ": needs at least one training window of >= 2 frames");
  if (frames == 0 || samples == 0) throw value_error(std::string(who) + ": frames and samples must be >= 1");
  auto pick = [&](std::size_t k) { return std::min<std::size_t>(k - 1, static_cast<std::size_t>(rng.uniform01() * double(k))); };
  Tensor<T> out = Tensor<T>::from_shape({samples, frames, d});
  for (std::size_t s = 0; s < samples; ++s) {
    T* o = out.data() + s * frames * d;
    if (w >= frames) {
      const std::size_t i = pick(n), start = pick(w - frames + 1);
      std::copy_n(train.data() + (i * w + start) * d, frames * d, o);
      continue;
    }
    std::size_t t = 0;
    while (t < frames) {
      const T* src = train.data() + pick(n) * w * d;
      if (t == 0) {
        const std::size_t m = std::min(w, frames);
        std::copy_n(src, m * d, o);
        t = m;
        continue;
      }
      // continue from frame t-1: frame j of the window (j >= 1) lands at t-1+j, shifted by o[t-1] - src[0]
      for (std::size_t j = 1; j < w && t < frames; ++j, ++t)
        for (std::size_t k = 0; k < d; ++k)
          o[t * d + k] = static_cast<T>(double(o[(t - 1) * d + k]) + double(src[j * d + k]) - double(src[(j - 1) * d + k]));
    }
  }
  return out;
}

}  // namespace freemo::eval
