// bf16 matrix products with float accumulation on AVX512_BF16 (VDPBF16PS), for the bf16 precision of precision.hpp.
//
// C (M, N) (+)= op(A) (M, K) op(B) (K, N), float operands rounded to bf16 (round to nearest even, VCVTNE2PS2BF16)
// while they are copied into the kernel's layouts:
//   A: rows of bf16 contiguous along the depth K, zero-padded to kp, a multiple of 32;
//   B: panels of 48 columns; for each depth pair (2p, 2p + 1) a panel holds its 48 columns' two bf16 values side by
//      side, one 32-bit word per column, so three 512-bit loads give the pair of 48 columns.
// VDPBF16PS adds to each of 16 float lanes the two products of a word of A (a depth pair of one row, broadcast) and
// the matching word of B. The micro-kernel keeps an 8 x 48 tile of C in 24 registers over a block of 256 depths (the
// panel's 24 KB stay in the L1 cache), so C is loaded and stored once per block and never summed across lanes.
//
// The functions carry their own target attribute, so they compile (and are dispatched at run time, bf16_supported())
// whatever -march the including program uses. A weight multiplied many times (a recurrent layer's W_hh, once per
// time step) is converted once per call (Bf16Weight), and a WeightCache keeps the converted weights of a model that
// does not change across calls (a Generator's).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#define FREEMO_HAVE_BF16_KERNELS 1
#define FREEMO_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq,avx512bf16")))
#else
#define FREEMO_HAVE_BF16_KERNELS 0
#define FREEMO_BF16_TARGET
#endif

#include "freemo/core/error.hpp"

// GCC 12's AVX-512 intrinsics trip its own -Wmaybe-uninitialized inside _mm512_undefined_epi32 when they are inlined
// into the kernels below (GCC bug 105593, fixed in GCC 13): silenced here, so that a program including the kit with
// -Wall -Werror builds.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define FREEMO_BF16_DIAGNOSTICS_PUSHED 1
#endif

namespace freemo::nn::detail {

/// A product of depth 0 (the bf16 kernels' and fp32_gemm.hpp's): C = 0, or C as it is when accumulating.
inline void product_of_no_depth(std::size_t m, std::size_t n, float* c, std::size_t ldc, bool accumulate) {
  if (!accumulate)
    for (std::size_t i = 0; i < m; ++i) std::fill(c + i * ldc, c + i * ldc + n, 0.0f);
}

}  // namespace freemo::nn::detail

namespace freemo::nn::detail::bf16 {

using Buffer = std::vector<std::uint16_t, Eigen::aligned_allocator<std::uint16_t>>;
using PanelBuffer = std::vector<std::uint32_t, Eigen::aligned_allocator<std::uint32_t>>;

/// bf16 values in one 512-bit register: the depth granule of the packed operands.
inline constexpr std::size_t depth_granule = 32;
inline std::size_t padded_depth(std::size_t k) { return (k + depth_granule - 1) / depth_granule * depth_granule; }

/// float -> bf16, round to nearest even (NaN stays a quiet NaN): what VCVTNE2PS2BF16 computes for normal numbers
/// (the instruction also flushes denormal inputs to zero).
inline std::uint16_t round_to_bf16(float f) {
  std::uint32_t u = 0;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((u >> 16) | 0x40u);
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<std::uint16_t>(u >> 16);
}

inline float bf16_to_float(std::uint16_t h) {
  const std::uint32_t u = static_cast<std::uint32_t>(h) << 16;
  float f = 0;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

/// Per-thread buffers of the operands being converted, kept between calls (they only grow).
struct Scratch {
  Buffer a;
  PanelBuffer panels;
  std::vector<float, Eigen::aligned_allocator<float>> block;  ///< one 48-column block of a generated B, in float
};
inline Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

#if FREEMO_HAVE_BF16_KERNELS

// GCC 12's AVX-512 intrinsics fill unused lanes with `_mm*_undefined_*()` (`__m256 y = y;`), which -Wuninitialized
// reports wherever they are inlined; nothing here reads such a lane.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace kernel {

FREEMO_BF16_TARGET inline __m512i to_bf16(__m512 lo, __m512 hi) {
  return reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(hi, lo));  // lo -> lanes 0..15, hi -> lanes 16..31
}

inline __mmask16 first_lanes(std::size_t n) {
  return n >= 16 ? static_cast<__mmask16>(0xffff) : static_cast<__mmask16>((1u << n) - 1u);
}

}  // namespace kernel

/// dst (rows, kp) = bf16 of src (rows, k) (row stride ld), columns k .. kp zero.
FREEMO_BF16_TARGET inline void convert_rows(const float* src, std::size_t ld, std::size_t rows, std::size_t k,
                                            std::uint16_t* dst, std::size_t kp) {
  for (std::size_t r = 0; r < rows; ++r) {
    const float* s = src + r * ld;
    std::uint16_t* d = dst + r * kp;
    std::size_t c = 0;
    for (; c + 32 <= k; c += 32)
      _mm512_storeu_si512(d + c, kernel::to_bf16(_mm512_loadu_ps(s + c), _mm512_loadu_ps(s + c + 16)));
    if (c < k) {
      const std::size_t n = k - c;
      const __m512 lo = _mm512_maskz_loadu_ps(kernel::first_lanes(n), s + c);
      const __m512 hi = _mm512_maskz_loadu_ps(n > 16 ? kernel::first_lanes(n - 16) : __mmask16{0}, s + c + 16);
      _mm512_storeu_si512(d + c, kernel::to_bf16(lo, hi));
      c += 32;
    }
    for (; c < kp; c += 32) _mm512_storeu_si512(d + c, _mm512_setzero_si512());
  }
}

namespace kernel {

/// Transposes 16 x 16 32-bit words in 16 registers: r[i] word j becomes r[j] word i.
FREEMO_BF16_TARGET inline void transpose16(__m512i r[16]) {
  __m512i t[16], u[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {  // u[i + s], lane L: word 4L + s of rows i .. i + 3
    u[i] = _mm512_unpacklo_epi64(t[i], t[i + 2]);
    u[i + 1] = _mm512_unpackhi_epi64(t[i], t[i + 2]);
    u[i + 2] = _mm512_unpacklo_epi64(t[i + 1], t[i + 3]);
    u[i + 3] = _mm512_unpackhi_epi64(t[i + 1], t[i + 3]);
  }
  for (int s = 0; s < 4; ++s) {
    const __m512i even_lo = _mm512_shuffle_i32x4(u[s], u[4 + s], 0x88), odd_lo = _mm512_shuffle_i32x4(u[s], u[4 + s], 0xdd);
    const __m512i even_hi = _mm512_shuffle_i32x4(u[8 + s], u[12 + s], 0x88),
                  odd_hi = _mm512_shuffle_i32x4(u[8 + s], u[12 + s], 0xdd);
    r[s] = _mm512_shuffle_i32x4(even_lo, even_hi, 0x88);       // lane 0 of every u: word s
    r[8 + s] = _mm512_shuffle_i32x4(even_lo, even_hi, 0xdd);   // lane 2: word 8 + s
    r[4 + s] = _mm512_shuffle_i32x4(odd_lo, odd_hi, 0x88);     // lane 1: word 4 + s
    r[12 + s] = _mm512_shuffle_i32x4(odd_lo, odd_hi, 0xdd);    // lane 3: word 12 + s
  }
}

/// Word i of the result: the bf16 of lane i of `lo` below that of lane i of `hi` (a depth pair of one column).
FREEMO_BF16_TARGET inline __m512i interleaved_pairs(__m512 lo, __m512 hi) {
  alignas(64) static constexpr std::int16_t order[32] = {0,  16, 1,  17, 2,  18, 3,  19, 4,  20, 5,
                                                         21, 6,  22, 7,  23, 8,  24, 9,  25, 10, 26,
                                                         11, 27, 12, 28, 13, 29, 14, 30, 15, 31};
  return _mm512_permutexvar_epi16(_mm512_load_si512(order), to_bf16(lo, hi));
}

}  // namespace kernel

/// dst (rows, kp) with dst[r][c] = bf16 of src[c * ld + r] (src is (k, rows) row-major), columns k .. kp zero:
/// blocks of 32 depths x 16 rows, converted as depth pairs and transposed in registers. The blocks run along the
/// depth inside strips of 1024 rows, so each visit to a source row reads 4 KiB of it (a page) instead of 64 bytes:
/// src is often a gradient of (batch x time) rows 16 KiB apart, where a 16-row strip cost a TLB miss per line.
FREEMO_BF16_TARGET inline void convert_transposed(const float* src, std::size_t ld, std::size_t k, std::size_t rows,
                                                  std::uint16_t* dst, std::size_t kp) {
  constexpr std::size_t strip = 1024;
  __m512i w[16];
  for (std::size_t s0 = 0; s0 < rows; s0 += strip) {
    const std::size_t s1 = std::min(rows, s0 + strip);
    for (std::size_t c0 = 0; c0 < kp; c0 += 32)
      for (std::size_t r0 = s0; r0 < s1; r0 += 16) {
        const std::size_t n = std::min<std::size_t>(16, rows - r0);
        const __mmask16 mask = kernel::first_lanes(n);
        for (std::size_t q = 0; q < 16; ++q) {
          const std::size_t c = c0 + 2 * q;
          const __m512 lo = c < k ? _mm512_maskz_loadu_ps(mask, src + c * ld + r0) : _mm512_setzero_ps();
          const __m512 hi = c + 1 < k ? _mm512_maskz_loadu_ps(mask, src + (c + 1) * ld + r0) : _mm512_setzero_ps();
          w[q] = kernel::interleaved_pairs(lo, hi);  // word l: the pair (c, c + 1) of row r0 + l
        }
        kernel::transpose16(w);  // w[l]: the 16 pairs of row r0 + l
        for (std::size_t l = 0; l < n; ++l) _mm512_storeu_si512(dst + (r0 + l) * kp + c0, w[l]);
      }
  }
}

/// Columns of B per packed panel (three registers of 16) and depths per block of the micro-kernel.
inline constexpr std::size_t panel_width = 48;
inline constexpr std::size_t depth_block = 256;

/// The packed B of op(B) (K, N): ceil(N / 48) panels, each kp / 2 depth pairs of 48 words.
inline std::size_t panel_words(std::size_t n, std::size_t kp) {
  return (n + panel_width - 1) / panel_width * panel_width * (kp / 2);
}

/// Panels from B stored (K, N) row-major (row stride ld): two rows' 16 columns at a time, converted and interleaved.
/// Eight source rows (four depth pairs) go to every panel before the next eight, so each row is read whole while it
/// is in the L1 cache, instead of 192 bytes of it per panel.
FREEMO_BF16_TARGET inline void panels_from_rows(const float* src, std::size_t ld, std::size_t k, std::size_t n,
                                                std::uint32_t* dst, std::size_t kp) {
  constexpr std::size_t pair_block = 4;
  const std::size_t pairs = kp / 2;
  for (std::size_t p0 = 0; p0 < pairs; p0 += pair_block) {
    const std::size_t p1 = std::min(pairs, p0 + pair_block);
    for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
      std::uint32_t* panel = dst + j0 * pairs;
      for (std::size_t p = p0; p < p1; ++p)
        for (std::size_t v = 0; v < panel_width; v += 16) {
          const std::size_t j = j0 + v;
          const __mmask16 mask = j < n ? kernel::first_lanes(n - j) : __mmask16{0};
          const std::size_t r = 2 * p;
          const __m512 lo = r < k ? _mm512_maskz_loadu_ps(mask, src + r * ld + j) : _mm512_setzero_ps();
          const __m512 hi = r + 1 < k ? _mm512_maskz_loadu_ps(mask, src + (r + 1) * ld + j) : _mm512_setzero_ps();
          _mm512_storeu_si512(panel + p * panel_width + v, kernel::interleaved_pairs(lo, hi));
        }
    }
  }
}

/// Panels from B stored transposed, (N, K) row-major (row stride ld): blocks of 16 rows x 32 depths, each row's
/// 32 values converted to 16 depth pairs, then transposed in registers into 16 pairs of the 16 columns.
FREEMO_BF16_TARGET inline void panels_from_transposed(const float* src, std::size_t ld, std::size_t k, std::size_t n,
                                                      std::uint32_t* dst, std::size_t kp) {
  const std::size_t pairs = kp / 2;
  __m512i w[16];
  for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
    std::uint32_t* panel = dst + j0 * pairs;
    for (std::size_t v = 0; v < panel_width; v += 16) {
      const std::size_t j = j0 + v;
      for (std::size_t c0 = 0; c0 < kp; c0 += 32) {
        const __mmask16 lo_mask = c0 < k ? kernel::first_lanes(k - c0) : __mmask16{0};
        const __mmask16 hi_mask = c0 + 16 < k ? kernel::first_lanes(k - c0 - 16) : __mmask16{0};
        for (std::size_t l = 0; l < 16; ++l) {
          if (j + l < n) {
            const float* row = src + (j + l) * ld + c0;
            w[l] = kernel::to_bf16(_mm512_maskz_loadu_ps(lo_mask, row), _mm512_maskz_loadu_ps(hi_mask, row + 16));
          } else {
            w[l] = _mm512_setzero_si512();  // columns past N: zero
          }
        }
        kernel::transpose16(w);  // w[q]: pair c0 / 2 + q of the 16 columns
        for (std::size_t q = 0; q < 16; ++q) _mm512_storeu_si512(panel + (c0 / 2 + q) * panel_width + v, w[q]);
      }
    }
  }
}

namespace kernel {

/// C rows [0, MR) x columns [0, cols) (cols <= 48) (+)= A rows (depth pairs [0, pairs), rows kp apart) x one
/// panel block (pairs x 48 words).
template <int MR>
FREEMO_BF16_TARGET inline void tile(const std::uint16_t* a, std::size_t kp, const std::uint32_t* b, std::size_t pairs,
                                    float* c, std::size_t ldc, std::size_t cols, bool accumulate) {
  __m512 acc[MR][3];
#pragma GCC unroll 8
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 3
    for (int v = 0; v < 3; ++v) acc[i][v] = _mm512_setzero_ps();
  for (std::size_t p = 0; p < pairs; ++p) {
    const __m512bh b0 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + p * panel_width));
    const __m512bh b1 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + p * panel_width + 16));
    const __m512bh b2 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + p * panel_width + 32));
#pragma GCC unroll 8
    for (int i = 0; i < MR; ++i) {
      std::int32_t word = 0;
      std::memcpy(&word, a + i * kp + 2 * p, sizeof word);
      const __m512bh av = reinterpret_cast<__m512bh>(_mm512_set1_epi32(word));
      acc[i][0] = _mm512_dpbf16_ps(acc[i][0], av, b0);
      acc[i][1] = _mm512_dpbf16_ps(acc[i][1], av, b1);
      acc[i][2] = _mm512_dpbf16_ps(acc[i][2], av, b2);
    }
  }
  const __mmask16 masks[3] = {first_lanes(cols), cols > 16 ? first_lanes(cols - 16) : __mmask16{0},
                              cols > 32 ? first_lanes(cols - 32) : __mmask16{0}};
#pragma GCC unroll 8
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 3
    for (int v = 0; v < 3; ++v) {
      float* out = c + i * ldc + 16 * v;
      __m512 x = acc[i][v];
      if (accumulate) x = _mm512_add_ps(x, _mm512_maskz_loadu_ps(masks[v], out));
      _mm512_mask_storeu_ps(out, masks[v], x);
    }
}

/// tile<1> for a single row (a matrix-vector product, bound by the loads of the panel): two depth pairs per
/// iteration into two sets of accumulators, so six VDPBF16PS chains are in flight instead of three.
FREEMO_BF16_TARGET inline void tile_one_row(const std::uint16_t* a, const std::uint32_t* b, std::size_t pairs,
                                            float* c, std::size_t cols, bool accumulate) {
  __m512 acc[2][3];
  for (auto& set : acc)
    for (auto& x : set) x = _mm512_setzero_ps();
  std::size_t p = 0;
  for (; p + 2 <= pairs; p += 2)
#pragma GCC unroll 2
    for (int h = 0; h < 2; ++h) {
      std::int32_t word = 0;
      std::memcpy(&word, a + 2 * (p + h), sizeof word);
      const __m512bh av = reinterpret_cast<__m512bh>(_mm512_set1_epi32(word));
      const std::uint32_t* bp = b + (p + h) * panel_width;
      acc[h][0] = _mm512_dpbf16_ps(acc[h][0], av, reinterpret_cast<__m512bh>(_mm512_loadu_si512(bp)));
      acc[h][1] = _mm512_dpbf16_ps(acc[h][1], av, reinterpret_cast<__m512bh>(_mm512_loadu_si512(bp + 16)));
      acc[h][2] = _mm512_dpbf16_ps(acc[h][2], av, reinterpret_cast<__m512bh>(_mm512_loadu_si512(bp + 32)));
    }
  if (p < pairs) {
    std::int32_t word = 0;
    std::memcpy(&word, a + 2 * p, sizeof word);
    const __m512bh av = reinterpret_cast<__m512bh>(_mm512_set1_epi32(word));
    const std::uint32_t* bp = b + p * panel_width;
    for (int v = 0; v < 3; ++v)
      acc[0][v] = _mm512_dpbf16_ps(acc[0][v], av, reinterpret_cast<__m512bh>(_mm512_loadu_si512(bp + 16 * v)));
  }
  for (int v = 0; v < 3; ++v) {
    const __mmask16 mask = cols > 16u * v ? first_lanes(cols - 16 * v) : __mmask16{0};
    __m512 x = _mm512_add_ps(acc[0][v], acc[1][v]);
    if (accumulate) x = _mm512_add_ps(x, _mm512_maskz_loadu_ps(mask, c + 16 * v));
    _mm512_mask_storeu_ps(c + 16 * v, mask, x);
  }
}

/// The rows [0, m) with one panel block: tiles of 8 rows, then one tile of the remaining 1 to 7.
FREEMO_BF16_TARGET inline void panel_rows(std::size_t m, const std::uint16_t* a, std::size_t kp,
                                          const std::uint32_t* b, std::size_t pairs, float* c, std::size_t ldc,
                                          std::size_t cols, bool accumulate) {
  std::size_t i = 0;
  for (; i + 8 <= m; i += 8) tile<8>(a + i * kp, kp, b, pairs, c + i * ldc, ldc, cols, accumulate);
  a += i * kp;
  c += i * ldc;
  switch (m - i) {
    case 7: return tile<7>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 6: return tile<6>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 5: return tile<5>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 4: return tile<4>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 3: return tile<3>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 2: return tile<2>(a, kp, b, pairs, c, ldc, cols, accumulate);
    case 1: return tile_one_row(a, b, pairs, c, cols, accumulate);
    default: return;
  }
}

}  // namespace kernel

/// C (M, N) (+)= A (M, kp) * B for A as bf16 rows (row stride kp, a multiple of 32) and B as panels.
FREEMO_BF16_TARGET inline void gemm_packed(std::size_t m, std::size_t n, std::size_t kp, const std::uint16_t* a,
                                           const std::uint32_t* b, float* c, std::size_t ldc, bool accumulate) {
  if (m == 0 || n == 0) return;
  if (kp == 0) {
    product_of_no_depth(m, n, c, ldc, accumulate);
    return;
  }
  const std::size_t pairs = kp / 2;
  for (std::size_t k0 = 0; k0 < kp; k0 += depth_block) {
    const std::size_t block_pairs = (std::min(kp, k0 + depth_block) - k0) / 2;
    const bool add = accumulate || k0 > 0;
    for (std::size_t j0 = 0; j0 < n; j0 += panel_width)
      kernel::panel_rows(m, a + k0, kp, b + j0 * pairs + (k0 / 2) * panel_width, block_pairs, c + j0, ldc,
                         std::min(panel_width, n - j0), add);
  }
}

#pragma GCC diagnostic pop

#else  // no x86-64 GCC/Clang: bf16_supported() is false and nothing below is reached

inline void convert_rows(const float*, std::size_t, std::size_t, std::size_t, std::uint16_t*, std::size_t) {
  throw value_error("bf16 products are not compiled for this platform");
}
inline void convert_transposed(const float*, std::size_t, std::size_t, std::size_t, std::uint16_t*, std::size_t) {
  throw value_error("bf16 products are not compiled for this platform");
}
inline constexpr std::size_t panel_width = 48;
inline std::size_t panel_words(std::size_t n, std::size_t kp) { return (n + 47) / 48 * 48 * (kp / 2); }
inline void panels_from_rows(const float*, std::size_t, std::size_t, std::size_t, std::uint32_t*, std::size_t) {
  throw value_error("bf16 products are not compiled for this platform");
}
inline void panels_from_transposed(const float*, std::size_t, std::size_t, std::size_t, std::uint32_t*, std::size_t) {
  throw value_error("bf16 products are not compiled for this platform");
}
inline void gemm_packed(std::size_t, std::size_t, std::size_t, const std::uint16_t*, const std::uint32_t*, float*,
                        std::size_t, bool) {
  throw value_error("bf16 products are not compiled for this platform");
}

#endif

/// A as bf16 rows: `rows` rows of depth k; `by_rows` when the depth runs along src's rows (src (rows, k)), else
/// along its columns (src (k, rows)). `ld` is src's row stride.
inline void pack_rows_operand(const float* src, std::size_t ld, bool by_rows, std::size_t rows, std::size_t k,
                              Buffer& dst) {
  const std::size_t kp = padded_depth(k);
  if (dst.size() < rows * kp) dst.resize(rows * kp);
  if (by_rows)
    convert_rows(src, ld, rows, k, dst.data(), kp);
  else
    convert_transposed(src, ld, k, rows, dst.data(), kp);
}

/// B as panels: op(B) (k, n); `transposed` when src is stored (n, k) (row stride ld), else (k, n).
inline void pack_panel_operand(const float* src, std::size_t ld, bool transposed, std::size_t k, std::size_t n,
                               PanelBuffer& dst) {
  const std::size_t kp = padded_depth(k);
  if (dst.size() < panel_words(n, kp)) dst.resize(panel_words(n, kp));
  if (transposed)
    panels_from_transposed(src, ld, k, n, dst.data(), kp);
  else
    panels_from_rows(src, ld, k, n, dst.data(), kp);
}

/// bf16 copies of weights, kept across calls while the weights do not change: a Generator (whose model is constant
/// while it runs) makes the layers convert each weight once instead of at every call, and a Trainer once per step
/// instead of once per objective and product (invalidate() after each optimiser step). An entry is keyed by the
/// weight's address, layout and shape, and is only right while the float weight it was made from is unchanged.
/// Several threads may request conversions at once (the first converts, the others wait for it); invalidate(),
/// clear() and destruction need every such thread done.
class WeightCache {
 public:
  WeightCache() = default;
  /// A copy starts empty and converts again on demand; a move takes the entries (neither while threads use it).
  WeightCache(const WeightCache&) {}
  WeightCache(WeightCache&& other) noexcept : entries_(std::move(other.entries_)) {}
  WeightCache& operator=(const WeightCache& other) {
    if (this != &other) clear();
    return *this;
  }
  WeightCache& operator=(WeightCache&& other) noexcept {
    if (this != &other) entries_ = std::move(other.entries_);
    return *this;
  }
  ~WeightCache() = default;

  /// `w` as A operand rows (pack_rows_operand), converted at the first request since the last invalidate().
  const Buffer& rows(const float* w, std::size_t ld, bool by_rows, std::size_t rows, std::size_t k) {
    Entry& e = entry(Key{w, ld, rows, k, by_rows ? 1 : 0});
    convert_once(e, [&] { pack_rows_operand(w, ld, by_rows, rows, k, e.rows); });
    return e.rows;
  }
  /// `w` as B operand panels (pack_panel_operand), converted at the first request since the last invalidate().
  const PanelBuffer& panels(const float* w, std::size_t ld, bool transposed, std::size_t k, std::size_t n) {
    Entry& e = entry(Key{w, ld, k, n, transposed ? 3 : 2});
    convert_once(e, [&] { pack_panel_operand(w, ld, transposed, k, n, e.panels); });
    return e.panels;
  }
  /// The weights changed: every entry is converted again at its next request, into the memory it has (so a
  /// training step's conversions allocate nothing after the first step's).
  void invalidate() {
    const std::lock_guard<std::mutex> lock(map_mutex_);
    for (auto& [key, e] : entries_) e.ready.store(false, std::memory_order_relaxed);
  }
  [[nodiscard]] std::size_t size() const {
    const std::lock_guard<std::mutex> lock(map_mutex_);
    return entries_.size();
  }
  [[nodiscard]] std::size_t bytes() const {
    const std::lock_guard<std::mutex> lock(map_mutex_);
    std::size_t n = 0;
    for (const auto& [key, e] : entries_) n += e.rows.size() * sizeof(std::uint16_t) + e.panels.size() * 4;
    return n;
  }
  void clear() {
    const std::lock_guard<std::mutex> lock(map_mutex_);
    entries_.clear();
  }

 private:
  using Key = std::tuple<const float*, std::size_t, std::size_t, std::size_t, int>;
  struct Entry {
    Buffer rows;
    PanelBuffer panels;
    std::atomic<bool> ready{false};
    std::mutex converting;
  };
  Entry& entry(const Key& key) {
    const std::lock_guard<std::mutex> lock(map_mutex_);
    return entries_.try_emplace(key).first->second;  // std::map: the entry stays where it is
  }
  template <class Convert>
  static void convert_once(Entry& e, Convert&& convert) {
    if (e.ready.load(std::memory_order_acquire)) return;
    const std::lock_guard<std::mutex> lock(e.converting);
    if (e.ready.load(std::memory_order_relaxed)) return;
    convert();
    e.ready.store(true, std::memory_order_release);
  }
  mutable std::mutex map_mutex_;
  std::map<Key, Entry> entries_;
};

namespace cache_detail {
inline WeightCache*& active() {
  thread_local WeightCache* cache = nullptr;
  return cache;
}
}  // namespace cache_detail

/// The calling thread's weight cache (null: none, every weight is converted at each product).
inline WeightCache* active_weight_cache() { return cache_detail::active(); }

/// Makes `cache` the calling thread's weight cache for this object's lifetime (null: none), then restores the
/// previous one.
class UseWeightCache {
 public:
  explicit UseWeightCache(WeightCache* cache) : previous_(cache_detail::active()) { cache_detail::active() = cache; }
  ~UseWeightCache() { cache_detail::active() = previous_; }
  UseWeightCache(const UseWeightCache&) = delete;
  UseWeightCache& operator=(const UseWeightCache&) = delete;

 private:
  WeightCache* previous_;
};

/// Which operand of a product is a layer's weight (taken from the active weight cache when there is one).
enum class WeightOperand { none, a, b };

/// op(A) (M, K) as the kernel's bf16 rows: the active WeightCache's copy when A is the weight, else packed into the
/// thread's scratch.
inline const Buffer& left_operand(const float* a, std::size_t lda, bool transpose_a, std::size_t m, std::size_t k,
                                  WeightOperand weight, Scratch& s) {
  WeightCache* cache = active_weight_cache();
  if (cache && weight == WeightOperand::a) return cache->rows(a, lda, !transpose_a, m, k);
  pack_rows_operand(a, lda, !transpose_a, m, k, s.a);
  return s.a;
}

/// C (M, N) (+)= op(A) (M, K) * op(B) (K, N), all float row-major with row strides lda, ldb, ldc; op transposes the
/// stored matrix when its flag is set (A stored (K, M), B stored (N, K)). Operands rounded to bf16, float sums.
/// `weight` names the operand that is a weight, converted once by the active WeightCache if there is one.
inline void gemm(std::size_t m, std::size_t n, std::size_t k, const float* a, std::size_t lda, bool transpose_a,
                 const float* b, std::size_t ldb, bool transpose_b, float* c, std::size_t ldc, bool accumulate,
                 WeightOperand weight = WeightOperand::none) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    product_of_no_depth(m, n, c, ldc, accumulate);
    return;
  }
  Scratch& s = scratch();
  WeightCache* cache = active_weight_cache();
  const Buffer* rows = &left_operand(a, lda, transpose_a, m, k, weight, s);
  const PanelBuffer* panels = &s.panels;
  if (cache && weight == WeightOperand::b)
    panels = &cache->panels(b, ldb, transpose_b, k, n);
  else
    pack_panel_operand(b, ldb, transpose_b, k, n, s.panels);
  gemm_packed(m, n, padded_depth(k), rows->data(), panels->data(), c, ldc, accumulate);
}

/// C (M, N) (+)= op(A) (M, K) * B where B (K, N) is not stored: `fill(j0, cols, dst, ld)` writes its columns
/// [j0, j0 + cols) (cols <= 48) in float as K rows of row stride ld. Each 48-column block is written, converted to its
/// panel and multiplied before the next, so B is never held whole (Conv1d's im2col: only a block of it, in the L2
/// cache, instead of the whole unfolded input in memory). The same sums as gemm() on the stored B, bit for bit.
template <class Fill>
inline void gemm_generated_b(std::size_t m, std::size_t n, std::size_t k, const float* a, std::size_t lda,
                             bool transpose_a, Fill&& fill, float* c, std::size_t ldc, bool accumulate,
                             WeightOperand weight = WeightOperand::none) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    product_of_no_depth(m, n, c, ldc, accumulate);
    return;
  }
  Scratch& s = scratch();
  const Buffer* rows = &left_operand(a, lda, transpose_a, m, k, weight, s);
  const std::size_t kp = padded_depth(k);
  if (s.block.size() < k * panel_width) s.block.resize(k * panel_width);
  if (s.panels.size() < panel_words(panel_width, kp)) s.panels.resize(panel_words(panel_width, kp));
  for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
    const std::size_t cols = std::min(panel_width, n - j0);
    fill(j0, cols, s.block.data(), panel_width);
    panels_from_rows(s.block.data(), panel_width, k, cols, s.panels.data(), kp);  // columns past `cols`: zero
    gemm_packed(m, cols, kp, rows->data(), s.panels.data(), c + j0, ldc, accumulate);
  }
}

/// A weight converted once and multiplied by many left-hand sides: out (B, M) += in (B, D) * L^T, the bf16
/// counterpart of PackedWeight (packed_gemm.hpp) for the per-step products of a recurrent layer. With an active
/// WeightCache the conversion is the cache's (made once for all calls).
class Bf16Weight {
 public:
  /// L = W, with W (M, D) row-major: products out += in W^T.
  void pack_rows(const float* w, std::size_t m, std::size_t d) { pack(w, d, true, d, m); }
  /// L = W^T, with W (D, M) row-major: products out += in W.
  void pack_cols(const float* w, std::size_t d, std::size_t m) { pack(w, m, false, d, m); }

  std::size_t rows() const { return m_; }
  std::size_t depth() const { return d_; }

  /// out (B, M) += in (B, D) * L^T; rows of in and out in_stride and out_stride apart.
  void multiply_add(const float* in, std::size_t in_stride, std::size_t batch, float* out,
                    std::size_t out_stride) const {
    if (batch == 0 || m_ == 0) return;
    Buffer& a = scratch().a;
    pack_rows_operand(in, in_stride, true, batch, d_, a);
    gemm_packed(batch, m_, padded_depth(d_), a.data(), panels_->data(), out, out_stride, true);
  }

 private:
  void pack(const float* w, std::size_t ld, bool transposed, std::size_t d, std::size_t m) {
    m_ = m;
    d_ = d;
    if (WeightCache* cache = active_weight_cache()) {
      panels_ = &cache->panels(w, ld, transposed, d, m);
    } else {
      pack_panel_operand(w, ld, transposed, d, m, packed_);
      panels_ = &packed_;
    }
  }

  PanelBuffer packed_;
  const PanelBuffer* panels_ = &packed_;
  std::size_t m_ = 0, d_ = 0;
};

}  // namespace freemo::nn::detail::bf16

#ifdef FREEMO_BF16_DIAGNOSTICS_PUSHED
#pragma GCC diagnostic pop
#undef FREEMO_BF16_DIAGNOSTICS_PUSHED
#endif
