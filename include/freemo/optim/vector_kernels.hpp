// AVX-512 loops of the optimiser step for float (Adam's update, the squared L2 norm of the gradients), dispatched at
// run time: the functions carry their own target attribute, so they compile whatever -march the including program
// uses, and the callers (adam.hpp, clip.hpp) run them only where the CPU has AVX-512F and AVX-512VL.
//
// The Adam loop performs, lane by lane, exactly the operations of the scalar loop in adam.hpp, in the same order
// (fused multiply-adds where it has std::fma, correctly rounded square roots and divisions), so its results are bit
// for bit the scalar loop's. Over the 21.8 M parameters of the paper model the scalar loop (one square root and two
// divisions per value, one value at a time) took longer than reading and writing the four arrays.
#pragma once

#include <cstddef>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#define FREEMO_HAVE_OPTIM_AVX512 1
#define FREEMO_OPTIM_TARGET __attribute__((target("avx512f,avx512vl")))
#else
#define FREEMO_HAVE_OPTIM_AVX512 0
#define FREEMO_OPTIM_TARGET
#endif

// GCC 12's AVX-512 intrinsics trip its own -Wmaybe-uninitialized / -Wuninitialized when inlined (GCC bug 105593,
// fixed in GCC 13): silenced here so that a program including the kit with -Wall -Werror builds.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#define FREEMO_OPTIM_DIAGNOSTICS_PUSHED 1
#endif

namespace freemo::optim::detail {

/// Whether this CPU runs the loops below (AVX-512F and VL).
inline bool optim_avx512_supported() {
#if FREEMO_HAVE_OPTIM_AVX512
  static const bool supported = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") != 0 && __builtin_cpu_supports("avx512vl") != 0;
  }();
  return supported;
#else
  return false;
#endif
}

/// The constants of one Adam step, already rounded to float as adam.hpp rounds them.
struct AdamStepConstants {
  float beta1, beta2, one_minus_beta1, one_minus_beta2, weight_decay, eps, bias_correction2_sqrt, neg_step_size;
  bool decay;
};

#if FREEMO_HAVE_OPTIM_AVX512

/// Adam's update (no amsgrad) of n values, 16 lanes at a time (the last block masked).
FREEMO_OPTIM_TARGET inline void adam_update_avx512(float* p, const float* g, float* m, float* v, std::size_t n,
                                                   const AdamStepConstants& k) {
  const __m512 beta1 = _mm512_set1_ps(k.beta1), beta2 = _mm512_set1_ps(k.beta2);
  const __m512 omb1 = _mm512_set1_ps(k.one_minus_beta1), omb2 = _mm512_set1_ps(k.one_minus_beta2);
  const __m512 wd = _mm512_set1_ps(k.weight_decay), eps = _mm512_set1_ps(k.eps);
  const __m512 bc2 = _mm512_set1_ps(k.bias_correction2_sqrt), nss = _mm512_set1_ps(k.neg_step_size);
  for (std::size_t i = 0; i < n; i += 16) {
    const std::size_t left = n - i;
    const __mmask16 mask = left >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1u);
    const __m512 pi = _mm512_maskz_loadu_ps(mask, p + i);
    __m512 grad = _mm512_maskz_loadu_ps(mask, g + i);
    if (k.decay) grad = _mm512_fmadd_ps(pi, wd, grad);                                         // grad + p wd
    const __m512 mi = _mm512_fmadd_ps(grad, omb1, _mm512_mul_ps(_mm512_maskz_loadu_ps(mask, m + i), beta1));
    const __m512 vi = _mm512_fmadd_ps(_mm512_mul_ps(omb2, grad), grad,
                                      _mm512_mul_ps(_mm512_maskz_loadu_ps(mask, v + i), beta2));
    const __m512 denom = _mm512_add_ps(_mm512_div_ps(_mm512_sqrt_ps(vi), bc2), eps);
    const __m512 pn = _mm512_add_ps(pi, _mm512_div_ps(_mm512_mul_ps(nss, mi), denom));
    _mm512_mask_storeu_ps(m + i, mask, mi);
    _mm512_mask_storeu_ps(v + i, mask, vi);
    _mm512_mask_storeu_ps(p + i, mask, pn);
  }
}

/// The sum of g[i]^2 in double over n floats: 32 running sums (four registers of eight), combined in a fixed order,
/// so the result depends on n and the values only.
FREEMO_OPTIM_TARGET inline double sum_of_squares_avx512(const float* g, std::size_t n) {
  __m512d acc[4] = {_mm512_setzero_pd(), _mm512_setzero_pd(), _mm512_setzero_pd(), _mm512_setzero_pd()};
  std::size_t i = 0;
  for (; i + 32 <= n; i += 32)
    for (int r = 0; r < 4; ++r) {
      const __m512d x = _mm512_cvtps_pd(_mm256_loadu_ps(g + i + 8 * r));
      acc[r] = _mm512_fmadd_pd(x, x, acc[r]);
    }
  for (; i < n; i += 8) {
    const std::size_t left = n - i;
    const __mmask8 mask = left >= 8 ? __mmask8(0xFF) : __mmask8((1u << left) - 1u);
    const __m512d x = _mm512_cvtps_pd(_mm256_maskz_loadu_ps(mask, g + i));
    acc[0] = _mm512_fmadd_pd(x, x, acc[0]);
  }
  const __m512d sum = _mm512_add_pd(_mm512_add_pd(acc[0], acc[1]), _mm512_add_pd(acc[2], acc[3]));
  return _mm512_reduce_add_pd(sum);
}

#endif  // FREEMO_HAVE_OPTIM_AVX512

}  // namespace freemo::optim::detail

#ifdef FREEMO_OPTIM_DIAGNOSTICS_PUSHED
#pragma GCC diagnostic pop
#undef FREEMO_OPTIM_DIAGNOSTICS_PUSHED
#endif
