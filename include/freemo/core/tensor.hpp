// Tensors: the one layout rule of the kit and the bridges between xtensor and Eigen.
//
// Layout rule: every tensor is row-major (C order), everywhere, and the last index is the fastest.
//   - dense features:        (batch, features)
//   - convolution family:    (batch, channels, length)             as PyTorch's Conv1d
//   - recurrent layers:      (time, batch, features)               as PyTorch's LSTM/GRU with batch_first=False
// xtensor containers own N-d data (and read/write .npy); Eigen::Map views the same memory as a row-major matrix
// for dense math, so nothing is copied between the two.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <initializer_list>
#include <span>
#include <string>
#include <string_view>
#include <vector>
#include <xtensor/xarray.hpp>

#include "freemo/core/aligned.hpp"
#include "freemo/core/error.hpp"

namespace freemo {

/// N-d, row-major, run-time shaped tensor. Batch and time are run-time sizes; layers check the feature widths they
/// fix at compile time. Its data starts on a 64-byte boundary (core/aligned.hpp: reproducible rounding).
template <class T = float>
using Tensor = xt::xarray<T, xt::layout_type::row_major, AlignedAllocator<T>>;

/// A flat buffer (parameters, gradients, optimiser state) with the same alignment.
template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

using Shape = std::vector<std::size_t>;

template <class T>
using RowMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using MatrixMap = Eigen::Map<RowMatrix<T>>;
template <class T>
using ConstMatrixMap = Eigen::Map<const RowMatrix<T>>;
template <class T>
using VectorMap = Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>>;
template <class T>
using ConstVectorMap = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 1>>;

/// "(64, 108, 25)": a shape as people write it.
template <class S>
std::string shape_string(const S& shape) {
  std::string s = "(";
  bool first = true;
  for (auto d : shape) {
    if (!first) s += ", ";
    s += std::to_string(d);
    first = false;
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

template <class T>
Shape shape_of(const Tensor<T>& t) {
  return Shape(t.shape().begin(), t.shape().end());
}

/// Number of elements a shape holds.
inline std::size_t element_count(const Shape& shape) {
  std::size_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

namespace tensor_detail {
template <class T, class Dims>
bool has_dims(const Tensor<T>& t, const Dims& dims) {
  return t.dimension() == dims.size() && std::equal(dims.begin(), dims.end(), t.shape().begin());
}
}  // namespace tensor_detail

/// Gives `t` the shape `shape`, reallocating only when the element count changes (workspaces reuse their memory).
template <class T>
void ensure_shape(Tensor<T>& t, const Shape& shape) {
  if (tensor_detail::has_dims(t, shape)) return;
  t.resize(shape);
}
/// The same for a braced list, `ensure_shape(t, {B, P, T})`: nothing is allocated when `t` already has the shape
/// (the workspaces of a steady state).
template <class T>
void ensure_shape(Tensor<T>& t, std::initializer_list<std::size_t> shape) {
  if (tensor_detail::has_dims(t, shape)) return;
  t.resize(Shape(shape));
}

/// Same shape as `like`.
template <class T>
void ensure_shape_like(Tensor<T>& t, const Tensor<T>& like) {
  if (tensor_detail::has_dims(t, like.shape())) return;
  t.resize(like.shape());
}

/// The shape of `like` with its last dimension `last` (a layer's output from its input), allocating nothing when `t`
/// has it already.
template <class T>
void ensure_shape_like_with_last(Tensor<T>& t, const Tensor<T>& like, std::size_t last) {
  const std::size_t rank = like.dimension();
  bool same = rank > 0 && t.dimension() == rank && t.shape()[rank - 1] == last;
  for (std::size_t i = 0; same && i + 1 < rank; ++i) same = t.shape()[i] == like.shape()[i];
  if (same) return;
  Shape s(like.shape().begin(), like.shape().end());
  if (!s.empty()) s.back() = last;
  t.resize(s);
}

namespace tensor_detail {
template <class T>
void require_dims(std::string_view who, std::string_view what, const Tensor<T>& t,
                  std::span<const std::size_t> expected) {
  bool ok = t.dimension() == expected.size();
  for (std::size_t i = 0; ok && i < expected.size(); ++i) ok = expected[i] == 0 || expected[i] == t.shape()[i];
  if (!ok) {
    std::string e = "(";
    for (std::size_t i = 0; i < expected.size(); ++i) {
      if (i) e += ", ";
      e += expected[i] == 0 ? std::string("*") : std::to_string(expected[i]);
    }
    if (expected.size() == 1) e += ",";
    e += ")";
    throw shape_error(std::string(who) + ": " + std::string(what) + " has shape " + shape_string(t.shape()) +
                      ", expected " + e);
  }
}
}  // namespace tensor_detail

/// Throws `shape_error` naming `who` and both shapes unless `t` has exactly `expected` (0 in `expected` = any size).
template <class T>
void require_shape(std::string_view who, std::string_view what, const Tensor<T>& t, const Shape& expected) {
  tensor_detail::require_dims(who, what, t, std::span<const std::size_t>(expected.data(), expected.size()));
}
/// The same for a braced list, `require_shape(who, "x", x, {0, P, 1})`, which allocates nothing when it passes.
template <class T>
void require_shape(std::string_view who, std::string_view what, const Tensor<T>& t,
                   std::initializer_list<std::size_t> expected) {
  tensor_detail::require_dims(who, what, t, std::span<const std::size_t>(expected.begin(), expected.size()));
}

/// Throws `shape_error` unless `t` has rank >= 1 and its last dimension is `width` (any leading dimensions).
template <class T>
void require_last_dim(std::string_view who, std::string_view what, const Tensor<T>& t, std::size_t width) {
  if (t.dimension() == 0 || t.shape().back() != width)
    throw shape_error(std::string(who) + ": " + std::string(what) + " has shape " + shape_string(t.shape()) +
                      ", expected (..., " + std::to_string(width) + ")");
}

/// Throws `shape_error` unless both tensors have the same shape.
template <class T>
void require_same_shape(std::string_view who, std::string_view a_name, const Tensor<T>& a, std::string_view b_name,
                        const Tensor<T>& b) {
  if (a.shape() != b.shape())
    throw shape_error(std::string(who) + ": " + std::string(a_name) + " has shape " + shape_string(a.shape()) +
                      " but " + std::string(b_name) + " has shape " + shape_string(b.shape()));
}

/// A tensor as a row-major matrix: all leading dimensions become rows, the last dimension the columns.
template <class T>
MatrixMap<T> as_matrix(Tensor<T>& t) {
  const auto cols = t.dimension() ? static_cast<Eigen::Index>(t.shape().back()) : 1;
  return MatrixMap<T>(t.data(), cols ? static_cast<Eigen::Index>(t.size()) / cols : 0, cols);
}
template <class T>
ConstMatrixMap<T> as_matrix(const Tensor<T>& t) {
  const auto cols = t.dimension() ? static_cast<Eigen::Index>(t.shape().back()) : 1;
  return ConstMatrixMap<T>(t.data(), cols ? static_cast<Eigen::Index>(t.size()) / cols : 0, cols);
}

/// A tensor as a flat vector.
template <class T>
VectorMap<T> as_vector(Tensor<T>& t) {
  return VectorMap<T>(t.data(), static_cast<Eigen::Index>(t.size()));
}
template <class T>
ConstVectorMap<T> as_vector(const Tensor<T>& t) {
  return ConstVectorMap<T>(t.data(), static_cast<Eigen::Index>(t.size()));
}

/// A row-major `rows x cols` matrix over raw memory (parameters live in one flat buffer).
template <class T>
MatrixMap<T> matrix_at(T* data, std::size_t rows, std::size_t cols) {
  return MatrixMap<T>(data, static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
}
template <class T>
ConstMatrixMap<T> matrix_at(const T* data, std::size_t rows, std::size_t cols) {
  return ConstMatrixMap<T>(data, static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
}
template <class T>
VectorMap<T> vector_at(T* data, std::size_t n) {
  return VectorMap<T>(data, static_cast<Eigen::Index>(n));
}
template <class T>
ConstVectorMap<T> vector_at(const T* data, std::size_t n) {
  return ConstVectorMap<T>(data, static_cast<Eigen::Index>(n));
}

}  // namespace freemo
