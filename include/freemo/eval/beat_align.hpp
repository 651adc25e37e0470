// BeatAlign (beat consistency): how well motion beats follow the beats of the speech.
//
//   BA = (1 / |B_a|) sum_{t_a in B_a} exp(-min_{t_m in B_m} (t_a - t_m)^2 / (2 sigma^2))
//
// averaged over audio beats B_a (each speech onset looks for its nearest motion beat; BEAT / CaMN
// scripts/BEAT_2022/utils/metric.py `alignment`, EMAGE `BC`, DiffGesture).
// `direction = motion_to_audio` averages over motion beats instead (the AIST++/Bailando form). Times in seconds.
//
// Motion beats (the kit's definition, after EMAGE's velocity minima): the speed of frame t, 1 <= t <= T-2, is the
// mean over the given points of the central-difference velocity norm ||x_{t+1} - x_{t-1}|| / 2; frame t is a beat
// when its speed is strictly lower than the speed of every frame within `order` frames on both sides (indices
// clipped at the ends, so the first and last speed frames are never beats: scipy.signal.argrelextrema(np.less,
// order, mode='clip')) and at least `min_speed`. A beat of frame t is at t / fps seconds.
// Audio beats: the onsets of freemo/audio/onset.hpp (librosa onset_detect rules), at onset frame / frame rate.
// Only audio beats within the motion's span [0, (T-1) / fps] take part (audio may run longer than motion).
// No audio beat in the span is a value_error (the score is undefined); no motion beat gives 0.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "freemo/audio/onset.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

enum class BeatDirection { audio_to_motion, motion_to_audio };

struct BeatAlignOptions {
  double sigma = 0.1;          ///< seconds (DiffGesture's 0.1 s; EMAGE uses 0.3 s)
  double fps = 25;             ///< motion frames per second
  std::size_t order = 3;       ///< a motion beat is a speed minimum over +-order frames
  double min_speed = 0;        ///< minima slower than this (units per frame) are not beats
  BeatDirection direction = BeatDirection::audio_to_motion;
  void validate() const {
    if (!(std::isfinite(sigma) && sigma > 0)) throw value_error("freemo::eval::BeatAlignOptions: sigma must be > 0 s");
    if (!(std::isfinite(fps) && fps > 0)) throw value_error("freemo::eval::BeatAlignOptions: fps must be > 0");
    if (order < 1) throw value_error("freemo::eval::BeatAlignOptions: order must be >= 1 frame");
    if (!std::isfinite(min_speed)) throw value_error("freemo::eval::BeatAlignOptions: min_speed must be finite");
  }
};

/// Per-frame speed of a (frames, dims) motion of 2-D points: entry t - 1 is the speed of frame t, 1 <= t <= T - 2.
template <class T>
std::vector<double> motion_speed(const Tensor<T>& x) {
  require_sequence("freemo::eval::motion_speed", "motion", x);
  const std::size_t f = x.shape()[0], d = x.shape()[1];
  if (d % 2 || d == 0) throw shape_error("freemo::eval::motion_speed: " + std::to_string(d) + " dims are not 2-D points");
  std::vector<double> s;
  for (std::size_t t = 1; t + 1 < f; ++t) {
    double sum = 0;
    for (std::size_t k = 0; k < d / 2; ++k)
      sum += std::hypot(double(x((t + 1), 2 * k)) - x(t - 1, 2 * k), double(x(t + 1, 2 * k + 1)) - x(t - 1, 2 * k + 1)) / 2;
    s.push_back(sum / double(d / 2));
  }
  return s;
}

/// Motion beat times in seconds of a (frames, dims) motion; see the top of this file.
template <class T>
std::vector<double> motion_beats(const Tensor<T>& x, const BeatAlignOptions& o = {}) {
  o.validate();
  const std::vector<double> s = motion_speed(x);
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(s.size()), k = static_cast<std::ptrdiff_t>(o.order);
  std::vector<double> beats;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    bool minimum = s[i] >= o.min_speed;
    for (std::ptrdiff_t j = 1; minimum && j <= k; ++j)
      minimum = s[i] < s[std::max<std::ptrdiff_t>(i - j, 0)] && s[i] < s[std::min(i + j, n - 1)];
    if (minimum) beats.push_back(double(i + 1) / o.fps);
  }
  return beats;
}

/// Audio beats in seconds: the onsets of `samples` (mono) by freemo::audio::OnsetDetector with `onset` options.
template <class T = float>
std::vector<double> audio_beats(std::span<const T> samples, const audio::OnsetOptions& onset = {}) {
  return audio::OnsetDetector<T>(onset).onset_times(samples);
}

/// BeatAlign of beat times (seconds); `span_end` (seconds) limits the audio beats considered (see the top).
inline double beat_align(std::span<const double> audio, std::span<const double> motion, const BeatAlignOptions& o = {},
                         double span_end = std::numeric_limits<double>::infinity()) {
  o.validate();
  std::vector<double> a;
  for (double t : audio)
    if (t >= 0 && t <= span_end) a.push_back(t);
  if (a.empty())
    throw value_error("freemo::eval::beat_align: no audio beat within the motion's " + std::to_string(span_end) +
                      " s: the score is undefined");
  const auto& from = o.direction == BeatDirection::audio_to_motion ? a : std::vector<double>(motion.begin(), motion.end());
  const auto& to = o.direction == BeatDirection::audio_to_motion ? std::vector<double>(motion.begin(), motion.end()) : a;
  if (from.empty()) return 0.0;
  double sum = 0;
  for (double t : from) {
    double best = std::numeric_limits<double>::infinity();
    for (double u : to) best = std::min(best, (t - u) * (t - u));
    sum += std::isfinite(best) ? std::exp(-best / (2 * o.sigma * o.sigma)) : 0.0;
  }
  return sum / double(from.size());
}

/// BeatAlign of generated motion ((samples, frames, dims) or (frames, dims)) against audio beat times: the mean
/// over samples of beat_align(audio, motion_beats(sample)) over the sample's span.
template <class T>
double beat_align(const Tensor<T>& motion, std::span<const double> audio, const BeatAlignOptions& o = {}) {
  const Tensor<T> s = as_samples("freemo::eval::beat_align", "motion", motion);
  const std::size_t n = s.shape()[0], f = s.shape()[1], d = s.shape()[2];
  if (n == 0 || f < 3) throw shape_error("freemo::eval::beat_align: needs at least 3 frames per sample");
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    Tensor<T> one = Tensor<T>::from_shape({f, d});
    std::copy_n(s.data() + i * f * d, f * d, one.data());
    const auto mb = motion_beats(one, o);
    sum += beat_align(audio, mb, o, double(f - 1) / o.fps);
  }
  return sum / double(n);
}

}  // namespace freemo::eval
