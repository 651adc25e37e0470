// TransformerEncoderLayer<E, Heads, FF>: torch.nn.TransformerEncoderLayer(E, Heads, dim_feedforward=FF, dropout=p,
// activation='relu', layer_norm_eps=1e-5, batch_first=False, norm_first=...) (torch 1.13), on time-major x (L, B, E).
//
//   sa(x) = dropout1(self_attn(x, x, x))                                   self_attn: nn::MultiheadAttention
//   ff(x) = dropout2(linear2(dropout(relu(linear1(x)))))
//   norm_first = false (torch's default):  x = norm1(x + sa(x));  y = norm2(x + ff(x))
//   norm_first = true:                     x = x + sa(norm1(x));  y = x + ff(norm2(x))
//
// Settings (run-time members, aggregate-initialisable:
// `TransformerEncoderLayer<16, 4, 32>{.dropout = 0.1f, .norm_first = true}`):
//   dropout          torch's `dropout` (default 0.1), used at torch's four places: on the attention weights, after
//                    the attention, after the ReLU and after linear2; training mode only (ctx.training), each with
//                    its own stream from ctx.seed (Context::child)
//   layer_norm_eps   eps of norm1 and norm2
//   norm_first       the pre-norm arrangement
//   causal           src_mask = nn.Transformer.generate_square_subsequent_mask(L) (nn::MultiheadAttention::causal)
// Parameters in state_dict order: self_attn.{in_proj_weight, in_proj_bias, out_proj.weight, out_proj.bias},
// linear1.{weight, bias}, linear2.{weight, bias}, norm1.{weight, bias}, norm2.{weight, bias}.
#pragma once

#include <cstddef>
#include <string>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/attention.hpp"
#include "freemo/nn/dropout.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/norm.hpp"

namespace freemo::nn {

template <std::size_t E, std::size_t Heads, std::size_t FF, class T = float>
struct TransformerEncoderLayer {
  static_assert(FF > 0, "freemo::nn::TransformerEncoderLayer: FF must be positive");
  using scalar_type = T;
  using Attention = MultiheadAttention<E, Heads, T>;
  using Linear1 = Linear<E, FF, T>;
  using Linear2 = Linear<FF, E, T>;
  using Norm = LayerNorm<E, T>;
  static constexpr std::size_t d_model = E, nhead = Heads, dim_feedforward = FF;
  static constexpr std::size_t self_attn_offset = 0;
  static constexpr std::size_t linear1_offset = Attention::parameter_count;
  static constexpr std::size_t linear2_offset = linear1_offset + Linear1::parameter_count;
  static constexpr std::size_t norm1_offset = linear2_offset + Linear2::parameter_count;
  static constexpr std::size_t norm2_offset = norm1_offset + Norm::parameter_count;
  static constexpr std::size_t parameter_count = norm2_offset + Norm::parameter_count;

  T dropout = T(0.1);         ///< probability of every dropout of the layer, in [0, 1]
  T layer_norm_eps = T(1e-5);
  bool norm_first = false;    ///< pre-norm: normalise the input of each block instead of each residual sum
  bool causal = false;        ///< attend to the current and earlier positions only

  struct workspace_type {
    typename Attention::workspace_type attn;
    typename Norm::workspace_type norm1, norm2;
    typename Dropout<T>::workspace_type drop1, drop, drop2;  ///< after the attention, after the ReLU, after linear2
    NoWorkspace plain;
    // forward: the input of each block (norm_first: norm1(x) and norm2(s1); else x and norm1(s1)), the residual
    // sums s1 and (not norm_first) s2, and the intermediate results of the two blocks
    Tensor<T> sa_in, ff_in, s1, s2, attn_out, sa_out, hidden, hidden_relu, hidden_drop, ff_lin, ff_out;
    // backward
    Tensor<T> g_s2, g_s1, g_ff_in, g_sa_in, g_x, g_attn_out, g_hidden, g_hidden_relu, g_hidden_drop, g_ff_lin;
  };

  static const std::string& type_name() {
    static const std::string name = [] {
      return "TransformerEncoderLayer<" + std::to_string(E) + "," + std::to_string(Heads) + "," + std::to_string(FF) +
             ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    describe_layer(Attention{}, table, scope.child("self_attn", self_attn_offset, 0));
    describe_layer(Linear1{}, table, scope.child("linear1", linear1_offset, 0));
    describe_layer(Linear2{}, table, scope.child("linear2", linear2_offset, 0));
    describe_layer(Norm{}, table, scope.child("norm1", norm1_offset, 0));
    describe_layer(Norm{}, table, scope.child("norm2", norm2_offset, 0));
  }

  void initialize(T* params, T*, Rng& rng) const {
    initialize_layer(Attention{}, params + self_attn_offset, static_cast<T*>(nullptr), rng);
    initialize_layer(Linear1{}, params + linear1_offset, static_cast<T*>(nullptr), rng);
    initialize_layer(Linear2{}, params + linear2_offset, static_cast<T*>(nullptr), rng);
    initialize_layer(Norm{}, params + norm1_offset, static_cast<T*>(nullptr), rng);
    initialize_layer(Norm{}, params + norm2_offset, static_cast<T*>(nullptr), rng);
  }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    const Norm norm = layer_norm();
    if (norm_first) {
      norm.forward(ctx, w.at(norm1_offset, 0), x, ws.sa_in, ws.norm1);
      sa_forward(ctx, w, ws.sa_in, ws);
      add(x, ws.sa_out, ws.s1);
      norm.forward(ctx, w.at(norm2_offset, 0), ws.s1, ws.ff_in, ws.norm2);
      ff_forward(ctx, w, ws.ff_in, ws);
      add(ws.s1, ws.ff_out, y);
    } else {
      sa_forward(ctx, w, x, ws);
      add(x, ws.sa_out, ws.s1);
      norm.forward(ctx, w.at(norm1_offset, 0), ws.s1, ws.ff_in, ws.norm1);
      ff_forward(ctx, w, ws.ff_in, ws);
      add(ws.ff_in, ws.ff_out, ws.s2);
      norm.forward(ctx, w.at(norm2_offset, 0), ws.s2, y, ws.norm2);
    }
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    if (gy.shape() != y.shape()) require_same_shape(type_name(), "output gradient", gy, "output", y);
    if (x.shape() != y.shape() || ws.s1.shape() != x.shape())
      throw value_error(type_name() + ": backward needs the workspace of a forward on the input of shape " +
                        shape_string(x.shape()));
    const Norm norm = layer_norm();
    if (norm_first) {
      // y = s1 + ff(norm2(s1)), s1 = x + sa(norm1(x))
      ff_backward(w, grads, ws.ff_in, gy, ws);
      norm.backward(w.at(norm2_offset, 0), grads + norm2_offset, ws.s1, ws.ff_in, ws.g_ff_in, &ws.g_s1, ws.norm2);
      as_vector(ws.g_s1) += as_vector(gy);
      sa_backward(w, grads, ws.sa_in, ws.g_s1, &ws.g_sa_in, ws);  // norm1's parameters need it even without gx
      norm.backward(w.at(norm1_offset, 0), grads + norm1_offset, x, ws.sa_in, ws.g_sa_in, gx ? &ws.g_x : nullptr,
                    ws.norm1);
    } else {
      // y = norm2(h + ff(h)), h = norm1(x + sa(x))
      norm.backward(w.at(norm2_offset, 0), grads + norm2_offset, ws.s2, y, gy, &ws.g_s2, ws.norm2);
      ff_backward(w, grads, ws.ff_in, ws.g_s2, ws);
      as_vector(ws.g_ff_in) += as_vector(ws.g_s2);
      norm.backward(w.at(norm1_offset, 0), grads + norm1_offset, ws.s1, ws.ff_in, ws.g_ff_in, &ws.g_s1, ws.norm1);
      sa_backward(w, grads, x, ws.g_s1, gx ? &ws.g_x : nullptr, ws);
    }
    if (gx) {
      ensure_shape_like(*gx, x);
      as_vector(*gx) = as_vector(ws.g_s1) + as_vector(ws.g_x);
    }
  }

 private:
  [[nodiscard]] Attention self_attn() const { return Attention{dropout, causal}; }
  [[nodiscard]] Dropout<T> drop() const { return Dropout<T>{dropout, true}; }
  [[nodiscard]] Norm layer_norm() const { return Norm{layer_norm_eps}; }

  static void add(const Tensor<T>& a, const Tensor<T>& b, Tensor<T>& out) {
    ensure_shape_like(out, a);
    as_vector(out) = as_vector(a) + as_vector(b);
  }

  // The self-attention block: ws.sa_out = dropout1(self_attn(in)). Child streams: 0 attention, 1 dropout1.
  void sa_forward(const Context& ctx, Weights<T> w, const Tensor<T>& in, workspace_type& ws) const {
    self_attn().forward(ctx.child(0), w.at(self_attn_offset, 0), in, ws.attn_out, ws.attn);
    drop().forward(ctx.child(1), {}, ws.attn_out, ws.sa_out, ws.drop1);
  }
  void sa_backward(Weights<T> w, T* grads, const Tensor<T>& in, const Tensor<T>& g_out, Tensor<T>* g_in,
                   workspace_type& ws) const {
    drop().backward({}, nullptr, ws.attn_out, ws.sa_out, g_out, &ws.g_attn_out, ws.drop1);
    self_attn().backward(w.at(self_attn_offset, 0), grads + self_attn_offset, in, ws.attn_out, ws.g_attn_out, g_in,
                         ws.attn);
  }

  // The feed-forward block: ws.ff_out = dropout2(linear2(dropout(relu(linear1(in))))). Streams 2 dropout, 3 dropout2.
  void ff_forward(const Context& ctx, Weights<T> w, const Tensor<T>& in, workspace_type& ws) const {
    Linear1{}.forward(ctx, w.at(linear1_offset, 0), in, ws.hidden, ws.plain);
    ReLU<T>{}.forward(ctx, {}, ws.hidden, ws.hidden_relu, ws.plain);
    drop().forward(ctx.child(2), {}, ws.hidden_relu, ws.hidden_drop, ws.drop);
    Linear2{}.forward(ctx, w.at(linear2_offset, 0), ws.hidden_drop, ws.ff_lin, ws.plain);
    drop().forward(ctx.child(3), {}, ws.ff_lin, ws.ff_out, ws.drop2);
  }
  // Writes ws.g_ff_in, the gradient w.r.t. the block's input.
  void ff_backward(Weights<T> w, T* grads, const Tensor<T>& in, const Tensor<T>& g_out, workspace_type& ws) const {
    drop().backward({}, nullptr, ws.ff_lin, ws.ff_out, g_out, &ws.g_ff_lin, ws.drop2);
    Linear2{}.backward(w.at(linear2_offset, 0), grads + linear2_offset, ws.hidden_drop, ws.ff_lin, ws.g_ff_lin,
                       &ws.g_hidden_drop, ws.plain);
    drop().backward({}, nullptr, ws.hidden_relu, ws.hidden_drop, ws.g_hidden_drop, &ws.g_hidden_relu, ws.drop);
    ReLU<T>{}.backward({}, nullptr, ws.hidden, ws.hidden_relu, ws.g_hidden_relu, &ws.g_hidden, ws.plain);
    Linear1{}.backward(w.at(linear1_offset, 0), grads + linear1_offset, in, ws.hidden, ws.g_hidden, &ws.g_ff_in,
                       ws.plain);
  }
};

}  // namespace freemo::nn
