// Spectral-flux onset strength and onset picking, after librosa 0.10 `librosa.onset.onset_strength` and
// `librosa.onset.onset_detect` / `librosa.util.peak_pick` (same rules; see the differences listed below).
//
// Frames are centred: frame t covers samples [t*hop - n_fft/2, t*hop + n_fft/2) of the signal, zeros outside it
// (librosa center=True, pad_mode="constant"), so a signal of N samples has 1 + N / hop frames and frame t is at time
// t * hop / sample_rate. With the defaults (16 kHz, hop 160) that is 100 frames per second.
//
// Onset strength (librosa onset_strength with lag 1, max_size 1, aggregate mean):
//   S[t,k]  = |FFT(w * frame t)|^2 over bins k = 0 .. n_fft/2, w the periodic Hann window of n_fft samples
//   D[t,k]  = 10 log10(max(S[t,k], 1e-10)), floored at max_{t,k} D - top_db (librosa power_to_db, top_db 80)
//   o[t]    = mean_k max(0, D[t,k] - D[t-1,k]) for t >= 1, o[0] = 0
//   then the envelope is delayed by n_fft / (2 hop) frames (integer division; zeros enter at the front) to undo the
//   window's look-ahead, as librosa does, so an onset at sample s peaks near frame s / hop.
// Differences from librosa: linear-frequency FFT bins instead of a 128-band mel spectrogram, and the defaults are
// set for 16 kHz speech (n_fft 512 = 32 ms, hop 160 = 10 ms) instead of 22.05 kHz music (2048 / 512).
//
// Peak picking (librosa onset_detect(normalize=True) -> peak_pick), on the envelope scaled to [0, 1] (x = (o - min) /
// (max - min); an all-constant envelope has no onsets). Frame n is an onset when
//   x[n] > 0  and  x[n] == max(x[n - pre_max : n + post_max])
//             and  x[n] >= mean(x[n - pre_avg : n + post_avg]) + delta      (windows clipped at the ends)
//             and  n > previous onset + wait.
// The window sizes are given in seconds and turned into frames as librosa does: pre_max = floor(pre_max_s * fps),
// post_max = floor(post_max_s * fps) + 1, pre_avg = floor(pre_avg_s * fps), post_avg = floor(post_avg_s * fps) + 1,
// wait = floor(wait_s * fps), fps = sample_rate / hop. librosa's defaults: 0.03, 0.0, 0.10, 0.10, 0.03 s, delta 0.07;
// at 100 frames per second: pre_max 3, post_max 1, pre_avg 10, post_avg 11, wait 3 frames.
//
// Samples may be on any scale (the dB floor is relative to the loudest bin). An OnsetDetector is const and may be
// shared by threads; each call uses its own buffers.
#pragma once

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/audio/fft.hpp"
#include "freemo/core/error.hpp"

namespace freemo::audio {

struct OnsetOptions {
  double sample_rate = 16000;  ///< Hz
  std::size_t hop_length = 160;  ///< samples between frames (10 ms at 16 kHz: 100 frames per second)
  std::size_t n_fft = 512;       ///< FFT and Hann window length in samples (32 ms at 16 kHz)
  double top_db = 80;            ///< dB below the loudest bin where the log spectrum is floored
  double pre_max = 0.03;         ///< seconds before a peak within which it must be the maximum
  double post_max = 0.0;         ///< seconds after (plus one frame, as librosa)
  double pre_avg = 0.10;         ///< seconds before, for the local mean
  double post_avg = 0.10;        ///< seconds after (plus one frame), for the local mean
  double delta = 0.07;           ///< how far above the local mean a peak must be (envelope scaled to [0, 1])
  double wait = 0.03;            ///< seconds after an onset in which no other is reported

  double frame_rate() const { return sample_rate / static_cast<double>(hop_length); }

  void validate() const {
    auto fail = [](const std::string& why) { throw value_error("freemo::audio::OnsetOptions: " + why); };
    auto num = [](double v) {
      std::ostringstream s;
      s << v;
      return s.str();
    };
    if (!(std::isfinite(sample_rate) && sample_rate > 0)) fail("sample_rate " + num(sample_rate) + " must be > 0");
    if (hop_length < 1) fail("hop_length must be >= 1 sample");
    if (n_fft < 2 || n_fft % 2 != 0 || n_fft > (std::size_t{1} << 24))
      fail("n_fft " + std::to_string(n_fft) + " must be even and in [2, 2^24]");
    if (!(std::isfinite(top_db) && top_db > 0)) fail("top_db " + num(top_db) + " must be > 0");
    for (auto [v, n] : {std::pair{pre_max, "pre_max"}, std::pair{post_max, "post_max"}, std::pair{pre_avg, "pre_avg"},
                        std::pair{post_avg, "post_avg"}, std::pair{wait, "wait"}})
      if (!(std::isfinite(v) && v >= 0 && v < 1e6)) fail(std::string(n) + " " + num(v) + " s must be in [0, 1e6)");
    if (!std::isfinite(delta)) fail("delta must be finite");
  }
};

/// Onset strength envelope and onsets of a mono signal (see the top of this file).
template <class T = float>
class OnsetDetector {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "OnsetDetector<T>: T must be float or double");

 public:
  using scalar_type = T;

  explicit OnsetDetector(OnsetOptions o = {}) : opt_((o.validate(), o)), fft_(o.n_fft), window_(o.n_fft) {
    const double pi = 3.14159265358979323846;
    for (std::size_t i = 0; i < opt_.n_fft; ++i)  // periodic Hann (scipy get_window('hann', n, fftbins=True))
      window_[i] = static_cast<T>(0.5 - 0.5 * std::cos(2 * pi * double(i) / double(opt_.n_fft)));
  }

  const OnsetOptions& options() const { return opt_; }

  /// Frames of a signal of n samples: 1 + n / hop.
  std::size_t num_frames(std::size_t n) const { return 1 + n / opt_.hop_length; }

  /// The onset strength envelope o[t], one value per frame.
  std::vector<T> strength(std::span<const T> x) const {
    const std::size_t nf = num_frames(x.size()), bins = opt_.n_fft / 2 + 1;
    AlignedBuffer<T> frame(opt_.n_fft);
    AlignedBuffer<std::complex<T>> spec(bins);
    std::vector<T> db(bins), prev(bins);
    // Pass 1: the loudest bin (for the top_db floor). Pass 2: the flux. Two FFT passes keep memory O(n_fft).
    const double amin = 1e-10;
    double max_power = 0;
    for (std::size_t t = 0; t < nf; ++t) {
      power_spectrum(x, t, frame, spec);
      for (std::size_t k = 0; k < bins; ++k) max_power = std::max(max_power, double(std::norm(spec[k])));
    }
    const double floor_db = 10 * std::log10(std::max(max_power, amin)) - opt_.top_db;
    const std::size_t shift = opt_.n_fft / (2 * opt_.hop_length);
    std::vector<T> o(nf, T(0));
    for (std::size_t t = 0; t < nf; ++t) {
      power_spectrum(x, t, frame, spec);
      for (std::size_t k = 0; k < bins; ++k)
        db[k] = static_cast<T>(std::max(10 * std::log10(std::max(double(std::norm(spec[k])), amin)), floor_db));
      if (t > 0 && t + shift < nf) {
        double sum = 0;
        for (std::size_t k = 0; k < bins; ++k) sum += std::max(T(0), db[k] - prev[k]);
        o[t + shift] = static_cast<T>(sum / double(bins));
      }
      std::swap(db, prev);
    }
    return o;
  }

  /// Onset frames picked from an envelope (see the top of this file), ascending.
  std::vector<std::size_t> pick(std::span<const T> envelope) const {
    const std::size_t n = envelope.size();
    std::vector<std::size_t> peaks;
    if (n == 0) return peaks;
    const auto [lo_it, hi_it] = std::minmax_element(envelope.begin(), envelope.end());
    const double lo = *lo_it, range = double(*hi_it) - lo;
    if (!(range > 0)) return peaks;
    std::vector<double> x(n), prefix(n + 1, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      x[i] = (double(envelope[i]) - lo) / range;
      prefix[i + 1] = prefix[i] + x[i];
    }
    const double fps = opt_.frame_rate();
    const auto frames = [fps](double s) { return static_cast<std::size_t>(std::floor(s * fps)); };
    const std::size_t pre_max = frames(opt_.pre_max), post_max = frames(opt_.post_max) + 1;
    const std::size_t pre_avg = frames(opt_.pre_avg), post_avg = frames(opt_.post_avg) + 1;
    const std::size_t wait = frames(opt_.wait);
    bool have_last = false;
    std::size_t last = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!(x[i] > 0)) continue;
      const std::size_t m0 = i >= pre_max ? i - pre_max : 0, m1 = std::min(n, i + post_max);
      if (*std::max_element(x.begin() + std::ptrdiff_t(m0), x.begin() + std::ptrdiff_t(m1)) != x[i]) continue;
      const std::size_t a0 = i >= pre_avg ? i - pre_avg : 0, a1 = std::min(n, i + post_avg);
      const double mean = (prefix[a1] - prefix[a0]) / double(a1 - a0);
      if (x[i] < mean + opt_.delta) continue;
      if (have_last && i <= last + wait) continue;
      peaks.push_back(i);
      last = i;
      have_last = true;
    }
    return peaks;
  }

  /// Onset frames of a signal: pick(strength(x)).
  std::vector<std::size_t> onset_frames(std::span<const T> x) const {
    const std::vector<T> o = strength(x);
    return pick(o);
  }

  /// Onset times in seconds (frame * hop / sample_rate).
  std::vector<double> onset_times(std::span<const T> x) const {
    std::vector<double> t;
    for (std::size_t f : onset_frames(x)) t.push_back(double(f) / opt_.frame_rate());
    return t;
  }

 private:
  /// Windowed frame t (centred, zero outside the signal) transformed into spec.
  void power_spectrum(std::span<const T> x, std::size_t t, AlignedBuffer<T>& frame,
                      AlignedBuffer<std::complex<T>>& spec) const {
    const std::ptrdiff_t start = std::ptrdiff_t(t * opt_.hop_length) - std::ptrdiff_t(opt_.n_fft / 2);
    const auto n = std::ptrdiff_t(x.size());
    for (std::size_t i = 0; i < opt_.n_fft; ++i) {
      const std::ptrdiff_t j = start + std::ptrdiff_t(i);
      frame[i] = (j >= 0 && j < n) ? x[std::size_t(j)] * window_[i] : T(0);
    }
    fft_.forward(frame.data(), spec.data());
  }

  OnsetOptions opt_;
  RealFft<T> fft_;
  std::vector<T> window_;
};

}  // namespace freemo::audio
