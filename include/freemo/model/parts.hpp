// Small helpers the model policies share: compile-time parameter offsets of a list of parts, calls of an nn layer
// at an offset, and the (B, C, T) <-> (T, B, C) and column concatenation shuffles of the FreeMo networks
// (the official code permutes motion chunks to time-major before its recurrent layers, Oct-2021 nets/Core.py).
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <initializer_list>
#include <string>
#include <utility>

#include "freemo/core/tensor.hpp"
#include "freemo/core/traits.hpp"
#include "freemo/nn/layer.hpp"

namespace freemo::model::detail {

/// Where each part's parameters start (the parameter counts of `Ps...`, summed before it).
template <class... Ps>
constexpr std::array<std::size_t, sizeof...(Ps)> offsets() {
  return freemo::exclusive_prefix_sums<sizeof...(Ps)>({nn::parameter_count_v<Ps>...});
}

/// Where each part's buffers (running statistics) start.
template <class... Ps>
constexpr std::array<std::size_t, sizeof...(Ps)> buffer_offsets() {
  return freemo::exclusive_prefix_sums<sizeof...(Ps)>({nn::buffer_count_v<Ps>...});
}

/// A member's name as a template argument (a string literal).
template <std::size_t N>
struct MemberName {
  char text[N];
  constexpr MemberName(const char (&s)[N]) {  // NOLINT: implicit, so Member<"rnn", ...> reads as it is written
    for (std::size_t i = 0; i < N; ++i) text[i] = s[i];
  }
};

template <class P>
struct member_pointer_traits;
template <class Owner, class M>
struct member_pointer_traits<M Owner::*> {
  using type = M;
};

/// One named part of a composite policy: Member<"rnn", &MyEncoder::rnn>.
template <MemberName Name, auto Pointer>
struct Member {
  using type = typename member_pointer_traits<decltype(Pointer)>::type;
  static constexpr const char* name = Name.text;
  static constexpr auto pointer = Pointer;
};

/// The parts of a composite policy, declared once in order: their parameter and buffer offsets and counts, and
/// describe / initialize over all of them (names "<member>.<its own names>", PyTorch's state_dict order). A policy
/// lists its members after declaring them:
///   Rnn rnn{};  Fc fc{};
///   using members = detail::Members<detail::Member<"rnn", &MyEncoder::rnn>, detail::Member<"fc", &MyEncoder::fc>>;
///   static constexpr auto off = members::param_offsets;  // members::parameter_count, buffer_offsets, buffer_count
///   void describe(ParameterTable& t, const Scope& s) const { members::describe(*this, t, s); }
///   void initialize(T* p, T* b, Rng& rng) const { members::initialize(*this, p, b, rng); }
template <class... Ms>
struct Members {
  static constexpr std::size_t size = sizeof...(Ms);
  static constexpr auto param_offsets = offsets<typename Ms::type...>();
  static constexpr auto buffer_offsets = detail::buffer_offsets<typename Ms::type...>();
  static constexpr std::size_t parameter_count = (std::size_t{0} + ... + nn::parameter_count_v<typename Ms::type>);
  static constexpr std::size_t buffer_count = (std::size_t{0} + ... + nn::buffer_count_v<typename Ms::type>);

  template <class Owner>
  static void describe(const Owner& owner, ParameterTable& table, const Scope& scope) {
    describe_each(owner, table, scope, std::index_sequence_for<Ms...>{});
  }
  /// In member order, so the random draws are those of the members' own initialisations one after another.
  template <class Owner, class T>
  static void initialize(const Owner& owner, T* params, T* buffers, Rng& rng) {
    initialize_each(owner, params, buffers, rng, std::index_sequence_for<Ms...>{});
  }

 private:
  template <class Owner, std::size_t... I>
  static void describe_each(const Owner& owner, ParameterTable& table, const Scope& scope,
                            std::index_sequence<I...>) {
    (nn::describe_layer(owner.*(Ms::pointer), table, scope.child(Ms::name, param_offsets[I], buffer_offsets[I])),
     ...);
  }
  template <class Owner, class T, std::size_t... I>
  static void initialize_each(const Owner& owner, T* params, T* buffers, Rng& rng, std::index_sequence<I...>) {
    (nn::initialize_layer(owner.*(Ms::pointer), params + param_offsets[I],
                          buffers ? buffers + buffer_offsets[I] : static_cast<T*>(nullptr), rng),
     ...);
  }
};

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
/// `scratch` keeps its memory between calls.
template <class T, class Dims>
const Tensor<T>& or_zeros_of(const Tensor<T>& g, const Dims& shape, Tensor<T>& scratch) {
  const bool fits = g.dimension() == shape.size() && std::equal(shape.begin(), shape.end(), g.shape().begin());
  if (holds_values(g) && fits) return g;
  if (holds_values(g))
    throw shape_error("freemo model: gradient of shape " + shape_string(g.shape()) + ", expected " +
                      shape_string(shape));
  if (!(scratch.dimension() == shape.size() && std::equal(shape.begin(), shape.end(), scratch.shape().begin())))
    scratch.resize(Shape(shape.begin(), shape.end()));
  scratch.fill(T(0));
  return scratch;
}
template <class T>
const Tensor<T>& or_zeros(const Tensor<T>& g, std::initializer_list<std::size_t> shape, Tensor<T>& scratch) {
  return or_zeros_of(g, shape, scratch);
}
/// or_zeros with the shape of `like`.
template <class T>
const Tensor<T>& or_zeros_like(const Tensor<T>& g, const Tensor<T>& like, Tensor<T>& scratch) {
  return or_zeros_of(g, like.shape(), scratch);
}

}  // namespace freemo::model::detail
