// MFCC parameters and the three named configurations the kit reproduces exactly:
//
//   psf_paper()  python_speech_features 0.6.1 `mfcc(x, 16000)` on int16-scale samples: the FreeMo paper model's audio
//                feature (official code, Oct 2021 generate_on_audio.py L176-189).
//   psf_dev()    python_speech_features 0.6.1 `mfcc(x / 32768, 16000, numcep=64, nfilt=64, nfft=2048, winstep=0.04)`:
//                the later dev model's feature (official code src/data_utils/utils.py get_mfcc_psf L82-98).
//   kaldi()      Kaldi's compute-mfcc-feats as torchaudio 0.13 `torchaudio.compliance.kaldi.mfcc` computes it, with
//                dither 0 and energy_floor 0, on int16-scale samples (Kaldi reads WAV samples as int16 values).
//
// Sample scale: every extractor takes samples in [-1, 1] (what audio::read_audio and libsndfile's float reads give)
// and multiplies them by `input_scale` first: 32768 for psf_paper and kaldi (so they see the int16 values exactly,
// as psf's caller and Kaldi do) and 1 for psf_dev (whose caller divides by 32768). Scaling by a power of two is exact,
// so an int16 file read as [-1, 1] floats gives bit-identical features to the int16 computation.
//
// An options value is plain data; validate() (called by every extractor's constructor) rejects inconsistent values
// with freemo::value_error and a message naming the option.
#pragma once

#include <cmath>
#include <cstddef>
#include <sstream>
#include <string>
#include <string_view>

#include "freemo/core/error.hpp"

namespace freemo::audio {

/// Where pre-emphasis y[n] = x[n] - c x[n-1] is applied.
enum class Preemphasis {
  whole_signal,  ///< psf: once over the whole signal, y[0] = x[0]; padding added after it is zero.
  per_frame      ///< Kaldi: inside each frame (after DC removal), y[0] = x[0] - c x[0].
};

/// Analysis window applied after pre-emphasis.
enum class Window {
  rectangular,  ///< psf's default winfunc (ones)
  hann,         ///< 0.5 - 0.5 cos(2 pi n / (L - 1)) (symmetric, torch.hann_window(periodic=False))
  hamming,      ///< 0.54 - 0.46 cos(2 pi n / (L - 1))
  povey         ///< Kaldi's: hann^0.85
};

/// How the triangular mel filters are built.
enum class Filterbank {
  psf,   ///< psf get_filterbanks: mel = 2595 log10(1 + f/700), nfilt+2 points equally spaced in mel, snapped to FFT
         ///< bins floor((nfft + 1) f / sr); triangles linear in the bin index; all nfft/2+1 bins.
  kaldi  ///< Kaldi/torchaudio get_mel_banks: mel = 1127 ln(1 + f/700), triangles linear in mel, over bins
         ///< 0 .. nfft/2 - 1 (the Nyquist bin gets weight 0).
};

/// How many frames a signal of N samples gives (window L, hop H).
enum class Framing {
  pad_last,   ///< psf framesig: 1 + ceil((N - L) / H) frames, the last zero-padded (after pre-emphasis).
  snip_edges  ///< Kaldi snip-edges: 1 + floor((N - L) / H) frames, all complete.
};

/// What replaces C0.
enum class Energy {
  none,            ///< keep the cepstral C0
  power_spectrum,  ///< psf appendEnergy: log of sum_k |X_k|^2 * power_scale over the nfft/2+1 bins
  raw              ///< Kaldi raw_energy: log of sum_n x_n^2 of the frame after DC removal, before pre-emphasis/window
};

/// How the log is protected from zero.
enum class LogFloor {
  replace_zero,  ///< psf: values exactly 0 become `log_floor` (numpy.where(x == 0, eps, x)), then log
  clamp          ///< Kaldi/torchaudio: log(max(x, log_floor))
};

struct MfccOptions {
  std::string name = "custom";        ///< preset name, for messages and --info
  double sample_rate = 16000;         ///< Hz; the samples must already be at this rate (audio::read_audio resamples)
  std::size_t frame_length = 400;     ///< window L in samples
  std::size_t frame_shift = 160;      ///< hop H in samples
  std::size_t fft_size = 512;         ///< FFT size (>= frame_length; the frame is zero-padded to it)
  std::size_t num_filters = 26;       ///< mel filters
  std::size_t num_coefficients = 13;  ///< cepstral coefficients kept (<= num_filters)
  double low_freq = 0;                ///< Hz, lower edge of the first filter
  double high_freq = 0;               ///< Hz, upper edge of the last filter; 0 means Nyquist (sample_rate / 2)
  double preemphasis = 0.97;          ///< coefficient c in [0, 1]; 0 disables it
  Preemphasis preemphasis_mode = Preemphasis::whole_signal;
  bool remove_dc_offset = false;      ///< subtract each frame's mean first (Kaldi)
  Window window = Window::rectangular;
  Filterbank filterbank = Filterbank::psf;
  Framing framing = Framing::pad_last;
  double power_scale = 1.0 / 512;     ///< power spectrum = |X_k|^2 * power_scale (psf: 1 / nfft; Kaldi: 1)
  LogFloor log_floor_mode = LogFloor::replace_zero;
  double log_floor = 2.220446049250313e-16;  ///< numpy float64 eps (psf); Kaldi: float eps 1.1920928955078125e-07
  double cepstral_lifter = 22;        ///< L: coefficient n is scaled by 1 + (L/2) sin(pi n / L); 0 disables it
  Energy energy = Energy::power_spectrum;
  double energy_floor = 0;            ///< Kaldi: log energy >= log(energy_floor) when > 0 (raw energy only)
  double input_scale = 32768;         ///< the [-1, 1] input is multiplied by this first (see the top of this file)

  /// Upper filter edge in Hz (high_freq, or Nyquist when high_freq is 0).
  double effective_high_freq() const { return high_freq > 0 ? high_freq : sample_rate / 2; }
  /// Feature frames per second (sample_rate / frame_shift).
  double frame_rate() const { return sample_rate / static_cast<double>(frame_shift); }

  /// Throws freemo::value_error naming the first inconsistent option.
  void validate() const {
    auto fail = [this](const std::string& why) {
      throw value_error("freemo::audio::MfccOptions (" + name + "): " + why);
    };
    auto num = [](double v) {
      std::ostringstream s;
      s << v;
      return s.str();
    };
    if (!(std::isfinite(sample_rate) && sample_rate > 0)) fail("sample_rate " + num(sample_rate) + " must be > 0");
    if (frame_length < 2) fail("frame_length " + std::to_string(frame_length) + " must be >= 2 samples");
    if (frame_shift < 1) fail("frame_shift must be >= 1 sample");
    if (fft_size < frame_length)
      fail("the window (frame_length " + std::to_string(frame_length) + ") is longer than the FFT (fft_size " +
           std::to_string(fft_size) + ")");
    if (fft_size % 2 != 0) fail("fft_size " + std::to_string(fft_size) + " must be even");
    if (fft_size > (std::size_t{1} << 24)) fail("fft_size " + std::to_string(fft_size) + " is larger than 2^24");
    if (num_filters < 1) fail("num_filters must be >= 1");
    if (num_coefficients < 1) fail("num_coefficients must be >= 1");
    if (num_coefficients > num_filters)
      fail("more coefficients (" + std::to_string(num_coefficients) + ") than filters (" +
           std::to_string(num_filters) + ")");
    const double nyquist = sample_rate / 2;
    if (!(std::isfinite(low_freq) && low_freq >= 0)) fail("low_freq " + num(low_freq) + " must be >= 0");
    if (!(std::isfinite(high_freq) && high_freq >= 0)) fail("high_freq " + num(high_freq) + " must be >= 0");
    if (high_freq > nyquist)
      fail("high_freq " + num(high_freq) + " Hz is above the Nyquist frequency " + num(nyquist) + " Hz");
    if (!(low_freq < effective_high_freq()))
      fail("low_freq " + num(low_freq) + " Hz must be below the upper edge " + num(effective_high_freq()) + " Hz");
    if (!(std::isfinite(preemphasis) && preemphasis >= 0 && preemphasis <= 1))
      fail("preemphasis " + num(preemphasis) + " must be in [0, 1]");
    if (!(std::isfinite(power_scale) && power_scale > 0)) fail("power_scale " + num(power_scale) + " must be > 0");
    if (!(std::isfinite(log_floor) && log_floor > 0)) fail("log_floor " + num(log_floor) + " must be > 0");
    if (!(std::isfinite(cepstral_lifter) && cepstral_lifter >= 0))
      fail("cepstral_lifter " + num(cepstral_lifter) + " must be >= 0");
    if (!(std::isfinite(energy_floor) && energy_floor >= 0))
      fail("energy_floor " + num(energy_floor) + " must be >= 0");
    if (!(std::isfinite(input_scale) && input_scale > 0)) fail("input_scale " + num(input_scale) + " must be > 0");
  }

  /// python_speech_features 0.6.1 `mfcc(x, 16000)` with all defaults, x the int16 sample values (the FreeMo paper
  /// model; official code generate_on_audio.py L176-189): 13 coefficients, 26 filters, nfft 512, 400-sample
  /// rectangular window, hop 160, pre-emphasis 0.97 over the whole signal, lifter 22, C0 = log frame energy, zeros
  /// replaced by float64 eps, 1 + ceil((N - 400) / 160) frames with the last zero-padded. 100 frames per second.
  static MfccOptions psf_paper() {
    MfccOptions o;
    o.name = "psf_paper";
    return o;  // the member defaults are this preset
  }

  /// python_speech_features 0.6.1 `mfcc(x / 32768, 16000, numcep=64, nfilt=64, nfft=2048, winstep=0.04)` (the dev
  /// model, official code src/data_utils/utils.py get_mfcc_psf): 64 coefficients, 64 filters, hop 640 (25 frames
  /// per second, one per motion frame), otherwise as psf_paper; samples in [-1, 1].
  static MfccOptions psf_dev() {
    MfccOptions o;
    o.name = "psf_dev";
    o.frame_shift = 640;
    o.fft_size = 2048;
    o.num_filters = 64;
    o.num_coefficients = 64;
    o.power_scale = 1.0 / 2048;
    o.input_scale = 1;
    return o;
  }

  /// torchaudio 0.13 `torchaudio.compliance.kaldi.mfcc(x, dither=0, energy_floor=0)` (= Kaldi compute-mfcc-feats
  /// defaults with --dither=0) on int16-scale samples: povey window, 23 filters, 13 coefficients, use_energy with
  /// raw_energy, snip_edges, remove_dc_offset, per-frame pre-emphasis 0.97, 25 ms / 10 ms, FFT rounded to a power of
  /// two (512 at 16 kHz), low 20 Hz, high Nyquist, cepstral_lifter 22, log floor float eps.
  static MfccOptions kaldi(double sample_rate = 16000) {
    MfccOptions o;
    o.name = "kaldi";
    o.sample_rate = sample_rate;
    // torchaudio: int(sample_frequency * frame_length_ms * 0.001), likewise the shift.
    o.frame_length = static_cast<std::size_t>(sample_rate * 25.0 * 0.001);
    o.frame_shift = static_cast<std::size_t>(sample_rate * 10.0 * 0.001);
    std::size_t n = 1;
    while (n < o.frame_length) n *= 2;  // _next_power_of_2
    o.fft_size = n;
    o.num_filters = 23;
    o.num_coefficients = 13;
    o.low_freq = 20;
    o.high_freq = 0;
    o.preemphasis = 0.97;
    o.preemphasis_mode = Preemphasis::per_frame;
    o.remove_dc_offset = true;
    o.window = Window::povey;
    o.filterbank = Filterbank::kaldi;
    o.framing = Framing::snip_edges;
    o.power_scale = 1;
    o.log_floor_mode = LogFloor::clamp;
    o.log_floor = 1.1920928955078125e-07;
    o.cepstral_lifter = 22;
    o.energy = Energy::raw;
    o.energy_floor = 0;
    o.input_scale = 32768;
    return o;
  }

  /// The preset of that name: "psf_paper", "psf_dev" or "kaldi" (value_error otherwise).
  static MfccOptions preset(std::string_view preset_name) {
    if (preset_name == "psf_paper") return psf_paper();
    if (preset_name == "psf_dev") return psf_dev();
    if (preset_name == "kaldi") return kaldi();
    throw value_error("freemo::audio::MfccOptions: unknown preset '" + std::string(preset_name) +
                      "' (known: psf_paper, psf_dev, kaldi)");
  }
};

}  // namespace freemo::audio
