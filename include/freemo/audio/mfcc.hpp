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
// per-call buffer, so compute(samples, out, workspace) allocates nothing. The per-frame loops are written to vectorise
// without -ffast-math: reductions (DC offset, raw energy, psf energy, filter sums) keep detail::lanes partial sums
// added in a fixed order, the Kaldi DC removal / energy / pre-emphasis / window are one pass into the FFT buffer, the
// filter ranges are padded with zero weights to whole vectors, the 23-26 filter logs of a frame are one pass of a
// branch-free fdlibm log (within 1 ulp of glibc's), and the DCT runs over register blocks of coefficients. Summation
// orders therefore differ from numpy's by rounding only (measured: psf presets still ~1e-13 from the goldens).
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
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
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

namespace detail {

/// Partial sums per reduction: a multiple of the SIMD width (8 doubles / 16 floats on AVX-512, fewer elsewhere), so
/// that the reduction loops vectorise without -ffast-math; the partial sums are combined in a fixed order.
inline constexpr std::size_t lanes = 8;

template <class C>
C combine(const C (&acc)[lanes]) {
  return ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]));
}

/// sum_i a[i] b[i], n >= 0.
template <class C>
inline C dot(const C* a, const C* b, std::size_t n) {
  C acc[lanes] = {};
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes)
    for (std::size_t l = 0; l < lanes; ++l) acc[l] += a[i + l] * b[i + l];
  C tail = 0;
  for (; i < n; ++i) tail += a[i] * b[i];
  return combine(acc) + tail;
}

template <class C>
inline C sum(const C* a, std::size_t n) {
  C acc[lanes] = {};
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes)
    for (std::size_t l = 0; l < lanes; ++l) acc[l] += a[i + l];
  C tail = 0;
  for (; i < n; ++i) tail += a[i];
  return combine(acc) + tail;
}

template <class C>
C sum_of_squares(const C* a, std::size_t n) {
  return dot(a, a, n);
}

/// Natural logarithm of a positive normal double without branches or calls, so a loop of it vectorises: fdlibm's
/// __ieee754_log (e_log.c, Sun Microsystems 1993: x = 2^k (1 + f) with 1 + f in [sqrt(2)/2, sqrt(2)), s = f / (2 +
/// f), log(1 + f) = f - (f^2/2 - s (f^2/2 + R(s^2))) with its degree-14 polynomial R), error below 1 ulp as there.
/// For zero, negative, subnormal, infinite and NaN inputs the result is meaningless; log_inplace sends those to
/// std::log.
inline double log_normal(double x) {
  constexpr double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10;
  constexpr double Lg1 = 6.666666666666735130e-01, Lg2 = 3.999999999940941908e-01, Lg3 = 2.857142874366239149e-01,
                   Lg4 = 2.222219843214978396e-01, Lg5 = 1.818357216161805012e-01, Lg6 = 1.531383769920937332e-01,
                   Lg7 = 1.479819860511658591e-01;
  constexpr std::uint64_t sqrt_half_bits = 0x3fe6a09e667f3bcdULL, one_bits = 0x3ff0000000000000ULL;
  // Shift the exponent so that mantissas from sqrt(2)/2 up land in the next binade: k = exponent of x / sqrt(2)/2.
  const std::uint64_t u = std::bit_cast<std::uint64_t>(x) + (one_bits - sqrt_half_bits);
  const std::uint64_t biased_k = u >> 52;  // k + 1023, 1 .. 2046 for normal x
  // k as a double without an int64 -> double conversion (not vectorisable before AVX-512DQ): 2^52 + biased_k.
  const double dk = std::bit_cast<double>(0x4330000000000000ULL | biased_k) - (4503599627370496.0 + 1023.0);
  const double m = std::bit_cast<double>((u & 0x000fffffffffffffULL) + sqrt_half_bits);  // in [sqrt(2)/2, sqrt(2))
  const double f = m - 1.0;
  const double hfsq = 0.5 * f * f;
  const double s = f / (2.0 + f);
  const double z = s * s, w = z * z;
  const double t1 = w * (Lg2 + w * (Lg4 + w * Lg6));
  const double t2 = z * (Lg1 + w * (Lg3 + w * (Lg5 + w * Lg7)));
  const double R = t2 + t1;
  return dk * ln2_hi - ((hfsq - (s * (hfsq + R) + dk * ln2_lo)) - f);
}

/// v[i] := log(v[i]) for n values: log_normal in one vectorisable pass (in double for float too); when any value is
/// not a positive normal double (never the case after the MFCC floors; kept for NaN or infinite input), std::log for
/// all of them instead.
template <class C>
void log_inplace(C* v, std::size_t n) {
  constexpr double lo = std::numeric_limits<double>::min(), hi = std::numeric_limits<double>::max();
  bool all_normal = true;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(v[i]);
    all_normal &= (x >= lo) & (x <= hi);
  }
  if (!all_normal) {
    for (std::size_t i = 0; i < n; ++i) v[i] = std::log(v[i]);
    return;
  }
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<C>(log_normal(static_cast<double>(v[i])));
}

}  // namespace detail

template <class T, class C>
class MfccStream;  // streaming.hpp

template <class T = float, class C = double>
class Mfcc {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "Mfcc<T, C>: T must be float or double");
  static_assert(std::is_same_v<C, float> || std::is_same_v<C, double>, "Mfcc<T, C>: C must be float or double");

 public:
  using scalar_type = T;
  using compute_type = C;

  /// Per-call buffers (one per thread). Make one with make_workspace().
  struct Workspace {
    AlignedBuffer<C> scaled;  // frame_length scaled samples of the frame
    AlignedBuffer<C> frame;   // fft_size FFT input; process_frame writes [0, frame_length) only, the rest stays zero
    AlignedBuffer<std::complex<C>> spectrum;
    std::vector<C> power;
    std::vector<C> logmel;
    std::vector<C> cepstrum;
  };

  /// Validates the options (value_error) and precomputes window, filterbank, DCT and the FFT plan.
  explicit Mfcc(MfccOptions options, FftRigor rigor = FftRigor::estimate)
      : opt_((options.validate(), std::move(options))), fft_(opt_.fft_size, rigor) {
    build_window();
    if (opt_.filterbank == Filterbank::psf)
      build_psf_filterbank();
    else
      build_kaldi_filterbank();
    build_padded_filters();
    build_dct();
  }

  const MfccOptions& options() const { return opt_; }
  std::size_t num_coefficients() const { return opt_.num_coefficients; }
  std::size_t frame_length() const { return opt_.frame_length; }
  std::size_t frame_shift() const { return opt_.frame_shift; }

  // The feature-extractor role (feature_extractor.hpp); the stream type is defined in streaming.hpp.
  using stream_type = MfccStream<T, C>;
  double sample_rate() const { return opt_.sample_rate; }
  double rows_per_second() const { return opt_.frame_rate(); }
  std::size_t coefficients() const { return opt_.num_coefficients; }

  /// Frames a signal of n samples gives; 0 when n is shorter than one frame (compute then throws).
  std::size_t num_frames(std::size_t n) const {
    const std::size_t L = opt_.frame_length, H = opt_.frame_shift;
    if (n < L) return 0;
    if (opt_.framing == Framing::pad_last) return 1 + (n - L + H - 1) / H;  // 1 + ceil((n - L) / H)
    return 1 + (n - L) / H;
  }

  Workspace make_workspace() const {
    Workspace ws;
    ws.scaled = AlignedBuffer<C>(opt_.frame_length);
    ws.frame = AlignedBuffer<C>(opt_.fft_size);
    ws.spectrum = AlignedBuffer<std::complex<C>>(fft_.bins());
    ws.power.assign(fft_.bins(), C(0));
    ws.logmel.assign(opt_.num_filters, C(0));
    ws.cepstrum.assign(padded_coefficients(), C(0));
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
    C* f = ws.scaled.data();
    for (std::size_t i = 0; i < valid; ++i) f[i] = static_cast<C>(x[i]) * scale;
    const C p = prev ? static_cast<C>(*prev) * scale : C(0);
    process_frame(valid, prev != nullptr, p, out, ws);
  }

  /// The rest of a frame whose first `valid` scaled samples are in ws.scaled; prev_scaled is the scaled sample before
  /// the frame when has_prev. Every loop is a pass over contiguous arrays without a loop-carried dependency (the
  /// reductions keep `lanes` partial sums), so the compiler vectorises them; the result is fixed by this code alone
  /// (the partial sums are added in a fixed order), not by the caller.
  [[gnu::noinline]] void process_frame(std::size_t valid, bool has_prev, C prev_scaled, T* out, Workspace& ws) const {
    const std::size_t L = opt_.frame_length;
    const C pre = static_cast<C>(opt_.preemphasis);
    C* s = ws.scaled.data();  // scaled samples, frame_length
    C* f = ws.frame.data();   // FFT input, fft_size; [frame_length, fft_size) stays zero (make_workspace)
    const C* w = opt_.window == Window::rectangular ? nullptr : window_.data();
    C raw_energy = 0;
    for (std::size_t i = valid; i < L; ++i) s[i] = C(0);

    if (opt_.preemphasis_mode == Preemphasis::whole_signal && !opt_.remove_dc_offset) {
      // psf: y[n] = x[n] - c x[n-1] over the signal (y[0] = x[0]), then frames; padding after the signal is zero.
      if (opt_.energy == Energy::raw)  // not a preset: energy of the scaled samples before pre-emphasis
        raw_energy = detail::sum_of_squares(s, valid);
      if (valid > 0) f[0] = (has_prev && pre != C(0)) ? s[0] - pre * prev_scaled : s[0];
      if (pre != C(0))
        for (std::size_t i = 1; i < valid; ++i) f[i] = s[i] - pre * s[i - 1];
      else
        for (std::size_t i = 1; i < valid; ++i) f[i] = s[i];
      for (std::size_t i = valid; i < L; ++i) f[i] = C(0);
      if (w)
        for (std::size_t i = 0; i < L; ++i) f[i] *= w[i];
    } else {
      // Kaldi: the frame alone (zero-padded past the signal), DC removal, raw energy, per-frame pre-emphasis and the
      // window: DC-removed samples d = s - mean in place, then f[i] = (d[i] - c d[i-1]) w[i] (d[-1] := d[0]).
      // One pass after the mean (the window is all ones when rectangular: multiplying by 1 is exact).
      C mean = 0;
      if (opt_.remove_dc_offset) mean = detail::sum(s, L) / static_cast<C>(L);
      const C d0 = s[0] - mean;
      const C first = opt_.preemphasis_mode == Preemphasis::per_frame ? d0 - pre * d0 : d0;
      const C* win = window_.data();
      C acc[detail::lanes] = {};
      std::size_t i = 1;
      for (; i + detail::lanes <= L; i += detail::lanes)
        for (std::size_t l = 0; l < detail::lanes; ++l) {
          const C d = s[i + l] - mean, dp = s[i + l - 1] - mean;
          acc[l] += d * d;
          f[i + l] = (d - pre * dp) * win[i + l];
        }
      C tail = d0 * d0;
      for (; i < L; ++i) {
        const C d = s[i] - mean, dp = s[i - 1] - mean;
        tail += d * d;
        f[i] = (d - pre * dp) * win[i];
      }
      raw_energy = detail::combine(acc) + tail;
      f[0] = first * win[0];
    }

    fft_.forward(f, ws.spectrum.data());

    // Power spectrum |X_k|^2 * power_scale; the spectrum is (re, im) pairs (std::complex layout).
    const std::size_t bins = fft_.bins();
    const C* X = reinterpret_cast<const C*>(ws.spectrum.data());
    C* P = ws.power.data();
    const C pscale = static_cast<C>(opt_.power_scale);
    for (std::size_t k = 0; k < bins; ++k) P[k] = (X[2 * k] * X[2 * k] + X[2 * k + 1] * X[2 * k + 1]) * pscale;
    const C spectrum_energy = opt_.energy == Energy::power_spectrum ? detail::sum(P, bins) : C(0);

    // Mel filters (each over its non-zero bin range), floor, then the logs of all filters in one vectorised pass.
    C* lm = ws.logmel.data();
    const C floor = static_cast<C>(opt_.log_floor);
    const bool replace_zero = opt_.log_floor_mode == LogFloor::replace_zero;
    const std::size_t nf = filters_.size();
    for (std::size_t j = 0; j < nf; ++j) {
      const Range& r = padded_[j];
      C e = detail::dot(padded_weights_.data() + r.offset, P + r.begin, r.end - r.begin);
      if (replace_zero)
        e = (e == C(0)) ? floor : e;
      else
        e = std::max(e, floor);
      lm[j] = e;
    }
    detail::log_inplace(lm, nf);

    // DCT-II with the lifter: cep = D lm, D stored transposed (num_filters x padded num_coefficients, see
    // build_dct) so that the inner loop runs over a block of `lanes` coefficients held in registers; each
    // coefficient still sums j = 0, 1, ... in order.
    const std::size_t nc = opt_.num_coefficients, ncp = padded_coefficients();
    const C* dt = dct_t_.data();
    C* cep = ws.cepstrum.data();
    for (std::size_t c0 = 0; c0 < ncp; c0 += detail::lanes) {
      C acc[detail::lanes] = {};
      for (std::size_t j = 0; j < nf; ++j) {
        const C v = lm[j];
        const C* col = dt + j * ncp + c0;
        for (std::size_t l = 0; l < detail::lanes; ++l) acc[l] += col[l] * v;
      }
      for (std::size_t l = 0; l < detail::lanes; ++l) cep[c0 + l] = acc[l];
    }
    for (std::size_t c = 0; c < nc; ++c) out[c] = static_cast<T>(cep[c]);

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

  /// num_coefficients rounded up to a multiple of detail::lanes (the column count of dct_t_).
  std::size_t padded_coefficients() const {
    return (opt_.num_coefficients + detail::lanes - 1) / detail::lanes * detail::lanes;
  }

  void check_workspace(const Workspace& ws) const {
    if (ws.scaled.size() != opt_.frame_length || ws.frame.size() != opt_.fft_size ||
        ws.spectrum.size() != fft_.bins() || ws.power.size() != fft_.bins() || ws.logmel.size() != opt_.num_filters ||
        ws.cepstrum.size() != padded_coefficients())
      throw value_error("freemo::audio::Mfcc (" + opt_.name +
                        "): the workspace was made by an extractor of other sizes (use make_workspace())");
  }

  void build_window() {
    const std::size_t L = opt_.frame_length;
    window_.resize(L);  // all ones when rectangular (psf multiplies by ones: exact, so its branch skips it)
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

  /// The filters as process_frame uses them: each range widened with zero weights to a multiple of detail::lanes
  /// bins where the spectrum allows, so that the filter sums have no scalar tail.
  void build_padded_filters() {
    const std::size_t bins = fft_.bins();
    for (const Range& r : filters_) {
      const std::size_t len = r.end - r.begin;
      std::size_t plen = (len + detail::lanes - 1) / detail::lanes * detail::lanes;
      if (plen > bins) plen = len;
      const std::size_t pbegin = std::min(r.begin, bins - plen);
      Range p;
      p.begin = pbegin;
      p.end = pbegin + plen;
      p.offset = padded_weights_.size();
      padded_weights_.resize(p.offset + plen, C(0));
      for (std::size_t k = r.begin; k < r.end; ++k) padded_weights_[p.offset + (k - pbegin)] = weights_[r.offset + (k - r.begin)];
      padded_.push_back(p);
    }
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

  /// Rows 0 .. num_coefficients-1 (stored as columns) of the orthonormal DCT-II (scipy.fft.dct type 2 norm='ortho'), each scaled by its
  /// lifter coefficient 1 + (L/2) sin(pi n / L) (psf base.lifter; Kaldi _get_lifter_coeffs).
  void build_dct() {
    const std::size_t nc = opt_.num_coefficients, nf = opt_.num_filters;
    const std::size_t ncp = padded_coefficients();
    dct_t_.assign(nf * ncp, C(0));  // columns nc .. ncp-1 stay zero
    const double Lf = opt_.cepstral_lifter;
    for (std::size_t k = 0; k < nc; ++k) {
      const double lift = Lf > 0 ? 1 + (Lf / 2.) * std::sin(std::numbers::pi * static_cast<double>(k) / Lf) : 1.0;
      const double norm = k == 0 ? std::sqrt(1.0 / static_cast<double>(nf)) : std::sqrt(2.0 / static_cast<double>(nf));
      for (std::size_t j = 0; j < nf; ++j) {
        const double c = std::cos(std::numbers::pi * static_cast<double>(k) * (2.0 * static_cast<double>(j) + 1.0) /
                                  (2.0 * static_cast<double>(nf)));
        dct_t_[j * ncp + k] = static_cast<C>(lift * norm * c);
      }
    }
  }

  MfccOptions opt_;
  RealFft<C> fft_;
  std::vector<C> window_;  // frame_length weights (ones: rectangular)
  std::vector<Range> filters_;
  std::vector<C> weights_;
  std::vector<Range> padded_;  // filters_ widened with zero weights (build_padded_filters)
  std::vector<C> padded_weights_;
  std::vector<C> dct_t_;  // (num_filters x num_coefficients): the DCT with the lifter, transposed
};

}  // namespace freemo::audio
