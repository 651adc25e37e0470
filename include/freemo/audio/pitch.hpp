// Fundamental frequency (f0) with a voicing decision: the YIN estimator (de Cheveigné & Kawahara, "YIN, a fundamental
// frequency estimator for speech and music", JASA 111(4), 2002, steps 1-5), on the same centred frame grid as the
// onset envelope and the log energy (audio/onset.hpp, audio/prosody.hpp): frame t is centred on sample t * hop, so
// a signal of N samples has 1 + N / hop frames (100 per second with the defaults at 16 kHz).
//
// Per frame of frame_length samples x_0 .. x_{L-1} (zeros outside the signal), with tau_max = floor(sr / fmin),
// tau_min = max(2, floor(sr / fmax)) and W = L - tau_max:
//   d(tau)  = sum_{j<W} (x_j - x_{j+tau})^2                              (difference function, step 2)
//   d'(tau) = d(tau) * tau / sum_{1<=u<=tau} d(u), d'(0) = 1; 1 when the sum is 0 (cumulative mean norm., step 3)
//   tau*    = the first tau in [tau_min, tau_max] with d'(tau) < threshold, moved on to the bottom of that dip;
//             when there is none, the tau of the global minimum of d' (absolute threshold, step 4)
//   voiced  = d'(tau*) < voicing_threshold; then f0 = sr / tau*, tau* refined by a parabola through d' (step 5);
//             f0 = 0 when unvoiced
//   periodicity = 1 - d'(tau*), clamped to [0, 1].
// Defaults: fmin 60 Hz, fmax 500 Hz (adult speech), frame_length 1024 samples (64 ms, so a 60 Hz period fits
// 3.8 times), threshold 0.1 (the paper's value and librosa.yin's trough_threshold), voicing_threshold 0.3 (the paper
// gives no voicing rule; 0.3 marks about half of the word time of real, reverberant TED speech voiced, where 0.1
// marks under a fifth). Digital silence gives d' = 1: unvoiced; white noise gives d' near 1: unvoiced.
//
// Samples may be on any scale. A PitchTracker is const and may be shared by threads; each call uses its own buffers.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::audio {

struct PitchOptions {
  double sample_rate = 16000;     ///< Hz
  std::size_t hop_length = 160;   ///< samples between frames
  std::size_t frame_length = 1024;  ///< analysis frame in samples; more than 2 * (sample_rate / fmin + 1)
  double fmin = 60;               ///< Hz, lowest f0 searched
  double fmax = 500;              ///< Hz, highest f0 searched
  double threshold = 0.1;         ///< YIN's absolute threshold on d' (picks the dip)
  double voicing_threshold = 0.3;  ///< a frame is voiced when d' at the chosen lag is below this

  double frame_rate() const { return sample_rate / static_cast<double>(hop_length); }
  std::size_t tau_max() const { return static_cast<std::size_t>(std::floor(sample_rate / fmin)); }
  std::size_t tau_min() const {
    return std::max<std::size_t>(2, static_cast<std::size_t>(std::floor(sample_rate / fmax)));
  }

  void validate() const {
    auto fail = [](const std::string& why) { throw value_error("freemo::audio::PitchOptions: " + why); };
    auto num = [](double v) {
      std::ostringstream s;
      s << v;
      return s.str();
    };
    if (!(std::isfinite(sample_rate) && sample_rate > 0)) fail("sample_rate " + num(sample_rate) + " must be > 0");
    if (hop_length < 1) fail("hop_length must be >= 1 sample");
    if (!(std::isfinite(fmin) && fmin > 0)) fail("fmin " + num(fmin) + " Hz must be > 0");
    if (!(std::isfinite(fmax) && fmax > fmin && fmax <= sample_rate / 2))
      fail("fmax " + num(fmax) + " Hz must be above fmin and at most the Nyquist frequency");
    if (!(std::isfinite(threshold) && threshold > 0 && threshold < 1))
      fail("threshold " + num(threshold) + " must be in (0, 1)");
    if (!(std::isfinite(voicing_threshold) && voicing_threshold > 0 && voicing_threshold <= 1))
      fail("voicing_threshold " + num(voicing_threshold) + " must be in (0, 1]");
    if (frame_length > (std::size_t{1} << 20)) fail("frame_length is larger than 2^20");
    if (tau_max() + 1 > frame_length / 2)
      fail("frame_length " + std::to_string(frame_length) + " is too short for fmin " + num(fmin) +
           " Hz: it must be more than 2 * sample_rate / fmin = " + std::to_string(2 * (tau_max() + 1)) + " samples");
    if (tau_min() >= tau_max()) fail("fmin and fmax leave no lag to search");
  }
};

/// f0 track of a signal, one value per frame.
template <class T = float>
struct PitchTrack {
  std::vector<T> f0;           ///< Hz; 0 when unvoiced
  std::vector<T> periodicity;  ///< 1 - d'(tau*), in [0, 1] up to rounding (1 = perfectly periodic)
  std::vector<std::uint8_t> voiced;  ///< 1 when a dip below the threshold was found
  double frame_rate = 0;       ///< frames per second
};

template <class T = float>
class PitchTracker {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "PitchTracker<T>: T must be float or double");

 public:
  using scalar_type = T;

  explicit PitchTracker(PitchOptions o = {}) : opt_((o.validate(), o)) {}

  const PitchOptions& options() const { return opt_; }
  std::size_t num_frames(std::size_t n) const { return 1 + n / opt_.hop_length; }

  PitchTrack<T> track(std::span<const T> x) const {
    const std::size_t nf = num_frames(x.size()), L = opt_.frame_length;
    const std::size_t tmax = opt_.tau_max(), tmin = opt_.tau_min(), W = L - tmax;
    PitchTrack<T> out;
    out.f0.assign(nf, T(0));
    out.periodicity.assign(nf, T(0));
    out.voiced.assign(nf, 0);
    out.frame_rate = opt_.frame_rate();
    std::vector<T> frame(L);
    std::vector<double> d(tmax + 2), dn(tmax + 2);
    const auto n = std::ptrdiff_t(x.size());
    for (std::size_t t = 0; t < nf; ++t) {
      const std::ptrdiff_t start = std::ptrdiff_t(t * opt_.hop_length) - std::ptrdiff_t(L / 2);
      for (std::size_t i = 0; i < L; ++i) {
        const std::ptrdiff_t j = start + std::ptrdiff_t(i);
        frame[i] = (j >= 0 && j < n) ? x[std::size_t(j)] : T(0);
      }
      // Step 2: difference function, tau = 1 .. tmax + 1 (one more lag for the interpolation at tmax).
      for (std::size_t tau = 1; tau <= tmax + 1 && tau + W <= L; ++tau) {
        T acc = 0;
        const T* a = frame.data();
        const T* b = frame.data() + tau;
        for (std::size_t j = 0; j < W; ++j) {
          const T e = a[j] - b[j];
          acc += e * e;
        }
        d[tau] = double(acc);
      }
      const std::size_t last = std::min(tmax + 1, L - W);
      // Step 3: cumulative mean normalised difference.
      dn[0] = 1;
      double cum = 0;
      for (std::size_t tau = 1; tau <= last; ++tau) {
        cum += d[tau];
        dn[tau] = cum > 0 ? d[tau] * double(tau) / cum : 1.0;
      }
      // Step 4: the first dip below the absolute threshold (to the bottom of that dip); else the global minimum.
      std::size_t best = 0, argmin = tmin;
      for (std::size_t tau = tmin; tau <= tmax; ++tau) {
        if (dn[tau] < dn[argmin]) argmin = tau;
        if (best == 0 && dn[tau] < opt_.threshold) {
          best = tau;
          while (best + 1 <= tmax && dn[best + 1] < dn[best]) ++best;
          break;
        }
      }
      if (best == 0) best = argmin;
      out.periodicity[t] = static_cast<T>(std::clamp(1 - dn[best], 0.0, 1.0));
      if (!(dn[best] < opt_.voicing_threshold)) continue;  // unvoiced: f0 stays 0
      // Step 5: parabolic interpolation of d' around best.
      double tau = double(best);
      if (best >= 1 && best + 1 <= last) {
        const double y0 = dn[best - 1], y1 = dn[best], y2 = dn[best + 1];
        const double den = y0 - 2 * y1 + y2;
        if (den > 0) tau += std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5);
      }
      out.voiced[t] = 1;
      out.f0[t] = static_cast<T>(opt_.sample_rate / tau);
    }
    return out;
  }

 private:
  PitchOptions opt_;
};

}  // namespace freemo::audio
