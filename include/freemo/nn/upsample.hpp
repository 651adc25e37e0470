// Upsample1d<Factor, Size>: nearest-neighbour upsampling of the length axis of (batch, channels, length), as
// torch.nn.Upsample(scale_factor=Factor) or torch.nn.Upsample(size=Size) with mode 'nearest'.
//   Factor != 0: output length L * Factor, output t reads t / Factor.
//   Size != 0:   output length Size, output t reads min(floor(t * s), L - 1) with s = float(L) / Size computed in
//                single precision, exactly PyTorch 1.13's upsample_nearest1d for a given output size (so awkward
//                ratios such as 40 -> 25 pick the same elements).
// FreeMo: Audio2Pose's decoder uses Upsample(scale_factor=2) twice, then Upsample(size=25) (Oct-2021
// nets/audio2pose.py).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "freemo/nn/layer.hpp"
#include "freemo/nn/pad.hpp"

namespace freemo::nn {

template <std::size_t Factor, std::size_t Size = 0, class T = float>
struct Upsample1d {
  static_assert((Factor == 0) != (Size == 0),
                "freemo::nn::Upsample1d: give exactly one of Factor (scale factor) and Size (output length)");
  using scalar_type = T;
  static constexpr std::size_t factor = Factor;
  static constexpr std::size_t size = Size;

  struct workspace_type {
    std::vector<std::size_t> source;  ///< input index read by each output position
  };

  static constexpr std::size_t output_length(std::size_t length) { return Factor ? length * Factor : Size; }

  static const std::string& type_name() {
    static const std::string name = [] {
      return "Upsample1d<" + std::to_string(Factor) + (Size ? "," + std::to_string(Size) : std::string()) + ">";
    }();
    return name;
  }

  /// The input index that output position `dst` copies, for an input of `length` elements.
  static std::size_t source_index(std::size_t dst, std::size_t length) {
    if constexpr (Factor != 0) {
      return dst / Factor;
    } else {
      const float scale = static_cast<float>(length) / static_cast<float>(Size);
      const auto src = static_cast<std::int64_t>(std::floor(static_cast<float>(dst) * scale));
      const auto last = static_cast<std::int64_t>(length) - 1;
      return static_cast<std::size_t>(src < last ? src : last);
    }
  }

  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    detail::require_bcl(type_name, x, 0);
    const std::size_t B = x.shape()[0], C = x.shape()[1], L = x.shape()[2], Lo = output_length(L);
    if (L == 0) throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) + ", an empty length");
    ws.source.resize(Lo);
    for (std::size_t t = 0; t < Lo; ++t) ws.source[t] = source_index(t, L);
    detail::ensure_bcl(y, B, C, Lo);
    for (std::size_t r = 0; r < B * C; ++r) {
      const T* src = x.data() + r * L;
      T* dst = y.data() + r * Lo;
      for (std::size_t t = 0; t < Lo; ++t) dst[t] = src[ws.source[t]];
    }
  }

  /// Each input element receives the sum of the gradients of every output that copied it.
  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type&) const {
    if (!gx) return;
    if (!detail::same_shape(gy, y)) require_same_shape(type_name(), "output gradient", gy, "output", y);
    detail::require_bcl(type_name, x, 0);
    const std::size_t L = x.shape()[2], Lo = output_length(L), rows = x.shape()[0] * x.shape()[1];
    if (gy.shape()[2] != Lo) require_shape(type_name(), "output gradient", gy, {x.shape()[0], x.shape()[1], Lo});
    ensure_shape_like(*gx, x);
    for (std::size_t r = 0; r < rows; ++r) {
      const T* g = gy.data() + r * Lo;
      T* dst = gx->data() + r * L;
      for (std::size_t i = 0; i < L; ++i) dst[i] = T(0);
      for (std::size_t t = 0; t < Lo; ++t) dst[source_index(t, L)] += g[t];
    }
  }
};

/// Upsample by an integer factor: torch.nn.Upsample(scale_factor=F), mode 'nearest'.
template <std::size_t F, class T = float>
using UpsampleBy = Upsample1d<F, 0, T>;

/// Upsample to a fixed length: torch.nn.Upsample(size=S), mode 'nearest'.
template <std::size_t S, class T = float>
using UpsampleTo = Upsample1d<0, S, T>;

}  // namespace freemo::nn
