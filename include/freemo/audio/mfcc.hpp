// MFCC extraction, exact to python_speech_features 0.6.1 `mfcc` and to torchaudio's Kaldi-compliant
// `torchaudio.compliance.kaldi.mfcc` (the configurations are in mfcc_options.hpp), and fast.
//
//   Mfcc<T, C>   T: output scalar (float default); C: compute precision (double default, float for speed).
//
// Per frame (psf: python_speech_features/base.py mfcc + fbank, sigproc.py preemphasis/framesig/powspec;
// Kaldi: torchaudio/compliance/kaldi.py _get_window, fbank, mfcc):
//   samples * input_scale -> [DC removal, raw energy (Kaldi)] -> pre-emphasis (whole signal or per frame)
//   -> window -> zero-pad to fft_size -> real FFT -> power |X_k|^2 * power_scale [-> psf energy = sum_k power]
//   -> triangular mel filters -> log with floor -> DCT-II (orthonormal, first num_coefficients rows)
//   -> lifter 1 + (L/2) sin(pi n / L) -> C0 := log energy.
//
// Speed: the FFT plan is cached process-wide (fft.hpp; FFTW_ESTIMATE by default: as fast as FFTW_MEASURE for these
// sizes on the machines measured, with no planning time and the same plan, hence the same bits, in every run); each mel filter is stored as its non-zero bin range with its
// weights; the DCT and the lifter are one precomputed (num_coefficients x num_filters) matrix; a Workspace holds every
// per-call buffer, so compute(samples, out, workspace) allocates nothing.
//
// Accuracy: with C = double the psf presets reproduce python_speech_features (float64 numpy) to about 1e-11 on real
// speech (measured 1.3e-12 / 4.9e-12 on the real clips); log(0) never happens (the floors), so silent frames give
// log(eps) exactly as psf does. With C = float, log-energies of filters far below the frame's peak inherit float FFT
// rounding: measured up to 1.2e-4 (psf presets, real clips) and 4e-4 (kaldi, fixtures), so use C = double (the
// default) where 1e-4 parity matters.
//
// Threads: a Mfcc is immutable after construction; call it from several threads, each with its own Workspace (the
// overloads without one make a local Workspace).
//
// Input shorter than one frame (frame_length samples): value_error (psf itself would zero-pad it to one frame; the
// kit refuses instead, since such a frame carries mostly padding).
#pragma once

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <numbers>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "freemo/audio/fft.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::audio {

template <class T = float, class C = double>
class Mfcc {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "Mfcc<T, C>: T must be float or double");
  static_assert(std::is_same_v<C, float> || std::is_same_v<C, double>, "Mfcc<T, C>: C must be float or double");

 public:
  using scalar_type = T;
  using compute_type = C;

  /// Per-call buffers (one per thread). Make one with make_workspace().
  struct Workspace {
    AlignedBuffer<C> frame;
    AlignedBuffer<std::complex<C>> spectrum;
    std::vector<C> power;
    std::vector<C> logmel;
  };

  /// Validates the options (value_error) and precomputes window, filterbank, DCT and the FFT plan.
  explicit Mfcc(MfccOptions options, FftRigor rigor = FftRigor::estimate)
      : opt_((options.validate(), std::move(options))), fft_(opt_.fft_size, rigor) {
    build_window();
    if (opt_.filterbank == Filterbank::psf)
      build_psf_filterbank();
    else
      build_kaldi_filterbank();
    build_dct();
  }

  const MfccOptions& options() const { return opt_; }
  std::size_t num_coefficients() const { return opt_.num_coefficients; }
  std::size_t frame_length() const { return opt_.frame_length; }
  std::size_t frame_shift() const { return opt_.frame_shift; }

  /// Frames a signal of n samples gives; 0 when n is shorter than one frame (compute then throws).
  std::size_t num_frames(std::size_t n) const {
    const std::size_t L = opt_.frame_length, H = opt_.frame_shift;
    if (n < L) return 0;
    if (opt_.framing == Framing::pad_last) return 1 + (n - L + H - 1) / H;  // 1 + ceil((n - L) / H)
    return 1 + (n - L) / H;
  }

  Workspace make_workspace() const {
    Workspace ws;
    ws.frame = AlignedBuffer<C>(opt_.fft_size);
    ws.spectrum = AlignedBuffer<std::complex<C>>(fft_.bins());
    ws.power.assign(fft_.bins(), C(0));
    ws.logmel.assign(opt_.num_filters, C(0));
    return ws;
  }

  /// Features of the whole signal (samples in [-1, 1], see mfcc_options.hpp), shape (frames, num_coefficients).
  template <class S>
  Tensor<T> compute(std::span<const S> samples) const {
    check_length(samples.size());
    Tensor<T> out = Tensor<T>::from_shape({num_frames(samples.size()), opt_.num_coefficients});
    Workspace ws = make_workspace();
    compute(samples, std::span<T>(out.data(), out.size()), ws);
    return out;
  }
  template <class S>
  Tensor<T> compute(const std::vector<S>& samples) const {
    return compute(std::span<const S>(samples));
  }

  /// Same, into out (row-major frames x num_coefficients, exactly num_frames(samples.size()) rows), no allocation.
  template <class S>
  void compute(std::span<const S> samples, std::span<T> out, Workspace& ws) const {
    static_assert(std::is_floating_point_v<S>, "Mfcc::compute: samples must be float or double in [-1, 1]");
    check_length(samples.size());
    const std::size_t n = samples.size(), frames = num_frames(n), nc = opt_.num_coefficients;
    if (out.size() != frames * nc)
      throw shape_error("freemo::audio::Mfcc::compute: output holds " + std::to_string(out.size()) +
                        " values, the features of " + std::to_string(n) + " samples need " +
                        std::to_string(frames) + " x " + std::to_string(nc));
    check_workspace(ws);
    const S* x = samples.data();
    for (std::size_t t = 0; t < frames; ++t) {
      const std::size_t start = t * opt_.frame_shift;
      // With a hop longer than the window (psf_dev) the last padded frame can start past the end: all padding.
      const std::size_t valid = start < n ? std::min(opt_.frame_length, n - start) : 0;
      compute_frame(valid ? x + start : x, valid, (start > 0 && valid) ? x + start - 1 : nullptr,
                    out.data() + t * nc, ws);
    }
  }

  /// One frame: x points at its first sample, `valid` (0 .. frame_length) samples exist there (fewer than
  /// frame_length only for the zero-padded last frame of Framing::pad_last; 0 when it starts past the end), prev
  /// points at the sample before the frame or is nullptr at the start of the signal. Writes num_coefficients values
  /// to out. The offline and the streaming extractors both call this, so their frames are bitwise identical.
  template <class S>
  void compute_frame(const S* x, std::size_t valid, const S* prev, T* out, Workspace& ws) const {
    // The only step that depends on the sample type: one rounding of x * scale into the compute type. Everything
    // after it is process_frame, one non-inlined function shared by every caller, so no compiler choice (FMA
    // contraction, vectorisation) can make two callers' frames differ.
    const C scale = static_cast<C>(opt_.input_scale);
    C* f = ws.frame.data();
    for (std::size_t i = 0; i < valid; ++i) f[i] = static_cast<C>(x[i]) * scale;
    const C p = prev ? static_cast<C>(*prev) * scale : C(0);
    process_frame(valid, prev != nullptr, p, out, ws);
  }

  /// The rest of a frame whose first `valid` scaled samples are in ws.frame; prev_scaled is the scaled sample before
  /// the frame when has_prev.
  [[gnu::noinline]] void process_frame(std::size_t valid, bool has_prev, C prev_scaled, T* out, Workspace& ws) const {
    const std::size_t L = opt_.frame_length;
    const C pre = static_cast<C>(opt_.preemphasis);
    C* f = ws.frame.data();
    C raw_energy = 0;
    for (std::size_t i = valid; i < L; ++i) f[i] = C(0);

    if (opt_.preemphasis_mode == Preemphasis::whole_signal && !opt_.remove_dc_offset) {
      // psf: y[n] = x[n] - c x[n-1] over the signal (y[0] = x[0]), then frames; padding after the signal is zero.
      if (opt_.energy == Energy::raw)  // not a preset: energy of the scaled samples before pre-emphasis
        for (std::size_t i = 0; i < valid; ++i) raw_energy += f[i] * f[i];
      if (pre != C(0)) {
        for (std::size_t i = valid > 0 ? valid - 1 : 0; i > 0; --i) f[i] = f[i] - pre * f[i - 1];
        if (has_prev && valid > 0) f[0] = f[0] - pre * prev_scaled;
      }
    } else {
      // Kaldi: the frame alone (zero-padded past the signal), DC removal, raw energy, per-frame pre-emphasis and the
      // window, fused into two passes.
      C mean = 0;
      if (opt_.remove_dc_offset) {
        C sum = 0;
        for (std::size_t i = 0; i < L; ++i) sum += f[i];
        mean = sum / static_cast<C>(L);
      }
      for (std::size_t i = 0; i < L; ++i) {
        f[i] -= mean;
        raw_energy += f[i] * f[i];
      }
      const C* w = window_.empty() ? nullptr : window_.data();
      const C first = opt_.preemphasis_mode == Preemphasis::per_frame ? f[0] - pre * f[0] : f[0];
      if (w) {
        for (std::size_t i = L - 1; i > 0; --i) f[i] = (f[i] - pre * f[i - 1]) * w[i];
        f[0] = first * w[0];
      } else {
        for (std::size_t i = L - 1; i > 0; --i) f[i] = f[i] - pre * f[i - 1];
        f[0] = first;
      }
    }
    if (opt_.preemphasis_mode == Preemphasis::whole_signal && !opt_.remove_dc_offset && !window_.empty())
      for (std::size_t i = 0; i < L; ++i) f[i] *= window_[i];
    for (std::size_t i = L; i < opt_.fft_size; ++i) f[i] = C(0);

    fft_.forward(f, ws.spectrum.data());

    const std::size_t bins = fft_.bins();
    const std::complex<C>* X = ws.spectrum.data();
    C* P = ws.power.data();
    const C pscale = static_cast<C>(opt_.power_scale);
    C spectrum_energy = 0;
    for (std::size_t k = 0; k < bins; ++k) {
      const C re = X[k].real(), im = X[k].imag();
      P[k] = (re * re + im * im) * pscale;
      spectrum_energy += P[k];
    }

    C* lm = ws.logmel.data();
    const C floor = static_cast<C>(opt_.log_floor);
    const bool replace_zero = opt_.log_floor_mode == LogFloor::replace_zero;
    for (std::size_t j = 0; j < filters_.size(); ++j) {
      const Range& r = filters_[j];
      const C* w = weights_.data() + r.offset;
      C s = 0;
      for (std::size_t k = r.begin; k < r.end; ++k) s += w[k - r.begin] * P[k];
      if (replace_zero)
        s = (s == C(0)) ? floor : s;
      else
        s = std::max(s, floor);
      lm[j] = std::log(s);
    }

    const std::size_t nc = opt_.num_coefficients, nf = opt_.num_filters;
    const C* d = dct_.data();
    for (std::size_t c = 0; c < nc; ++c) {
      C s = 0;
      const C* row = d + c * nf;
      for (std::size_t j = 0; j < nf; ++j) s += row[j] * lm[j];
      out[c] = static_cast<T>(s);
    }

    if (opt_.energy == Energy::power_spectrum) {
      const C e = replace_zero ? (spectrum_energy == C(0) ? floor : spectrum_energy) : std::max(spectrum_energy, floor);
      out[0] = static_cast<T>(std::log(e));
    } else if (opt_.energy == Energy::raw) {
      C le = std::log(replace_zero ? (raw_energy == C(0) ? floor : raw_energy) : std::max(raw_energy, floor));
      if (opt_.energy_floor > 0) le = std::max(le, static_cast<C>(std::log(opt_.energy_floor)));
      out[0] = static_cast<T>(le);
    }
  }

  /// Throws value_error when n samples are fewer than one frame.
  void check_length(std::size_t n) const {
    if (n < opt_.frame_length)
      throw value_error("freemo::audio::Mfcc (" + opt_.name + "): the input of " + std::to_string(n) +
                        " samples is shorter than one frame (" + std::to_string(opt_.frame_length) + " samples = " +
                        std::to_string(1000.0 * double(opt_.frame_length) / opt_.sample_rate) + " ms)");
  }

  /// Non-zero bin range [begin, end) of mel filter j and its weights (for tests and inspection).
  std::pair<std::size_t, std::size_t> filter_range(std::size_t j) const {
    return {filters_.at(j).begin, filters_.at(j).end};
  }
  std::span<const C> filter_weights(std::size_t j) const {
    const Range& r = filters_.at(j);
    return {weights_.data() + r.offset, r.end - r.begin};
  }

 private:
  struct Range {
    std::size_t begin = 0, end = 0, offset = 0;
  };

  void check_workspace(const Workspace& ws) const {
    if (ws.frame.size() != opt_.fft_size || ws.spectrum.size() != fft_.bins() || ws.power.size() != fft_.bins() ||
        ws.logmel.size() != opt_.num_filters)
      throw value_error("freemo::audio::Mfcc (" + opt_.name +
                        "): the workspace was made by an extractor of other sizes (use make_workspace())");
  }

  void build_window() {
    const std::size_t L = opt_.frame_length;
    if (opt_.window == Window::rectangular) return;  // psf multiplies by ones: exact, so skip it
    window_.resize(L);
    const double a = 2 * std::numbers::pi / static_cast<double>(L - 1);
    for (std::size_t i = 0; i < L; ++i) {
      const double c = std::cos(a * static_cast<double>(i));
      double w = 0;
      switch (opt_.window) {
        case Window::hann: w = 0.5 - 0.5 * c; break;
        case Window::hamming: w = 0.54 - 0.46 * c; break;
        case Window::povey: w = std::pow(0.5 - 0.5 * c, 0.85); break;
        case Window::rectangular: w = 1; break;
      }
      window_[i] = static_cast<C>(w);
    }
  }

  void add_filter(std::size_t begin, const std::vector<double>& w) {
    // Trim zero weights at both ends: the range is where the filter is non-zero.
    std::size_t lo = 0, hi = w.size();
    while (lo < hi && w[lo] == 0) ++lo;
    while (hi > lo && w[hi - 1] == 0) --hi;
    Range r;
    r.begin = begin + lo;
    r.end = begin + hi;
    r.offset = weights_.size();
    for (std::size_t i = lo; i < hi; ++i) weights_.push_back(static_cast<C>(w[i]));
    filters_.push_back(r);
  }

  /// python_speech_features base.get_filterbanks (hz2mel 2595 log10(1 + hz/700), numpy.linspace, bin floor).
  void build_psf_filterbank() {
    const std::size_t nfilt = opt_.num_filters, nfft = opt_.fft_size, bins = nfft / 2 + 1;
    const double sr = opt_.sample_rate;
    auto hz2mel = [](double hz) { return 2595 * std::log10(1 + hz / 700.); };
    auto mel2hz = [](double mel) { return 700 * (std::pow(10.0, mel / 2595.0) - 1); };
    const double lowmel = hz2mel(opt_.low_freq), highmel = hz2mel(opt_.effective_high_freq());
    const std::size_t npts = nfilt + 2;
    const double step = (highmel - lowmel) / static_cast<double>(npts - 1);
    std::vector<double> bin(npts);
    for (std::size_t i = 0; i < npts; ++i) {
      const double mel = (i + 1 == npts) ? highmel : static_cast<double>(i) * step + lowmel;  // numpy.linspace
      bin[i] = std::floor(static_cast<double>(nfft + 1) * mel2hz(mel) / sr);
      bin[i] = std::clamp(bin[i], 0.0, static_cast<double>(bins - 1));
    }
    for (std::size_t j = 0; j < nfilt; ++j) {
      const auto b0 = static_cast<std::size_t>(bin[j]), b1 = static_cast<std::size_t>(bin[j + 1]),
                 b2 = static_cast<std::size_t>(bin[j + 2]);
      std::vector<double> w(b2 > b0 ? b2 - b0 : 0, 0.0);
      for (std::size_t i = b0; i < b1; ++i) w[i - b0] = (static_cast<double>(i) - bin[j]) / (bin[j + 1] - bin[j]);
      for (std::size_t i = b1; i < b2; ++i)
        w[i - b0] = (bin[j + 2] - static_cast<double>(i)) / (bin[j + 2] - bin[j + 1]);
      add_filter(b0, w);
    }
  }

  /// torchaudio.compliance.kaldi.get_mel_banks (vtln_warp 1): mel 1127 ln(1 + f/700), max(0, min(up, down)) on
  /// bins 0 .. nfft/2 - 1; the Nyquist bin gets no weight.
  void build_kaldi_filterbank() {
    const std::size_t nb = opt_.num_filters, nfft = opt_.fft_size, nfb = nfft / 2;
    auto mel = [](double f) { return 1127.0 * std::log(1.0 + f / 700.0); };
    const double bin_width = opt_.sample_rate / static_cast<double>(nfft);
    const double ml = mel(opt_.low_freq), mh = mel(opt_.effective_high_freq());
    const double delta = (mh - ml) / static_cast<double>(nb + 1);
    std::vector<double> melk(nfb);
    for (std::size_t k = 0; k < nfb; ++k) melk[k] = mel(bin_width * static_cast<double>(k));
    for (std::size_t j = 0; j < nb; ++j) {
      const double left = ml + static_cast<double>(j) * delta, center = ml + static_cast<double>(j + 1) * delta,
                   right = ml + static_cast<double>(j + 2) * delta;
      std::vector<double> w(nfb);
      for (std::size_t k = 0; k < nfb; ++k) {
        const double up = (melk[k] - left) / (center - left), down = (right - melk[k]) / (right - center);
        w[k] = std::max(0.0, std::min(up, down));
      }
      add_filter(0, w);
    }
  }

  /// Rows 0 .. num_coefficients-1 of the orthonormal DCT-II (scipy.fft.dct type 2 norm='ortho'), each scaled by its
  /// lifter coefficient 1 + (L/2) sin(pi n / L) (psf base.lifter; Kaldi _get_lifter_coeffs).
  void build_dct() {
    const std::size_t nc = opt_.num_coefficients, nf = opt_.num_filters;
    dct_.resize(nc * nf);
    const double Lf = opt_.cepstral_lifter;
    for (std::size_t k = 0; k < nc; ++k) {
      const double lift = Lf > 0 ? 1 + (Lf / 2.) * std::sin(std::numbers::pi * static_cast<double>(k) / Lf) : 1.0;
      const double norm = k == 0 ? std::sqrt(1.0 / static_cast<double>(nf)) : std::sqrt(2.0 / static_cast<double>(nf));
      for (std::size_t j = 0; j < nf; ++j) {
        const double c = std::cos(std::numbers::pi * static_cast<double>(k) * (2.0 * static_cast<double>(j) + 1.0) /
                                  (2.0 * static_cast<double>(nf)));
        dct_[k * nf + j] = static_cast<C>(lift * norm * c);
      }
    }
  }

  MfccOptions opt_;
  RealFft<C> fft_;
  std::vector<C> window_;  // empty: rectangular
  std::vector<Range> filters_;
  std::vector<C> weights_;
  std::vector<C> dct_;
};

}  // namespace freemo::audio
