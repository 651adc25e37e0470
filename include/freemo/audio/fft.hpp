// Real-to-complex FFTs of a fixed size on FFTW, in float (fftwf) and double (fftw), with plans cached per process.
//
// Why this shape: FFTW's planner is not thread-safe, but executing a finished plan on new arrays
// (fftw_execute_dft_r2c / fftwf_execute_dft_r2c) is (FFTW 3.3 manual, "Thread safety" and "New-array Execute
// Functions"). So every plan of the kit is created once, under one process-wide mutex, kept for the life of the
// process, and executed on the caller's buffers. A RealFft<T> is a small const handle to a cached plan: copy it, share
// it between threads, call forward() concurrently with a separate output (and input) buffer per thread.
//
// Buffers passed to forward() must have the SIMD alignment of the planning arrays; AlignedBuffer (fftw_malloc) gives
// it, and forward() checks it (fftw_alignment_of) instead of silently corrupting memory.
//
// Everything in the kit that plans FFTs goes through plan_mutex(); code of yours that calls the FFTW planner in the
// same process must lock it too (or the FFTW planner must be made thread-safe with fftw_make_planner_thread_safe).
#pragma once

#include <fftw3.h>

#include <complex>
#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <type_traits>
#include <utility>

#include "freemo/core/error.hpp"

namespace freemo::audio {

/// How hard FFTW searches for a fast plan. measure: FFTW_MEASURE (times candidate algorithms once per size and
/// process, some milliseconds; the fastest plans); estimate: FFTW_ESTIMATE (no timing; deterministic plan choice).
enum class FftRigor { estimate, measure };

namespace detail {

template <class T>
struct Fftw;

template <>
struct Fftw<double> {
  using plan = fftw_plan;
  using complex = fftw_complex;
  static void* malloc(std::size_t bytes) { return fftw_malloc(bytes); }
  static void free(void* p) { fftw_free(p); }
  static plan plan_r2c(int n, double* in, complex* out, unsigned flags) {
    return fftw_plan_dft_r2c_1d(n, in, out, flags);
  }
  static void execute(plan p, double* in, complex* out) { fftw_execute_dft_r2c(p, in, out); }
  static int alignment_of(const double* p) { return fftw_alignment_of(const_cast<double*>(p)); }
};

template <>
struct Fftw<float> {
  using plan = fftwf_plan;
  using complex = fftwf_complex;
  static void* malloc(std::size_t bytes) { return fftwf_malloc(bytes); }
  static void free(void* p) { fftwf_free(p); }
  static plan plan_r2c(int n, float* in, complex* out, unsigned flags) {
    return fftwf_plan_dft_r2c_1d(n, in, out, flags);
  }
  static void execute(plan p, float* in, complex* out) { fftwf_execute_dft_r2c(p, in, out); }
  static int alignment_of(const float* p) { return fftwf_alignment_of(const_cast<float*>(p)); }
};

}  // namespace detail

/// The one mutex that guards the FFTW planner (both precisions) in this process.
inline std::mutex& plan_mutex() {
  static std::mutex m;
  return m;
}

/// A fixed-size array from fftw_malloc (SIMD-aligned as FFTW wants), zero-initialised. Move-only.
template <class T>
class AlignedBuffer {
  static_assert(std::is_trivially_copyable_v<T>);

 public:
  AlignedBuffer() = default;
  explicit AlignedBuffer(std::size_t n) : size_(n) {
    if (n == 0) return;
    data_ = static_cast<T*>(detail::Fftw<double>::malloc(n * sizeof(T)));
    if (!data_) throw std::bad_alloc();
    for (std::size_t i = 0; i < n; ++i) data_[i] = T{};
  }
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;
  AlignedBuffer(AlignedBuffer&& o) noexcept
      : data_(std::exchange(o.data_, nullptr)), size_(std::exchange(o.size_, 0)) {}
  AlignedBuffer& operator=(AlignedBuffer&& o) noexcept {
    if (this != &o) {
      release();
      data_ = std::exchange(o.data_, nullptr);
      size_ = std::exchange(o.size_, 0);
    }
    return *this;
  }
  ~AlignedBuffer() { release(); }

  T* data() { return data_; }
  const T* data() const { return data_; }
  std::size_t size() const { return size_; }
  T& operator[](std::size_t i) { return data_[i]; }
  const T& operator[](std::size_t i) const { return data_[i]; }

 private:
  void release() {
    if (data_) detail::Fftw<double>::free(data_);
    data_ = nullptr;
  }
  T* data_ = nullptr;
  std::size_t size_ = 0;
};

/// Forward real-to-complex FFT of size n (even or odd, n >= 1) in precision T (float or double): out[k] =
/// sum_t in[t] exp(-2 pi i k t / n) for k = 0 .. n/2, unnormalised, as numpy.fft.rfft and torch.fft.rfft.
template <class T = float>
class RealFft {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "RealFft<T>: T must be float or double");
  using F = detail::Fftw<T>;

 public:
  using scalar_type = T;

  explicit RealFft(std::size_t n, FftRigor rigor = FftRigor::estimate) : n_(n), plan_(cached_plan(n, rigor)) {}

  std::size_t size() const { return n_; }
  /// Number of complex outputs, n/2 + 1.
  std::size_t bins() const { return n_ / 2 + 1; }

  /// in: size() reals; out: bins() complex values. Both aligned as AlignedBuffer is; in is not modified.
  void forward(const T* in, std::complex<T>* out) const {
    if (F::alignment_of(in) != 0 || F::alignment_of(reinterpret_cast<const T*>(out)) != 0)
      throw value_error("freemo::audio::RealFft::forward: buffers must be SIMD-aligned (use AlignedBuffer)");
    // FFTW_PRESERVE_INPUT is the default of an out-of-place r2c plan, so the cast away of const is safe.
    F::execute(plan_, const_cast<T*>(in), reinterpret_cast<typename F::complex*>(out));
  }

 private:
  static typename F::plan cached_plan(std::size_t n, FftRigor rigor) {
    if (n == 0 || n > (std::size_t{1} << 30))
      throw value_error("freemo::audio::RealFft: size " + std::to_string(n) + " is outside [1, 2^30]");
    // Deliberately never destroyed: plans stay valid for every RealFft of the process, including ones used from
    // static destructors; the map is reachable through a global pointer, so leak checkers do not report it.
    static auto* cache = new std::map<std::pair<std::size_t, int>, typename F::plan>();
    std::lock_guard<std::mutex> lock(plan_mutex());
    const auto key = std::make_pair(n, static_cast<int>(rigor));
    if (auto it = cache->find(key); it != cache->end()) return it->second;
    // Plan on scratch arrays of the same alignment as AlignedBuffer (FFTW_MEASURE overwrites them).
    AlignedBuffer<T> in(n);
    AlignedBuffer<std::complex<T>> out(n / 2 + 1);
    const unsigned flags = (rigor == FftRigor::measure ? FFTW_MEASURE : FFTW_ESTIMATE) | FFTW_PRESERVE_INPUT;
    typename F::plan p =
        F::plan_r2c(static_cast<int>(n), in.data(), reinterpret_cast<typename F::complex*>(out.data()), flags);
    if (!p) throw error("freemo::audio::RealFft: FFTW could not plan a real FFT of size " + std::to_string(n));
    cache->emplace(key, p);
    return p;
  }

  std::size_t n_;
  typename F::plan plan_;
};

}  // namespace freemo::audio
