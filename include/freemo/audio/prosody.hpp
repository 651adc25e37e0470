// Prosody features of a mono speech signal on one frame grid: per-frame log energy, the spectral-flux onset
// strength and the onsets picked from it (audio/onset.hpp, after librosa.onset), and f0 with voicing (audio/pitch.hpp,
// YIN). These are the rhythm and intonation cues that co-speech gesture models condition on besides MFCCs (FreeMo
// paper §3.3 drives the rhythm branch from the audio; the official code uses MFCCs only, so none of this is needed to
// reproduce it: it is for analysis, conditioning of your own models, and checks such as gesture-beat alignment).
//
// Frame grid: frame t is centred on sample t * hop_length (time t * hop / sample_rate); a signal of N samples has
// 1 + N / hop frames. Defaults: 16 kHz, hop 160 = 10 ms, so 100 frames per second (4 per 25 fps motion frame).
//
// Log energy: e[t] = ln(max(sum x_n^2, energy_floor)) over the energy_window samples centred on frame t (rectangular,
// zeros outside the signal); default window 400 samples (25 ms, the MFCC window), floor 1e-10. The value depends on
// the sample scale: for samples in [-1, 1] a full-scale sine gives about ln(200) = 5.3 with the default window, and
// digital silence gives ln(1e-10) = -23.03.
//
// A ProsodyExtractor is const and may be shared by threads; each call uses its own buffers.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/audio/onset.hpp"
#include "freemo/audio/pitch.hpp"
#include "freemo/core/error.hpp"

namespace freemo::audio {

struct ProsodyOptions {
  double sample_rate = 16000;       ///< Hz (also used for onset and pitch)
  std::size_t hop_length = 160;     ///< samples between frames (also used for onset and pitch)
  std::size_t energy_window = 400;  ///< samples summed for the log energy
  double energy_floor = 1e-10;      ///< lower bound of the sum of squares before the log
  OnsetOptions onset{};             ///< sample_rate and hop_length are overridden by the two above
  PitchOptions pitch{};             ///< sample_rate and hop_length are overridden by the two above

  double frame_rate() const { return sample_rate / static_cast<double>(hop_length); }

  /// The onset and pitch options with this grid's sample rate and hop.
  OnsetOptions onset_options() const {
    OnsetOptions o = onset;
    o.sample_rate = sample_rate;
    o.hop_length = hop_length;
    return o;
  }
  PitchOptions pitch_options() const {
    PitchOptions o = pitch;
    o.sample_rate = sample_rate;
    o.hop_length = hop_length;
    return o;
  }

  void validate() const {
    auto fail = [](const std::string& why) { throw value_error("freemo::audio::ProsodyOptions: " + why); };
    if (!(std::isfinite(sample_rate) && sample_rate > 0)) fail("sample_rate must be > 0");
    if (hop_length < 1) fail("hop_length must be >= 1 sample");
    if (energy_window < 1) fail("energy_window must be >= 1 sample");
    if (!(std::isfinite(energy_floor) && energy_floor > 0)) fail("energy_floor must be > 0");
    onset_options().validate();
    pitch_options().validate();
  }
};

template <class T = float>
struct Prosody {
  std::vector<T> log_energy;              ///< per frame
  std::vector<T> onset_strength;          ///< per frame (audio/onset.hpp)
  std::vector<std::size_t> onset_frames;  ///< ascending frame indices
  std::vector<double> onset_times;        ///< seconds, onset_frames / frame_rate
  PitchTrack<T> pitch;                    ///< f0, periodicity, voiced per frame
  double frame_rate = 0;                  ///< frames per second
  std::size_t num_frames() const { return log_energy.size(); }
};

template <class T = float>
class ProsodyExtractor {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>,
                "ProsodyExtractor<T>: T must be float or double");

 public:
  using scalar_type = T;

  explicit ProsodyExtractor(ProsodyOptions o = {})
      : opt_((o.validate(), o)), onset_(o.onset_options()), pitch_(o.pitch_options()) {}

  const ProsodyOptions& options() const { return opt_; }
  const OnsetDetector<T>& onset_detector() const { return onset_; }
  const PitchTracker<T>& pitch_tracker() const { return pitch_; }
  std::size_t num_frames(std::size_t n) const { return 1 + n / opt_.hop_length; }

  /// ln(max(sum of squares over the centred window, energy_floor)) per frame.
  std::vector<T> log_energy(std::span<const T> x) const {
    const std::size_t nf = num_frames(x.size());
    std::vector<double> prefix(x.size() + 1, 0.0);  // running sum of squares, in double
    for (std::size_t i = 0; i < x.size(); ++i) prefix[i + 1] = prefix[i] + double(x[i]) * double(x[i]);
    std::vector<T> e(nf);
    const auto n = std::ptrdiff_t(x.size());
    for (std::size_t t = 0; t < nf; ++t) {
      const std::ptrdiff_t a = std::ptrdiff_t(t * opt_.hop_length) - std::ptrdiff_t(opt_.energy_window / 2);
      const std::ptrdiff_t b = a + std::ptrdiff_t(opt_.energy_window);
      const std::size_t lo = std::size_t(std::clamp<std::ptrdiff_t>(a, 0, n));
      const std::size_t hi = std::size_t(std::clamp<std::ptrdiff_t>(b, 0, n));
      const double s = std::max(prefix[hi] - prefix[lo], 0.0);  // rounding could make it slightly negative
      e[t] = static_cast<T>(std::log(std::max(s, opt_.energy_floor)));
    }
    return e;
  }

  /// Everything at once, on one frame grid.
  Prosody<T> compute(std::span<const T> x) const {
    Prosody<T> p;
    p.frame_rate = opt_.frame_rate();
    p.log_energy = log_energy(x);
    p.onset_strength = onset_.strength(x);
    p.onset_frames = onset_.pick(p.onset_strength);
    for (std::size_t f : p.onset_frames) p.onset_times.push_back(double(f) / p.frame_rate);
    p.pitch = pitch_.track(x);
    return p;
  }

 private:
  ProsodyOptions opt_;
  OnsetDetector<T> onset_;
  PitchTracker<T> pitch_;
};

}  // namespace freemo::audio
