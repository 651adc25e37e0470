// MultiheadAttention<E, Heads>: self-attention as torch.nn.MultiheadAttention(E, Heads, dropout=p, bias=True,
// batch_first=False) called as mha(x, x, x, need_weights=False) (torch 1.13, F.multi_head_attention_forward).
//
//   [q | k | v] = x in_proj_weight^T + in_proj_bias          x (L, B, E) time-major; in_proj rows: q, k, v
//   for each batch element b and head h (columns h d .. (h + 1) d of q, k and v, d = E / Heads):
//     A = softmax((q / sqrt(d)) k^T)                         (L, L), over the keys; dropout(p) on A when training
//     o = A v                                                (L, d)
//   y = [o_0 | ... | o_{Heads-1}] out_proj.weight^T + out_proj.bias                                  (L, B, E)
//
// Settings (run-time members, aggregate-initialisable: `MultiheadAttention<16, 4>{.dropout = 0.1f, .causal = true}`):
//   dropout  torch's `dropout`: each attention weight is zeroed with probability p and the others scaled by
//            1 / (1 - p), in training mode only (ctx.training), the mask drawn from ctx.seed as nn::Dropout draws it.
//   causal   the mask torch gets from attn_mask = nn.Transformer.generate_square_subsequent_mask(L) (-inf above the
//            diagonal): position i attends to positions j <= i only.
// Parameters in state_dict order: in_proj_weight (3E, E), in_proj_bias (3E), out_proj.weight (E, E),
// out_proj.bias (E); their memory is that of Linear<E, 3E> followed by Linear<E, E>, which compute the projections.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "freemo/nn/dropout.hpp"
#include "freemo/nn/flops.hpp"
#include "freemo/nn/init.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/linear.hpp"

namespace freemo::nn {

/// torch.nn.init.xavier_uniform_(w) (gain 1): U(-b, b) with b = sqrt(6 / (fan_in + fan_out)).
template <class T>
void xavier_uniform(T* data, std::size_t n, std::size_t fan_in, std::size_t fan_out, Rng& rng) {
  fill_uniform(data, n, fan_in + fan_out ? std::sqrt(6.0 / static_cast<double>(fan_in + fan_out)) : 0.0, rng);
}

template <std::size_t E, std::size_t Heads, class T = float>
struct MultiheadAttention {
  static_assert(E > 0 && Heads > 0, "freemo::nn::MultiheadAttention: E and Heads must be positive");
  static_assert(E % Heads == 0, "freemo::nn::MultiheadAttention: E must be divisible by Heads");
  using scalar_type = T;
  using InProj = Linear<E, 3 * E, T>;
  using OutProj = Linear<E, E, T>;
  static constexpr std::size_t embed_dim = E;
  static constexpr std::size_t num_heads = Heads;
  static constexpr std::size_t head_dim = E / Heads;
  static constexpr std::size_t in_proj_weight_offset = 0;
  static constexpr std::size_t in_proj_bias_offset = InProj::bias_offset;
  static constexpr std::size_t out_proj_offset = InProj::parameter_count;
  static constexpr std::size_t parameter_count = InProj::parameter_count + OutProj::parameter_count;

  T dropout = T(0);     ///< probability of zeroing an attention weight in training mode, in [0, 1]
  bool causal = false;  ///< attend to the current and earlier positions only

  struct workspace_type {
    Tensor<T> qkv;      ///< (L, B, 3E): q / sqrt(d), k and v of every position
    Tensor<T> weights;  ///< (B * Heads, L, L): the softmax of the scores, before dropout
    Tensor<T> dropped;  ///< (B * Heads, L, L): the weights after dropout (training with p > 0 only)
    typename Dropout<T>::workspace_type drop;
    Tensor<T> heads;    ///< (L, B, E): the heads' outputs side by side, the input of out_proj
    Tensor<T> g_heads, g_dropped, g_weights, g_qkv;  ///< backward: gradients w.r.t. the tensors above
    NoWorkspace proj;   ///< of the two projections (Linear keeps nothing)
    std::size_t length = 0, batch = 0;  ///< L and B of the forward that filled the workspace
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "MultiheadAttention<" + std::to_string(E) + "," + std::to_string(Heads) + ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    scope.add_parameter(table, "in_proj_weight", {3 * E, E}, in_proj_weight_offset);
    scope.add_parameter(table, "in_proj_bias", {3 * E}, in_proj_bias_offset);
    describe_layer(OutProj{}, table, scope.child("out_proj", out_proj_offset, 0));
  }

  /// torch's _reset_parameters: xavier_uniform_ on in_proj_weight, zero biases; out_proj.weight keeps the default
  /// Linear initialisation.
  void initialize(T* params, T*, Rng& rng) const {
    xavier_uniform(params + in_proj_weight_offset, 3 * E * E, E, 3 * E, rng);
    fill_constant(params + in_proj_bias_offset, 3 * E, T(0));
    kaiming_uniform_default(params + out_proj_offset + OutProj::weight_offset, E * E, E, rng);
    fill_constant(params + out_proj_offset + OutProj::bias_offset, E, T(0));
  }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    const Dropout<T> drop = attention_dropout();
    if (!(drop.p >= T(0) && drop.p <= T(1)))
      throw value_error(type_name() + ": dropout must be in [0, 1], got " +
                        std::to_string(static_cast<double>(drop.p)));
    check_input(x);
    const std::size_t L = x.shape()[0], B = x.shape()[1];
    ws.length = L;
    ws.batch = B;
    count_flops(4 * static_cast<std::uint64_t>(B) * L * L * E);  // scores and weighted values (flops.hpp)
    InProj{}.forward(ctx, w, x, ws.qkv, ws.proj);
    as_matrix(ws.qkv).leftCols(static_cast<Eigen::Index>(E)) /= std::sqrt(T(head_dim));  // torch scales q first
    const auto q = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, h * head_dim); };
    const auto k = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, E + h * head_dim); };
    const auto v = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, 2 * E + h * head_dim); };

    ensure_shape(ws.weights, {B * Heads, L, L});
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t h = 0; h < Heads; ++h) {
        auto A = square(ws.weights, L, b * Heads + h);
        A.noalias() = q(b, h) * k(b, h).transpose();
        softmax_rows(A);
      }
    ws.drop.active = drop.active(ctx);
    if (ws.drop.active) drop.forward(ctx, {}, ws.weights, ws.dropped, ws.drop);
    Tensor<T>& attn = ws.drop.active ? ws.dropped : ws.weights;

    ensure_shape(ws.heads, {L, B, E});
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t h = 0; h < Heads; ++h)
        block(ws.heads, E, L, B, b, h * head_dim).noalias() = square(attn, L, b * Heads + h) * v(b, h);
    OutProj{}.forward(ctx, w.at(out_proj_offset, 0), ws.heads, y, ws.proj);
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (gy.shape() != y.shape()) require_same_shape(type_name(), "output gradient", gy, "output", y);
    check_input(x);
    const std::size_t L = x.shape()[0], B = x.shape()[1];
    if (ws.length != L || ws.batch != B || ws.weights.size() != B * Heads * L * L || y.shape() != x.shape())
      throw value_error(type_name() + ": backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));
    OutProj{}.backward(w.at(out_proj_offset, 0), grads + out_proj_offset, ws.heads, y, gy, &ws.g_heads, ws.proj);
    ensure_shape(ws.g_qkv, {L, B, 3 * E});
    const auto q = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, h * head_dim); };
    const auto k = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, E + h * head_dim); };
    const auto v = [&](std::size_t b, std::size_t h) { return block(ws.qkv, 3 * E, L, B, b, 2 * E + h * head_dim); };
    const auto dq = [&](std::size_t b, std::size_t h) { return block(ws.g_qkv, 3 * E, L, B, b, h * head_dim); };
    const auto dk = [&](std::size_t b, std::size_t h) { return block(ws.g_qkv, 3 * E, L, B, b, E + h * head_dim); };
    const auto dv = [&](std::size_t b, std::size_t h) {
      return block(ws.g_qkv, 3 * E, L, B, b, 2 * E + h * head_dim);
    };

    // o = A v: dA = do v^T, dv = A^T do.
    const bool dropping = ws.drop.active;
    Tensor<T>& attn = dropping ? ws.dropped : ws.weights;
    Tensor<T>& g_attn = dropping ? ws.g_dropped : ws.g_weights;
    ensure_shape(g_attn, {B * Heads, L, L});
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t h = 0; h < Heads; ++h) {
        const auto d_out = block(ws.g_heads, E, L, B, b, h * head_dim);
        square(g_attn, L, b * Heads + h).noalias() = d_out * v(b, h).transpose();
        dv(b, h).noalias() = square(attn, L, b * Heads + h).transpose() * d_out;
      }
    if (dropping)
      attention_dropout().backward({}, nullptr, ws.weights, ws.dropped, ws.g_dropped, &ws.g_weights, ws.drop);

    // The softmax: dS = A * (dA - rowsum(A * dA)) (masked entries have A = 0, so dS = 0); then S = q_s k^T.
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t h = 0; h < Heads; ++h) {
        const auto A = square(ws.weights, L, b * Heads + h);
        auto dS = square(ws.g_weights, L, b * Heads + h);
        for (Eigen::Index i = 0; i < dS.rows(); ++i) {
          const T dot = (A.row(i).array() * dS.row(i).array()).sum();
          dS.row(i) = A.row(i).array() * (dS.row(i).array() - dot);
        }
        dq(b, h).noalias() = dS * k(b, h);
        dk(b, h).noalias() = dS.transpose() * q(b, h);
      }
    as_matrix(ws.g_qkv).leftCols(static_cast<Eigen::Index>(E)) /= std::sqrt(T(head_dim));  // q_s = q / sqrt(d)
    InProj{}.backward(w, grads, x, ws.qkv, ws.g_qkv, gx, ws.proj);
  }

 private:
  using Block = Eigen::Map<RowMatrix<T>, Eigen::Unaligned, Eigen::OuterStride<>>;

  [[nodiscard]] Dropout<T> attention_dropout() const { return Dropout<T>{dropout, true}; }

  static void check_input(const Tensor<T>& x) {
    if (x.dimension() != 3 || x.shape()[2] != E) require_shape(type_name(), "input", x, {0, 0, E});
  }

  // One head's (L, d) block of batch element b in a time-major (L, B, width) tensor, columns first .. first + d:
  // rows t B + b of its (L B, width) matrix, viewed with row stride B width (no copy).
  static Block block(Tensor<T>& t, std::size_t width, std::size_t L, std::size_t B, std::size_t b, std::size_t first) {
    return Block(t.data() + b * width + first, static_cast<Eigen::Index>(L), static_cast<Eigen::Index>(head_dim),
                 Eigen::OuterStride<>(static_cast<Eigen::Index>(B * width)));
  }
  // The (L, L) attention matrix of batch element b and head h, index = b Heads + h.
  static MatrixMap<T> square(Tensor<T>& t, std::size_t L, std::size_t index) {
    return matrix_at(t.data() + index * L * L, L, L);
  }

  // Row-wise softmax of the scores, shifted by the row maximum; with `causal`, entries above the diagonal are the
  // -inf of torch's mask and come out exactly 0.
  void softmax_rows(MatrixMap<T> S) const {
    const Eigen::Index L = S.cols();
    for (Eigen::Index i = 0; i < S.rows(); ++i) {
      const Eigen::Index n = causal ? i + 1 : L;
      auto row = S.row(i).head(n).array();
      row = (row - row.maxCoeff()).exp();
      row /= row.sum();
      S.row(i).tail(L - n).setZero();
    }
  }
};

}  // namespace freemo::nn
