// ReflectionPad1d<Left, Right>: mirror padding of the length axis of (batch, channels, length), as
// torch.nn.ReflectionPad1d (the edge is not repeated: x[-1] = x[1]). Also PadMode, shared with Conv1d.
// FreeMo: Audio2Pose's encoder and decoder pad with ReflectionPad1d(2) and (3) before each Conv1d
// (Oct-2021 nets/audio2pose.py).
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>

#include "freemo/nn/layer.hpp"

namespace freemo::nn {

/// How Conv1d fills the positions outside its input: torch's padding_mode 'zeros' or 'reflect'.
enum class PadMode { zeros, reflect };

namespace detail {
inline const char* pad_mode_name(PadMode m) { return m == PadMode::reflect ? "reflect" : "zeros"; }

/// The input index a padded position `pos` reads under reflection, for -length < pos < 2 * length - 1.
inline std::ptrdiff_t reflect_index(std::ptrdiff_t pos, std::ptrdiff_t length) {
  if (pos < 0) return -pos;
  if (pos >= length) return 2 * (length - 1) - pos;
  return pos;
}

/// Throws the usual shape_error unless `x` is (batch, channels, length) with `channels` (0 = any). Checks first
/// without allocating, so a correct call costs no heap memory.
template <class T, class Name>
void require_bcl(Name name, const Tensor<T>& x, std::size_t channels, const char* what = "input") {
  if (x.dimension() == 3 && (channels == 0 || x.shape()[1] == channels)) return;
  require_shape(name(), what, x, {0, channels, 0});
}

/// Gives `t` the shape (a, b, c) without allocating when it already has it.
template <class T>
void ensure_bcl(Tensor<T>& t, std::size_t a, std::size_t b, std::size_t c) {
  if (t.dimension() == 3 && t.shape()[0] == a && t.shape()[1] == b && t.shape()[2] == c) return;
  ensure_shape(t, Shape{a, b, c});
}

/// True when `a` and `b` have the same shape (no allocation).
template <class T>
bool same_shape(const Tensor<T>& a, const Tensor<T>& b) {
  return a.dimension() == b.dimension() && std::equal(a.shape().begin(), a.shape().end(), b.shape().begin());
}
}  // namespace detail

template <std::size_t Left, std::size_t Right = Left, class T = float>
struct ReflectionPad1d {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static constexpr std::size_t left = Left;
  static constexpr std::size_t right = Right;

  static const std::string& type_name() {
    static const std::string name = [] {
      return "ReflectionPad1d<" + std::to_string(Left) + (Left == Right ? std::string() : "," + std::to_string(Right)) +
             ">";
    }();
    return name;
  }

  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    detail::require_bcl(type_name, x, 0);
    const std::size_t B = x.shape()[0], C = x.shape()[1], L = x.shape()[2];
    check_length(x);
    const std::size_t Lo = L + Left + Right;
    detail::ensure_bcl(y, B, C, Lo);
    const auto sL = static_cast<std::ptrdiff_t>(L);
    for (std::size_t r = 0; r < B * C; ++r) {
      const T* src = x.data() + r * L;
      T* dst = y.data() + r * Lo;
      for (std::size_t j = 0; j < Left; ++j)
        dst[j] = src[detail::reflect_index(static_cast<std::ptrdiff_t>(j) - static_cast<std::ptrdiff_t>(Left), sL)];
      for (std::size_t i = 0; i < L; ++i) dst[Left + i] = src[i];  // the row itself
      for (std::size_t j = Left + L; j < Lo; ++j)
        dst[j] = src[detail::reflect_index(static_cast<std::ptrdiff_t>(j) - static_cast<std::ptrdiff_t>(Left), sL)];
    }
  }

  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    if (!gx) return;
    if (!detail::same_shape(gy, y)) require_same_shape(type_name(), "output gradient", gy, "output", y);
    const std::size_t L = x.shape()[2], Lo = L + Left + Right, rows = x.shape()[0] * x.shape()[1];
    ensure_shape_like(*gx, x);
    const auto sL = static_cast<std::ptrdiff_t>(L);
    for (std::size_t r = 0; r < rows; ++r) {
      const T* g = gy.data() + r * Lo;
      T* dst = gx->data() + r * L;
      for (std::size_t i = 0; i < L; ++i) dst[i] = T(0);
      for (std::size_t j = 0; j < Lo; ++j)
        dst[detail::reflect_index(static_cast<std::ptrdiff_t>(j) - static_cast<std::ptrdiff_t>(Left), sL)] += g[j];
    }
  }

 private:
  static void check_length(const Tensor<T>& x) {
    const std::size_t L = x.shape()[2];
    if (Left >= L || Right >= L)
      throw shape_error(type_name() + ": input has shape " + shape_string(x.shape()) +
                        ", but reflection padding needs a length greater than " +
                        std::to_string(Left > Right ? Left : Right));
  }
};

}  // namespace freemo::nn
