// What LSTM and GRU share: the recurrent state, the parameter block of one torch.nn.LSTM / torch.nn.GRU layer
// (weight_ih_l0, weight_hh_l0, bias_ih_l0, bias_hh_l0), shape checks, and the dense steps of forward and backward
// that do not depend on the gate equations.
//
// The scheme (as cuDNN and PyTorch's fused CPU kernels): forward computes the input projection of ALL time steps with
// one GEMM, (T*B, In) x (In, G*H), biases folded in, then one (B, H) x (H, G*H) product per step; backward collects
// every step's pre-activation gradient in a (T*B, G*H) matrix, so the weight_ih, weight_hh, bias and input gradients
// are single GEMMs after the time loop. At batch 1 a step is a matrix-vector product with the row-major weight; at
// larger batches W_hh is packed once per call for the kernel (packed_gemm.hpp) instead of once per step.
// Reference: torch/nn/modules/rnn.py (RNNBase: parameter names, order, reset_parameters).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>

#include "freemo/core/tensor.hpp"
#include "freemo/nn/init.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/products.hpp"

namespace freemo::nn {

/// The state of a recurrent layer between calls: h and c, each (batch, hidden). GRU has no cell and leaves c unused.
/// As an input (initial state, gradient of the final state) a member with no elements or a default-constructed
/// (0-d) member counts as zeros.
template <class T>
struct RecurrentState {
  Tensor<T> h;
  Tensor<T> c;
};

namespace detail {

template <class T>
using ArrayMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
template <class T>
using ConstArrayMap = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;

/// True when a state member holds values; an empty or default-constructed (0-d) tensor stands for zeros.
template <class T>
bool state_given(const Tensor<T>& t) {
  return t.dimension() != 0 && t.size() != 0;
}

/// Gives `t` exactly `dims`, without building a heap-allocated Shape in the common case where it already has it.
template <class T, std::size_t N>
void ensure_dims(Tensor<T>& t, const std::array<std::size_t, N>& dims) {
  if (t.dimension() == N && std::equal(dims.begin(), dims.end(), t.shape().begin())) return;
  t.resize(dims);
}

/// out (B, N) += in (B, K) * W^T with W (N, K) row-major; out = ... when `accumulate` is false.
/// At B == 1 it is W * v, Eigen's row-major matrix-vector kernel (dot products along W's contiguous rows).
template <class Out, class In, class W>
void times_transposed(Out&& out, const In& in, const W& w, bool accumulate) {
  if (in.rows() == 1) {
    if (accumulate)
      out.row(0).transpose().noalias() += w * in.row(0).transpose();
    else
      out.row(0).transpose().noalias() = w * in.row(0).transpose();
  } else if (accumulate) {
    out.noalias() += in * w.transpose();
  } else {
    out.noalias() = in * w.transpose();
  }
}

/// out (B, K) += in (B, N) * W with W (N, K) row-major; out = ... when `accumulate` is false.
template <class Out, class In, class W>
void times(Out&& out, const In& in, const W& w, bool accumulate) {
  if (in.rows() == 1) {
    if (accumulate)
      out.row(0).transpose().noalias() += w.transpose() * in.row(0).transpose();
    else
      out.row(0).transpose().noalias() = w.transpose() * in.row(0).transpose();
  } else if (accumulate) {
    out.noalias() += in * w;
  } else {
    out.noalias() = in * w;
  }
}

/// One step product out (B, N) += in (B, K) * W^T with W (N, K) row-major: through `packed` (W packed by
/// StepWeight::pack_rows) when it is not null, else Eigen's product (which re-packs W on every call).
template <class Out, class In, class W, class T>
void step_times_transposed(Out&& out, const In& in, const W& w, StepWeight<T>* packed) {
  if (packed)
    packed->multiply_add(in.data(), in.outerStride(), in.rows(), out.data(), out.outerStride());
  else
    times_transposed(out, in, w, true);
}

/// One step product out (B, K) += in (B, N) * W with W (N, K) row-major: through `packed` (W packed by
/// StepWeight::pack_cols) when it is not null, else Eigen's product.
template <class Out, class In, class W, class T>
void step_times(Out&& out, const In& in, const W& w, StepWeight<T>* packed) {
  if (packed)
    packed->multiply_add(in.data(), in.outerStride(), in.rows(), out.data(), out.outerStride());
  else
    times(out, in, w, true);
}

/// Whether a time loop of `products` (B, .) x W products packs W once (StepWeight) instead of leaving each product
/// to Eigen: at batch 1 a step is a matrix-vector product (no packing to save), and one product saves nothing. In
/// bf16 the weight is always converted once, as every product must see it in bf16.
template <class T>
bool pack_step_weight(std::size_t batch, std::size_t products) {
  return products > 0 && (bf16_products<T>() || (batch > 1 && products > 1));
}

/// The parameter block of one recurrent layer with G gates: offsets, names, initialisation and the checks and dense
/// products LSTM and GRU have in common. `who` is the layer's type name for error messages.
template <std::size_t In, std::size_t H, std::size_t G, class T>
struct RecurrentCore {
  static constexpr std::size_t gate_width = G * H;
  static constexpr std::size_t weight_ih_offset = 0;
  static constexpr std::size_t weight_hh_offset = gate_width * In;
  static constexpr std::size_t bias_ih_offset = weight_hh_offset + gate_width * H;
  static constexpr std::size_t bias_hh_offset = bias_ih_offset + gate_width;
  static constexpr std::size_t parameter_count = bias_hh_offset + gate_width;

  static void describe(ParameterTable& table, const Scope& scope) {
    scope.add_parameter(table, "weight_ih_l0", {gate_width, In}, weight_ih_offset);
    scope.add_parameter(table, "weight_hh_l0", {gate_width, H}, weight_hh_offset);
    scope.add_parameter(table, "bias_ih_l0", {gate_width}, bias_ih_offset);
    scope.add_parameter(table, "bias_hh_l0", {gate_width}, bias_hh_offset);
  }

  /// RNNBase.reset_parameters: every parameter, in order, from U(-1/sqrt(H), 1/sqrt(H)).
  static void initialize(T* params, Rng& rng) {
    fill_uniform(params, parameter_count, 1.0 / std::sqrt(static_cast<double>(H)), rng);
  }

  static ConstMatrixMap<T> weight_ih(const T* p) { return matrix_at(p + weight_ih_offset, gate_width, In); }
  static ConstMatrixMap<T> weight_hh(const T* p) { return matrix_at(p + weight_hh_offset, gate_width, H); }

  /// Checks x is (T, B, In) and returns {T, B}.
  static std::array<std::size_t, 2> check_input(std::string_view who, const Tensor<T>& x) {
    if (x.dimension() != 3 || x.shape()[2] != In) require_shape(who, "input", x, {0, 0, In});
    return {x.shape()[0], x.shape()[1]};
  }

  /// Checks a given state member is (B, H) (an empty one stands for zeros and passes).
  static void check_state(std::string_view who, std::string_view what, const Tensor<T>& t, std::size_t batch) {
    if (!state_given(t)) return;
    if (t.dimension() != 2 || t.shape()[0] != batch || t.shape()[1] != H) require_shape(who, what, t, {batch, H});
  }

  /// Checks the tensors backward receives against the workspace forward left.
  static void check_backward(std::string_view who, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy,
                             std::size_t workspace_rows) {
    const auto [steps, batch] = check_input(who, x);
    if (y.dimension() != 3 || y.shape()[0] != steps || y.shape()[1] != batch || y.shape()[2] != H)
      require_shape(who, "output", y, {steps, batch, H});
    if (gy.shape() != y.shape()) require_same_shape(who, "output gradient", gy, "output", y);
    if (workspace_rows != steps * batch)
      throw value_error(std::string(who) + ": backward needs the workspace of a forward on this input (input " +
                        shape_string(x.shape()) + ", workspace holds " + std::to_string(workspace_rows) +
                        " time-batch rows)");
  }

  /// gates (T*B, G*H) = X W_ih^T + b_ih + b_hh[0 : folded) (the hidden biases that are plain sums in the equations).
  static void input_projection(const T* p, const Tensor<T>& x, Tensor<T>& gates, std::size_t folded) {
    project(p, as_matrix(x), as_matrix(gates), folded);
  }

  /// A (R, G*H) = X (R, In) W_ih^T + b_ih + b_hh[0 : folded), for any row-major matrix expressions X and A.
  /// The biases are written first and the product accumulated onto them: `A = X W^T` would make Eigen zero A first.
  template <class XM, class AM>
  static void project(const T* p, const XM& X, AM&& A, std::size_t folded) {
    if (A.rows() == 0) return;
    const auto bih = vector_at(p + bias_ih_offset, gate_width);
    const auto bhh = vector_at(p + bias_hh_offset, gate_width);
    const auto nf = static_cast<Eigen::Index>(folded);
    A.row(0) = bih.transpose();
    A.row(0).head(nf) += bhh.head(nf).transpose();
    for (Eigen::Index r = 1; r < A.rows(); ++r) A.row(r) = A.row(0);
    product<Op::none, Op::transpose>(A, X, weight_ih(p), true, WeightOperand::b);
  }

  /// After the time loop: parameter gradients (accumulated) and the input gradient (written when gx is not null).
  /// d_ih (T*B, G*H): gradient of the loss w.r.t. X W_ih^T + b_ih; d_hh: w.r.t. h_{t-1} W_hh^T + b_hh (the same
  /// matrix for LSTM). h0 is the initial hidden state, or null when it was zero; y holds h_1 .. h_T.
  static void parameter_gradients(const T* p, T* grads, const Tensor<T>& x, const Tensor<T>& y, const T* h0,
                                  const Tensor<T>& d_ih, const Tensor<T>& d_hh, Tensor<T>* gx) {
    const auto X = as_matrix(x);
    const auto DI = as_matrix(d_ih);
    const auto DH = as_matrix(d_hh);
    const auto rows = DI.rows();
    const auto batch = static_cast<Eigen::Index>(x.shape()[1]);
    product<Op::transpose, Op::none>(matrix_at(grads + weight_ih_offset, gate_width, In), DI, X, true);
    auto gWhh = matrix_at(grads + weight_hh_offset, gate_width, H);
    if (rows > batch) {
      // sum over t >= 1 of d_hh[t]^T h_t-1: one GEMM over the stacked hidden states h_1 .. h_T-1.
      const auto Y = as_matrix(y);
      product<Op::transpose, Op::none>(gWhh, DH.bottomRows(rows - batch), Y.topRows(rows - batch), true);
    }
    if (h0 && rows > 0)
      product<Op::transpose, Op::none>(gWhh, DH.topRows(batch), matrix_at(h0, static_cast<std::size_t>(batch), H), true);
    auto gbih = vector_at(grads + bias_ih_offset, gate_width);
    auto gbhh = vector_at(grads + bias_hh_offset, gate_width);
    for (Eigen::Index r = 0; r < rows; ++r) {  // row sums, streaming through the row-major matrices
      gbih += DI.row(r).transpose();
      gbhh += DH.row(r).transpose();
    }
    if (gx) {
      ensure_dims(*gx, std::array<std::size_t, 3>{x.shape()[0], x.shape()[1], In});
      product<Op::none, Op::none>(as_matrix(*gx), DI, weight_ih(p), false, WeightOperand::b);
    }
  }

  /// parameter_gradients for an input x (B, In) repeated at every step (LSTM::forward_repeated): the weight_ih and
  /// input gradients use dsum (B, G*H) = the sum over the steps of d (T*B, G*H) (d_ih = d_hh = d, the LSTM case);
  /// gx (B, In) is written when not null.
  static void parameter_gradients_repeated(const T* p, T* grads, const Tensor<T>& x, const Tensor<T>& y,
                                           const T* h0, const Tensor<T>& d, Tensor<T>& dsum, Tensor<T>* gx) {
    const auto D = as_matrix(d);
    const auto rows = D.rows();
    const auto batch = static_cast<Eigen::Index>(x.shape()[0]);
    ensure_dims(dsum, std::array<std::size_t, 2>{x.shape()[0], gate_width});
    auto DS = as_matrix(dsum);
    if (rows > 0) DS = D.topRows(batch);
    else DS.setZero();
    for (Eigen::Index r0 = batch; r0 < rows; r0 += batch) DS += D.middleRows(r0, batch);
    const auto X = as_matrix(x);
    product<Op::transpose, Op::none>(matrix_at(grads + weight_ih_offset, gate_width, In), DS, X, true);
    auto gWhh = matrix_at(grads + weight_hh_offset, gate_width, H);
    if (rows > batch) {
      const auto Y = as_matrix(y);
      product<Op::transpose, Op::none>(gWhh, D.bottomRows(rows - batch), Y.topRows(rows - batch), true);
    }
    if (h0 && rows > 0)
      product<Op::transpose, Op::none>(gWhh, D.topRows(batch), matrix_at(h0, static_cast<std::size_t>(batch), H), true);
    auto gbih = vector_at(grads + bias_ih_offset, gate_width);
    auto gbhh = vector_at(grads + bias_hh_offset, gate_width);
    for (Eigen::Index r = 0; r < batch; ++r) {
      gbih += DS.row(r).transpose();
      gbhh += DS.row(r).transpose();
    }
    if (gx) {
      ensure_dims(*gx, std::array<std::size_t, 2>{x.shape()[0], In});
      product<Op::none, Op::none>(as_matrix(*gx), DS, weight_ih(p), false, WeightOperand::b);
    }
  }
};

}  // namespace detail
}  // namespace freemo::nn
