// fp32 matrix products on AVX-512F with the layouts and tiling of the bf16 kernel (bf16_gemm.hpp), for the fp32
// precision of precision.hpp where the CPU has AVX-512.
//
// C (M, N) (+)= op(A) (M, K) op(B) (K, N), float throughout:
//   A: panels of 8 rows, each depth's 8 values contiguous (the last panel zero-padded), so a tile's eight
//      broadcasts of one depth read 32 consecutive bytes;
//   B: panels of 48 columns, each depth's 48 values contiguous, so three 512-bit loads give one depth of a panel.
// The micro-kernel keeps an 8 x 48 tile of C in 24 registers over a block of 256 depths: per depth three loads of
// B, eight broadcasts of A and 24 FMAs. Rows are taken 128 at a time, each finished over all depth blocks before
// the next, so its partial sums stay in the L2 cache with its rows of A while the panels of B pass by. Each element
// of C is the sum over the depth blocks, in order, of each block's sum in depth order: the same for any M, N, thread
// or call, so a row's result does not depend on the rows computed with it or on the thread that computes it. (A
// single row, a matrix-vector product bound by reading B, is left to Eigen's kernel by the callers: products.hpp.)
//
// The functions carry their own target attribute (dispatched at run time, fp32_kernel_supported()), so they compile
// whatever -march the including program uses; elsewhere products fall back to Eigen's.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstring>
#include <vector>

#include "freemo/nn/bf16_gemm.hpp"

// GCC 12's AVX-512 intrinsics trip its own -Wmaybe-uninitialized when they are inlined into the kernels below (GCC
// bug 105593, fixed in GCC 13): silenced here, as in bf16_gemm.hpp, so that a program including the kit with
// -Wall -Werror builds.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#define FREEMO_F32_DIAGNOSTICS_PUSHED 1
#endif

namespace freemo::nn::detail::f32 {

using Buffer = std::vector<float, Eigen::aligned_allocator<float>>;

/// Whether this CPU runs the kernels below (AVX-512F).
inline bool fp32_kernel_supported() {
#if FREEMO_HAVE_BF16_KERNELS
  static const bool supported = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") != 0;
  }();
  return supported;
#else
  return false;
#endif
}

/// Rows of A per packed panel (the micro-kernel's tile height).
inline constexpr std::size_t row_panel = 8;
/// The packed A of op(A) (M, K): ceil(M / 8) panels of K depths x 8 floats.
inline std::size_t row_panel_floats(std::size_t m, std::size_t k) {
  return (m + row_panel - 1) / row_panel * row_panel * k;
}

/// Columns of B per packed panel (three registers of 16) and depths per block of the micro-kernel.
inline constexpr std::size_t panel_width = 48;
inline constexpr std::size_t depth_block = 256;
inline constexpr std::size_t row_block = 128;
inline constexpr std::size_t column_block = 8 * panel_width;

/// The packed B of op(B) (K, N): ceil(N / 48) panels of K depths x 48 floats.
inline std::size_t panel_floats(std::size_t n, std::size_t k) {
  return (n + panel_width - 1) / panel_width * panel_width * k;
}

/// Per-thread buffers of the operands being packed, kept between calls (they only grow).
struct Scratch {
  Buffer a, panels;
};
inline Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

#if FREEMO_HAVE_BF16_KERNELS

#define FREEMO_F32_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512dq")))

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"

/// Row panels from A stored (rows, k) row-major (row stride ld): panel q holds, for each depth p, the values of rows
/// 8q .. 8q + 7 (zero past `rows`). Blocks of 8 rows x 16 depths are transposed in registers.
FREEMO_F32_TARGET inline void rows_from_rows(const float* src, std::size_t ld, std::size_t rows, std::size_t k,
                                             float* dst) {
  for (std::size_t r0 = 0; r0 < rows; r0 += row_panel) {
    float* panel = dst + r0 * k;
    const std::size_t n = std::min(row_panel, rows - r0);
    for (std::size_t c0 = 0; c0 < k; c0 += 16) {
      const std::size_t depths = std::min<std::size_t>(16, k - c0);
      const __mmask16 mask = bf16::kernel::first_lanes(depths);
      alignas(64) float block[row_panel][16];
      for (std::size_t i = 0; i < row_panel; ++i)
        _mm512_store_ps(block[i], i < n ? _mm512_maskz_loadu_ps(mask, src + (r0 + i) * ld + c0) : _mm512_setzero_ps());
      for (std::size_t q = 0; q < depths; ++q)
        for (std::size_t i = 0; i < row_panel; ++i) panel[(c0 + q) * row_panel + i] = block[i][q];
    }
  }
}

/// Row panels from A stored transposed, (k, rows) row-major (row stride ld): each depth's 8 values are consecutive
/// already. Blocks of 8 depths run across strips of 1024 rows, so the source is read 4 KiB of a row at a time (a
/// gradient of (batch x time) rows far apart would otherwise cost a TLB miss per 32 bytes).
FREEMO_F32_TARGET inline void rows_from_transposed(const float* src, std::size_t ld, std::size_t k, std::size_t rows,
                                                   float* dst) {
  constexpr std::size_t strip = 1024, depth_block = 8;
  for (std::size_t s0 = 0; s0 < rows; s0 += strip) {
    const std::size_t s1 = std::min(rows, s0 + strip);
    for (std::size_t p0 = 0; p0 < k; p0 += depth_block) {
      const std::size_t p1 = std::min(k, p0 + depth_block);
      for (std::size_t r0 = s0; r0 < s1; r0 += row_panel) {
        float* panel = dst + r0 * k;
        const auto mask = static_cast<__mmask8>(bf16::kernel::first_lanes(std::min(row_panel, rows - r0)));
        for (std::size_t p = p0; p < p1; ++p)
          _mm256_storeu_ps(panel + p * row_panel, _mm256_maskz_loadu_ps(mask, src + p * ld + r0));
      }
    }
  }
}

/// Panels from B stored (K, N) row-major (row stride ld). Eight source rows go to every panel before the next
/// eight, so each row is read whole while it is in the L1 cache.
FREEMO_F32_TARGET inline void panels_from_rows(const float* src, std::size_t ld, std::size_t k, std::size_t n,
                                               float* dst) {
  constexpr std::size_t depth_block = 8;
  for (std::size_t p0 = 0; p0 < k; p0 += depth_block) {
    const std::size_t p1 = std::min(k, p0 + depth_block);
    for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
      float* panel = dst + j0 * k;
      const std::size_t cols = std::min(panel_width, n - j0);
      if (cols == panel_width) {
        for (std::size_t p = p0; p < p1; ++p)
          for (std::size_t v = 0; v < panel_width; v += 16)
            _mm512_storeu_ps(panel + p * panel_width + v, _mm512_loadu_ps(src + p * ld + j0 + v));
        continue;
      }
      for (std::size_t p = p0; p < p1; ++p)
        for (std::size_t v = 0; v < panel_width; v += 16) {
          const __mmask16 mask = v < cols ? bf16::kernel::first_lanes(cols - v) : __mmask16{0};
          _mm512_storeu_ps(panel + p * panel_width + v, _mm512_maskz_loadu_ps(mask, src + p * ld + j0 + v));
        }
    }
  }
}

/// Panels from B stored transposed, (N, K) row-major (row stride ld): blocks of 16 columns x 16 depths transposed in
/// registers.
FREEMO_F32_TARGET inline void panels_from_transposed(const float* src, std::size_t ld, std::size_t k, std::size_t n,
                                                     float* dst) {
  __m512i w[16];
  for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
    float* panel = dst + j0 * k;
    for (std::size_t v = 0; v < panel_width; v += 16) {
      const std::size_t j = j0 + v;
      for (std::size_t c0 = 0; c0 < k; c0 += 16) {
        const __mmask16 mask = bf16::kernel::first_lanes(k - c0);
        for (std::size_t l = 0; l < 16; ++l)
          w[l] = j + l < n ? _mm512_castps_si512(_mm512_maskz_loadu_ps(mask, src + (j + l) * ld + c0))
                           : _mm512_setzero_si512();  // columns past N: zero
        bf16::kernel::transpose16(w);                 // w[q]: depth c0 + q of the 16 columns
        const std::size_t depths = std::min<std::size_t>(16, k - c0);
        for (std::size_t q = 0; q < depths; ++q) _mm512_storeu_si512(panel + (c0 + q) * panel_width + v, w[q]);
      }
    }
  }
}

namespace kernel {

/// C rows [0, MR) x columns [0, cols) (cols <= 48) (+)= one row panel block of A (depths [0, depth), 8 floats each)
/// x one panel block of B.
template <int MR>
FREEMO_F32_TARGET inline void tile(const float* a, const float* b, std::size_t depth, float* c, std::size_t ldc,
                                   std::size_t cols, bool accumulate) {
  __m512 acc[MR][3];
#pragma GCC unroll 8
  for (int i = 0; i < MR; ++i)
#pragma GCC unroll 3
    for (int v = 0; v < 3; ++v) acc[i][v] = _mm512_setzero_ps();
  for (std::size_t p = 0; p < depth; ++p) {
    const __m512 b0 = _mm512_loadu_ps(b + p * panel_width);
    const __m512 b1 = _mm512_loadu_ps(b + p * panel_width + 16);
    const __m512 b2 = _mm512_loadu_ps(b + p * panel_width + 32);
#pragma GCC unroll 8
    for (int i = 0; i < MR; ++i) {
      const __m512 av = _mm512_set1_ps(a[p * row_panel + i]);
      acc[i][0] = _mm512_fmadd_ps(av, b0, acc[i][0]);
      acc[i][1] = _mm512_fmadd_ps(av, b1, acc[i][1]);
      acc[i][2] = _mm512_fmadd_ps(av, b2, acc[i][2]);
    }
  }
  const __mmask16 masks[3] = {bf16::kernel::first_lanes(cols),
                              cols > 16 ? bf16::kernel::first_lanes(cols - 16) : __mmask16{0},
                              cols > 32 ? bf16::kernel::first_lanes(cols - 32) : __mmask16{0}};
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

/// The rows [0, m) with one panel block of B: `a` is the block (depths k0 ..) of the first row panel, panels
/// `panel_stride` floats apart; tiles of 8 rows, then one tile of the remaining 1 to 7.
FREEMO_F32_TARGET inline void panel_rows(std::size_t m, const float* a, std::size_t panel_stride, const float* b,
                                         std::size_t depth, float* c, std::size_t ldc, std::size_t cols,
                                         bool accumulate) {
  std::size_t i = 0;
  for (; i + 8 <= m; i += 8, a += panel_stride) tile<8>(a, b, depth, c + i * ldc, ldc, cols, accumulate);
  c += i * ldc;
  switch (m - i) {
    case 7: return tile<7>(a, b, depth, c, ldc, cols, accumulate);
    case 6: return tile<6>(a, b, depth, c, ldc, cols, accumulate);
    case 5: return tile<5>(a, b, depth, c, ldc, cols, accumulate);
    case 4: return tile<4>(a, b, depth, c, ldc, cols, accumulate);
    case 3: return tile<3>(a, b, depth, c, ldc, cols, accumulate);
    case 2: return tile<2>(a, b, depth, c, ldc, cols, accumulate);
    case 1: return tile<1>(a, b, depth, c, ldc, cols, accumulate);
    default: return;
  }
}

}  // namespace kernel

/// C (M, N) (+)= A (M, k) * B for A as row panels and B as column panels, both of k depths.
FREEMO_F32_TARGET inline void gemm_packed(std::size_t m, std::size_t n, std::size_t k, const float* a, const float* b,
                                          float* c, std::size_t ldc, bool accumulate) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    product_of_no_depth(m, n, c, ldc, accumulate);
    return;
  }
  // A block of C's rows (row_block rows) is finished over all depths before the next: its partial sums stay in the
  // L2 cache with the row block of A (row_block x depth_block floats, 128 KB) while the panels pass by.
  // Columns are taken column_block at a time, so the panels' depth block in use (column_block x depth_block) fits
  // the L2 cache too.
  for (std::size_t jb = 0; jb < n; jb += column_block)
    for (std::size_t i0 = 0; i0 < m; i0 += row_block)
      for (std::size_t k0 = 0; k0 < k; k0 += depth_block) {
        const std::size_t depth = std::min(k, k0 + depth_block) - k0;
        const bool add = accumulate || k0 > 0;
        for (std::size_t j0 = jb; j0 < std::min(n, jb + column_block); j0 += panel_width)
          kernel::panel_rows(std::min(row_block, m - i0), a + i0 * k + k0 * row_panel, row_panel * k,
                             b + j0 * k + k0 * panel_width, depth, c + i0 * ldc + j0, ldc,
                             std::min(panel_width, n - j0), add);
      }
}

#pragma GCC diagnostic pop

#else  // no x86-64 GCC/Clang: fp32_kernel_supported() is false and nothing below is reached

inline void rows_from_rows(const float*, std::size_t, std::size_t, std::size_t, float*) {}
inline void rows_from_transposed(const float*, std::size_t, std::size_t, std::size_t, float*) {}
inline void panels_from_rows(const float*, std::size_t, std::size_t, std::size_t, float*) {}
inline void panels_from_transposed(const float*, std::size_t, std::size_t, std::size_t, float*) {}
inline void gemm_packed(std::size_t, std::size_t, std::size_t, const float*, const float*, float*, std::size_t,
                        bool) {}

#endif

/// A as row panels: `rows` rows of depth k; `by_rows` when the depth runs along src's rows (src (rows, k)), else
/// along its columns (src (k, rows)). `ld` is src's row stride.
inline void pack_rows_operand(const float* src, std::size_t ld, bool by_rows, std::size_t rows, std::size_t k,
                              Buffer& dst) {
  if (dst.size() < row_panel_floats(rows, k)) dst.resize(row_panel_floats(rows, k));
  if (by_rows)
    rows_from_rows(src, ld, rows, k, dst.data());
  else
    rows_from_transposed(src, ld, k, rows, dst.data());
}

/// B as panels: op(B) (k, n); `transposed` when src is stored (n, k) (row stride ld), else (k, n).
inline void pack_panel_operand(const float* src, std::size_t ld, bool transposed, std::size_t k, std::size_t n,
                               Buffer& dst) {
  if (dst.size() < panel_floats(n, k)) dst.resize(panel_floats(n, k));
  if (transposed)
    panels_from_transposed(src, ld, k, n, dst.data());
  else
    panels_from_rows(src, ld, k, n, dst.data());
}

/// C (M, N) (+)= op(A) (M, K) * op(B) (K, N), all float row-major with row strides lda, ldb, ldc; op transposes the
/// stored matrix when its flag is set (A stored (K, M), B stored (N, K)).
inline void gemm(std::size_t m, std::size_t n, std::size_t k, const float* a, std::size_t lda, bool transpose_a,
                 const float* b, std::size_t ldb, bool transpose_b, float* c, std::size_t ldc, bool accumulate) {
  if (m == 0 || n == 0) return;
  Scratch& s = scratch();
  pack_rows_operand(a, lda, !transpose_a, m, k, s.a);
  pack_panel_operand(b, ldb, transpose_b, k, n, s.panels);
  gemm_packed(m, n, k, s.a.data(), s.panels.data(), c, ldc, accumulate);
}

/// C (M, N) (+)= op(A) (M, K) * B where B (K, N) is not stored: `fill(j0, cols, dst, ld)` writes its columns
/// [j0, j0 + cols) (cols <= 48) as K rows of row stride ld, which is the layout of one panel, so each block is written
/// straight into the panel it is multiplied from (bf16::gemm_generated_b). The same sums as gemm(), bit for bit.
template <class Fill>
inline void gemm_generated_b(std::size_t m, std::size_t n, std::size_t k, const float* a, std::size_t lda,
                             bool transpose_a, Fill&& fill, float* c, std::size_t ldc, bool accumulate) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    product_of_no_depth(m, n, c, ldc, accumulate);
    return;
  }
  Scratch& s = scratch();
  pack_rows_operand(a, lda, !transpose_a, m, k, s.a);
  if (s.panels.size() < panel_floats(panel_width, k)) s.panels.resize(panel_floats(panel_width, k));
  float* panel = s.panels.data();
  for (std::size_t j0 = 0; j0 < n; j0 += panel_width) {
    const std::size_t cols = std::min(panel_width, n - j0);
    fill(j0, cols, panel, panel_width);
    if (cols < panel_width)  // the kernel reads whole panels: the columns past N are zero, as pack_panel_operand's
      for (std::size_t p = 0; p < k; ++p)
        std::fill(panel + p * panel_width + cols, panel + (p + 1) * panel_width, 0.0f);
    gemm_packed(m, cols, k, s.a.data(), panel, c + j0, ldc, accumulate);
  }
}

/// A weight packed once and multiplied by many left-hand sides: out (B, M) += in (B, D) * L^T (the per-step
/// products of a recurrent layer), the counterpart of bf16::Bf16Weight.
class Fp32Weight {
 public:
  /// L = W, with W (M, D) row-major: products out += in W^T.
  void pack_rows(const float* w, std::size_t m, std::size_t d) {
    m_ = m;
    d_ = d;
    pack_panel_operand(w, d, true, d, m, packed_);
  }
  /// L = W^T, with W (D, M) row-major: products out += in W.
  void pack_cols(const float* w, std::size_t d, std::size_t m) {
    m_ = m;
    d_ = d;
    pack_panel_operand(w, m, false, d, m, packed_);
  }
  std::size_t rows() const { return m_; }
  std::size_t depth() const { return d_; }

  /// out (B, M) += in (B, D) * L^T; rows of in and out in_stride and out_stride apart.
  void multiply_add(const float* in, std::size_t in_stride, std::size_t batch, float* out,
                    std::size_t out_stride) const {
    if (batch == 0 || m_ == 0) return;
    Buffer& a = scratch().a;
    pack_rows_operand(in, in_stride, true, batch, d_, a);
    gemm_packed(batch, m_, d_, a.data(), packed_.data(), out, out_stride, true);
  }

 private:
  Buffer packed_;
  std::size_t m_ = 0, d_ = 0;
};

}  // namespace freemo::nn::detail::f32

#ifdef FREEMO_F32_DIAGNOSTICS_PUSHED
#pragma GCC diagnostic pop
#undef FREEMO_F32_DIAGNOSTICS_PUSHED
#endif
