// AvgPool1d<K, Stride, Padding>: average pooling of the length axis of (batch, channels, length), as
// torch.nn.AvgPool1d with count_include_pad=True and ceil_mode=False, so every window divides by K (zero padding
// counts). Output length (length + 2 Padding - K) / Stride + 1.
// FreeMo: Audio2Pose's encoder halves the length with AvgPool1d(2, 2) after each convolution
// (Oct-2021 nets/audio2pose.py).
#pragma once

#include <cstddef>
#include <string>

#include "freemo/nn/layer.hpp"
#include "freemo/nn/pad.hpp"

namespace freemo::nn {

template <std::size_t K, std::size_t Stride = K, std::size_t Padding = 0, class T = float>
struct AvgPool1d {
  static_assert(K > 0 && Stride > 0, "freemo::nn::AvgPool1d: K and Stride must be positive");
  static_assert(2 * Padding <= K, "freemo::nn::AvgPool1d: Padding must be at most half the kernel size (as torch)");
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static constexpr std::size_t kernel_size = K;
  static constexpr std::size_t stride = Stride;
  static constexpr std::size_t padding = Padding;

  static constexpr std::size_t output_length(std::size_t length) { return (length + 2 * Padding - K) / Stride + 1; }

  static const std::string& type_name() {
    static const std::string name = [] {
      std::string s = "AvgPool1d<" + std::to_string(K);
      if (Stride != K || Padding != 0) s += "," + std::to_string(Stride);
      if (Padding != 0) s += "," + std::to_string(Padding);
      return s + ">";
    }();
    return name;
  }

  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    check_input(x);
    const std::size_t B = x.shape()[0], C = x.shape()[1], L = x.shape()[2], Lo = output_length(L);
    detail::ensure_bcl(y, B, C, Lo);
    const T inv = T(1) / T(K);
    for (std::size_t r = 0; r < B * C; ++r) {
      const T* src = x.data() + r * L;
      T* dst = y.data() + r * Lo;
      if constexpr (Padding == 0) {  // every window inside the row: K values from t * Stride, summed in order
        for (std::size_t t = 0; t < Lo; ++t) {
          const T* w = src + t * Stride;
          T s = T(0);
          for (std::size_t i = 0; i < K; ++i) s += w[i];
          dst[t] = s * inv;
        }
      } else {
        for (std::size_t t = 0; t < Lo; ++t) {
          std::size_t lo = 0, hi = 0;
          window(t, L, lo, hi);
          T s = T(0);
          for (std::size_t i = lo; i < hi; ++i) s += src[i];
          dst[t] = s * inv;
        }
      }
    }
  }

  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    if (!gx) return;
    if (!detail::same_shape(gy, y)) require_same_shape(type_name(), "output gradient", gy, "output", y);
    check_input(x);
    const std::size_t L = x.shape()[2], Lo = output_length(L), rows = x.shape()[0] * x.shape()[1];
    ensure_shape_like(*gx, x);
    const T inv = T(1) / T(K);
    for (std::size_t r = 0; r < rows; ++r) {
      const T* g = gy.data() + r * Lo;
      T* dst = gx->data() + r * L;
      for (std::size_t i = 0; i < L; ++i) dst[i] = T(0);
      for (std::size_t t = 0; t < Lo; ++t) {
        std::size_t lo = 0, hi = 0;
        window(t, L, lo, hi);
        const T v = g[t] * inv;
        for (std::size_t i = lo; i < hi; ++i) dst[i] += v;
      }
    }
  }

 private:
  static void check_input(const Tensor<T>& x) {
    detail::require_bcl(type_name, x, 0);
    if (x.shape()[2] + 2 * Padding < K)
      throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) +
                        ", shorter (with padding) than the kernel of " + std::to_string(K));
  }

  /// The input elements [lo, hi) inside window t (the rest of the window is zero padding).
  static void window(std::size_t t, std::size_t L, std::size_t& lo, std::size_t& hi) {
    const std::size_t start = t * Stride;  // in padded coordinates
    lo = start > Padding ? start - Padding : 0;
    hi = start + K > Padding ? start + K - Padding : 0;
    if (hi > L) hi = L;
    if (lo > hi) lo = hi;
  }
};

}  // namespace freemo::nn
