// Small helpers the model policies share: compile-time parameter offsets of a list of parts, calls of an nn layer
// at an offset, and the (B, C, T) <-> (T, B, C) and column concatenation shuffles of the FreeMo networks
// (the official code permutes motion chunks to time-major before its recurrent layers, Oct-2021 nets/Core.py).
#pragma once

#include <array>
#include <cstddef>
#include <string>

#include "freemo/core/tensor.hpp"
#include "freemo/nn/layer.hpp"

namespace freemo::model::detail {

/// Exclusive prefix sums of the parameter counts of `Ps...`: where each part's parameters start.
template <class... Ps>
constexpr std::array<std::size_t, sizeof...(Ps)> offsets() {
  std::array<std::size_t, sizeof...(Ps)> counts{nn::parameter_count_v<Ps>...};
  std::array<std::size_t, sizeof...(Ps)> out{};
  std::size_t acc = 0;
  for (std::size_t i = 0; i < sizeof...(Ps); ++i) {
    out[i] = acc;
    acc += counts[i];
  }
  return out;
}

/// Exclusive prefix sums of the buffer (running statistics) counts of `Ps...`.
template <class... Ps>
constexpr std::array<std::size_t, sizeof...(Ps)> buffer_offsets() {
  std::array<std::size_t, sizeof...(Ps)> counts{nn::buffer_count_v<Ps>...};
  std::array<std::size_t, sizeof...(Ps)> out{};
  std::size_t acc = 0;
  for (std::size_t i = 0; i < sizeof...(Ps); ++i) {
    out[i] = acc;
    acc += counts[i];
  }
  return out;
}

/// Names and initialises one member at `offset` (and its buffers at `buffer_offset`) under `name`.
template <class L>
void describe_at(const L& layer, ParameterTable& table, const Scope& scope, const char* name, std::size_t offset,
                 std::size_t buffer_offset = 0) {
  nn::describe_layer(layer, table, scope.child(name, offset, buffer_offset));
}
template <class L, class T>
void initialize_at(const L& layer, T* params, Rng& rng, std::size_t offset, T* buffers = nullptr,
                   std::size_t buffer_offset = 0) {
  nn::initialize_layer(layer, params + offset, buffers ? buffers + buffer_offset : nullptr, rng);
}

/// (B, C, T) -> (T, B, C).
template <class T>
void to_time_major(const Tensor<T>& x, Tensor<T>& y) {
  const std::size_t B = x.shape()[0], C = x.shape()[1], L = x.shape()[2];
  ensure_shape(y, {L, B, C});
  const T* s = x.data();
  T* d = y.data();
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t c = 0; c < C; ++c)
      for (std::size_t t = 0; t < L; ++t) d[(t * B + b) * C + c] = s[(b * C + c) * L + t];
}

/// (T, B, C) -> (B, C, T).
template <class T>
void to_batch_major(const Tensor<T>& x, Tensor<T>& y) {
  const std::size_t L = x.shape()[0], B = x.shape()[1], C = x.shape()[2];
  ensure_shape(y, {B, C, L});
  const T* s = x.data();
  T* d = y.data();
  for (std::size_t t = 0; t < L; ++t)
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t c = 0; c < C; ++c) d[(b * C + c) * L + t] = s[(t * B + b) * C + c];
}

/// out (B, n + m) = [a (B, n) | b (B, m)].
template <class T>
void concat_columns(const Tensor<T>& a, const Tensor<T>& b, Tensor<T>& out) {
  const std::size_t B = a.shape()[0], n = a.shape()[1], m = b.shape()[1];
  ensure_shape(out, {B, n + m});
  auto O = as_matrix(out);
  O.leftCols(static_cast<Eigen::Index>(n)) = as_matrix(a);
  O.rightCols(static_cast<Eigen::Index>(m)) = as_matrix(b);
}

/// out (B, cols) = x[:, first : first + cols].
template <class T>
void take_columns(const Tensor<T>& x, std::size_t first, std::size_t cols, Tensor<T>& out) {
  ensure_shape(out, {x.shape()[0], cols});
  as_matrix(out) = as_matrix(x).middleCols(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(cols));
}

/// Whether `t` holds values (an empty gradient, default-constructed, stands for zeros).
template <class T>
bool holds_values(const Tensor<T>& t) {
  return t.dimension() != 0 && t.size() != 0;
}

/// A tensor of `shape` that is `g` when given, zeros when `g` is empty (the convention for absent gradients).
template <class T>
const Tensor<T>& or_zeros(const Tensor<T>& g, const Shape& shape, Tensor<T>& scratch) {
  if (g.dimension() != 0 && g.size() != 0 && shape_of(g) == shape) return g;
  if (g.dimension() != 0 && g.size() != 0)
    throw shape_error("freemo model: gradient of shape " + shape_string(g.shape()) + ", expected " +
                      shape_string(shape));
  scratch = Tensor<T>::from_shape(shape);
  scratch.fill(T(0));
  return scratch;
}

}  // namespace freemo::model::detail
