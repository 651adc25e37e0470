// Conv1d<In, Out, K, Stride, Padding, Mode>: torch.nn.Conv1d with dilation 1, groups 1 and padding_mode 'zeros' or
// 'reflect', on (batch, In, length) -> (batch, Out, (length + 2 Padding - K) / Stride + 1).
// Computed as im2col of the whole batch and ONE matrix product, W (Out, In*K) x cols (In*K, batch*Lout), so large
// batches run at GEMM speed. On the kit's kernels the forward product unfolds the input 48 columns at a time
// straight into the block it multiplies (product_generated_b), so the unfolded input (In*K times the input's size)
// is only written out when a backward needs it, by that backward; the workspace keeps its buffers, so repeated calls
// of the same size allocate nothing.
// FreeMo: SeqTranslator1D / ConvNormRelu (src/nets/layers.py L21-136, L894-932) and Audio2Pose
// (Oct-2021 nets/audio2pose.py).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "freemo/nn/flops.hpp"
#include "freemo/nn/init.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/pad.hpp"
#include "freemo/nn/products.hpp"

namespace freemo::nn {

template <std::size_t In, std::size_t Out, std::size_t K, std::size_t Stride = 1, std::size_t Padding = 0,
          PadMode Mode = PadMode::zeros, class T = float, bool Bias = true>
struct Conv1d {
  static_assert(In > 0 && Out > 0 && K > 0, "freemo::nn::Conv1d: In, Out and K must be positive");
  static_assert(Stride > 0, "freemo::nn::Conv1d: Stride must be positive");
  using scalar_type = T;
  static constexpr std::size_t in_channels = In;
  static constexpr std::size_t out_channels = Out;
  static constexpr std::size_t kernel_size = K;
  static constexpr std::size_t stride = Stride;
  static constexpr std::size_t padding = Padding;
  static constexpr PadMode padding_mode = Mode;
  static constexpr std::size_t weight_offset = 0;
  static constexpr std::size_t bias_offset = Out * In * K;
  static constexpr std::size_t parameter_count = Out * In * K + (Bias ? Out : 0);

  struct workspace_type {
    AlignedVector<T> cols;   ///< (In*K, batch*Lout) row-major: the input gathered under every kernel tap
    AlignedVector<T> out;    ///< (Out, batch*Lout): the product in forward, the gathered output gradient in backward
    AlignedVector<T> gcols;  ///< (In*K, batch*Lout): gradient of cols
    std::size_t batch = 0, length = 0;  ///< input sizes of the last forward
    bool filled = false;                ///< a forward has run (its sizes above)
    bool cols_ready = false;            ///< cols holds that forward's unfolded input (else backward unfolds it)
  };

  /// Output length for an input of `length` (which must satisfy length + 2 Padding >= K).
  static constexpr std::size_t output_length(std::size_t length) { return (length + 2 * Padding - K) / Stride + 1; }

  static const std::string& type_name() {
    static const std::string name = [] {
      const bool reflect = Mode == PadMode::reflect;
      std::string s = "Conv1d<" + std::to_string(In) + "," + std::to_string(Out) + "," + std::to_string(K);
      if (Stride != 1 || Padding != 0 || reflect) s += "," + std::to_string(Stride);
      if (Padding != 0 || reflect) s += "," + std::to_string(Padding);
      if (reflect) s += std::string(",") + detail::pad_mode_name(Mode);
      if (!Bias) s += ",nobias";
      return s + ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    scope.add_parameter(table, "weight", {Out, In, K}, weight_offset);
    if constexpr (Bias) scope.add_parameter(table, "bias", {Out}, bias_offset);
  }

  /// torch's reset_parameters: kaiming_uniform_(a=sqrt(5)) and U(+-1/sqrt(fan_in)) with fan_in = In * K.
  void initialize(T* params, T*, Rng& rng) const {
    kaiming_uniform_default(params + weight_offset, Out * In * K, In * K, rng);
    if constexpr (Bias) bias_uniform_default(params + bias_offset, Out, In * K, rng);
  }

  void forward(const Context&, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    check_input(x);
    const std::size_t B = x.shape()[0], L = x.shape()[2], Lo = output_length(L), N = B * Lo;
    count_flops(2 * static_cast<std::uint64_t>(N) * Out * In * K);  // flops.hpp
    ws.batch = B;
    ws.length = L;
    ws.filled = true;

    detail::ensure_bcl(y, B, Out, Lo);
    if (B != 1) ws.out.resize(Out * N);
    T* r = B == 1 ? y.data() : ws.out.data();  // one batch item: the product already has y's layout
    auto R = matrix_at(r, Out, N);
    const T* xp = x.data();
    const auto unfold = [xp, B, L, Lo](std::size_t j0, std::size_t cols, T* dst, std::size_t ld) {
      im2col_columns(xp, B, L, Lo, j0, cols, dst, ld);
    };
    ws.cols_ready = detail::product_generated_b(R, matrix_at(w.params + weight_offset, Out, In * K), unfold, ws.cols,
                                                false, detail::WeightOperand::a);

    const T* bias = Bias ? w.params + bias_offset : nullptr;
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t o = 0; o < Out; ++o) {
        const T* src = r + o * N + b * Lo;
        T* dst = y.data() + (b * Out + o) * Lo;
        const T add = bias ? bias[o] : T(0);
        for (std::size_t t = 0; t < Lo; ++t) dst[t] = src[t] + add;
      }
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (!detail::same_shape(gy, y)) require_same_shape(type_name(), "output gradient", gy, "output", y);
    check_input(x);
    const std::size_t B = x.shape()[0], L = x.shape()[2], Lo = output_length(L), N = B * Lo;
    if (!ws.filled || ws.batch != B || ws.length != L || gy.dimension() != 3 || gy.shape()[0] != B ||
        gy.shape()[1] != Out || gy.shape()[2] != Lo)
      throw value_error(type_name() + ": backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));

    if (!ws.cols_ready) {  // the forward multiplied the unfolded input block by block without keeping it
      ws.cols.resize(In * K * N);
      im2col(x.data(), B, L, Lo, ws.cols.data());
      ws.cols_ready = true;
    }

    // The output gradient in the product's layout (Out, batch*Lout).
    const T* g = gy.data();
    if (B != 1) {
      ws.out.resize(Out * N);
      for (std::size_t b = 0; b < B; ++b)
        for (std::size_t o = 0; o < Out; ++o) {
          const T* src = gy.data() + (b * Out + o) * Lo;
          T* dst = ws.out.data() + o * N + b * Lo;
          for (std::size_t t = 0; t < Lo; ++t) dst[t] = src[t];
        }
      g = ws.out.data();
    }
    const auto G = matrix_at(g, Out, N);
    detail::product<detail::Op::none, detail::Op::transpose>(matrix_at(grads + weight_offset, Out, In * K), G,
                                                             matrix_at(ws.cols.data(), In * K, N), true);
    if constexpr (Bias) vector_at(grads + bias_offset, Out) += G.rowwise().sum();
    if (!gx) return;

    ws.gcols.resize(In * K * N);
    detail::product<detail::Op::transpose, detail::Op::none>(matrix_at(ws.gcols.data(), In * K, N),
                                                             matrix_at(w.params + weight_offset, Out, In * K), G, false,
                                                             detail::WeightOperand::a);
    ensure_shape_like(*gx, x);
    col2im(ws.gcols.data(), B, L, Lo, gx->data());
  }

 private:
  static void check_input(const Tensor<T>& x) {
    detail::require_bcl(type_name, x, In);
    const std::size_t L = x.shape()[2];
    if (L + 2 * Padding < K)
      throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) + ", but its length plus " +
                        "2 * padding (" + std::to_string(L + 2 * Padding) + ") is shorter than the kernel (" +
                        std::to_string(K) + ")");
    if (Mode == PadMode::reflect && Padding >= L)
      throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) +
                        ", but reflect padding of " + std::to_string(Padding) + " needs a length greater than " +
                        std::to_string(Padding));
  }

  /// Outputs t in [first, last) read inside the input under kernel tap k; the others read the padding.
  static void interior(std::size_t k, std::size_t L, std::size_t Lo, std::size_t& first, std::size_t& last) {
    // position read by output t: t * Stride + k - Padding
    first = k >= Padding ? 0 : (Padding - k + Stride - 1) / Stride;
    last = L + Padding > k ? (L + Padding - k + Stride - 1) / Stride : 0;
    if (first > Lo) first = Lo;
    if (last < first) last = first;
    if (last > Lo) last = Lo;
  }

  static std::ptrdiff_t position(std::size_t t, std::size_t k) {
    return static_cast<std::ptrdiff_t>(t * Stride + k) - static_cast<std::ptrdiff_t>(Padding);
  }

  /// cols[(c*K + k), b*Lo + t] = padded x[b, c, t*Stride + k - Padding].
  static void im2col(const T* x, std::size_t B, std::size_t L, std::size_t Lo, T* cols) {
    im2col_columns(x, B, L, Lo, 0, B * Lo, cols, B * Lo);
  }

  /// The columns [j0, j0 + count) of im2col's matrix, into `dst` with row stride ld: dst[(c*K + k) * ld + n - j0].
  static void im2col_columns(const T* x, std::size_t B, std::size_t L, std::size_t Lo, std::size_t j0,
                             std::size_t count, T* dst, std::size_t ld) {
    if (count == 0) return;
    const std::size_t j1 = j0 + count;
    const auto sL = static_cast<std::ptrdiff_t>(L);
    for (std::size_t k = 0; k < K; ++k) {
      std::size_t first = 0, last = 0;
      interior(k, L, Lo, first, last);
      for (std::size_t c = 0; c < In; ++c) {
        T* row = dst + (c * K + k) * ld;
        for (std::size_t b = j0 / Lo; b < B && b * Lo < j1; ++b) {
          // this item's outputs t in [t0, t1) are the columns b*Lo + t of the block
          const std::size_t t0 = std::max(j0, b * Lo) - b * Lo, t1 = std::min(j1, (b + 1) * Lo) - b * Lo;
          const T* src = x + (b * In + c) * L;
          T* out = row + (b * Lo + t0 - j0);  // out[t - t0]
          const std::size_t in0 = std::clamp(first, t0, t1), in1 = std::clamp(last, in0, t1);
          for (std::size_t t = t0; t < in0; ++t)
            out[t - t0] = Mode == PadMode::reflect ? src[detail::reflect_index(position(t, k), sL)] : T(0);
          if constexpr (Stride == 1) {
            // rows are short (tens of values): memcpy beats the set-up of a vectorised loop
            if (in1 > in0) std::memcpy(out + (in0 - t0), src + (in0 + k - Padding), (in1 - in0) * sizeof(T));
          } else {
            for (std::size_t t = in0; t < in1; ++t) out[t - t0] = src[t * Stride + k - Padding];
          }
          for (std::size_t t = in1; t < t1; ++t)
            out[t - t0] = Mode == PadMode::reflect ? src[detail::reflect_index(position(t, k), sL)] : T(0);
        }
      }
    }
  }

  /// The adjoint of im2col: gx = 0, then every column entry is added back to the input element it was read from
  /// (reflected positions fold onto their mirror image; zero padding drops).
  static void col2im(const T* gcols, std::size_t B, std::size_t L, std::size_t Lo, T* gx) {
    const std::size_t N = B * Lo;
    const auto sL = static_cast<std::ptrdiff_t>(L);
    for (std::size_t i = 0; i < B * In * L; ++i) gx[i] = T(0);
    for (std::size_t k = 0; k < K; ++k) {
      std::size_t first = 0, last = 0;
      interior(k, L, Lo, first, last);
      for (std::size_t c = 0; c < In; ++c) {
        const T* row = gcols + (c * K + k) * N;
        for (std::size_t b = 0; b < B; ++b) {
          T* dst = gx + (b * In + c) * L;
          const T* src = row + b * Lo;
          if constexpr (Stride == 1) {
            T* d = dst + (first < last ? first + k - Padding : 0);
            for (std::size_t t = first; t < last; ++t) d[t - first] += src[t];
          } else {
            for (std::size_t t = first; t < last; ++t) dst[t * Stride + k - Padding] += src[t];
          }
          if constexpr (Mode == PadMode::reflect) {
            for (std::size_t t = 0; t < first; ++t) dst[detail::reflect_index(position(t, k), sL)] += src[t];
            for (std::size_t t = last; t < Lo; ++t) dst[detail::reflect_index(position(t, k), sL)] += src[t];
          }
        }
      }
    }
  }
};

}  // namespace freemo::nn
