// Residual<Body, Shortcut>: y = body(x) + shortcut(x), and FreeMo's ResBlock.
#pragma once

#include <cstddef>
#include <string>

#include "freemo/nn/activation.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/sequential.hpp"

namespace freemo::nn {

/// y = body(x) + shortcut(x). Both branches see the same input and must produce the same shape.
/// Parameter names: "body.*" then "shortcut.*".
template <class Body, class Shortcut = Identity<typename Body::scalar_type>>
struct Residual {
  static_assert(check_layer<Body>(), "freemo::nn::Residual: Body must satisfy freemo::nn::Layer");
  static_assert(check_layer<Shortcut>(), "freemo::nn::Residual: Shortcut must satisfy freemo::nn::Layer");
  static_assert(std::is_same_v<typename Body::scalar_type, typename Shortcut::scalar_type>,
                "freemo::nn::Residual: Body and Shortcut must use the same scalar_type");
  using scalar_type = typename Body::scalar_type;
  using T = scalar_type;
  static constexpr std::size_t parameter_count = parameter_count_v<Body> + parameter_count_v<Shortcut>;
  static constexpr std::size_t buffer_count = buffer_count_v<Body> + buffer_count_v<Shortcut>;

  struct workspace_type {
    workspace_t<Body> body;
    workspace_t<Shortcut> shortcut;
    Tensor<T> body_out, shortcut_out, grad_body, grad_shortcut;
  };

  Body body{};
  Shortcut shortcut{};

  static const std::string& type_name() {
    static const std::string name = [] {
      return "Residual<" + layer_type_name<Body>() + "," + layer_type_name<Shortcut>() + ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    describe_layer(body, table, scope.child("body", 0, 0));
    describe_layer(shortcut, table, scope.child("shortcut", parameter_count_v<Body>, buffer_count_v<Body>));
  }

  void initialize(T* params, T* buffers, Rng& rng) const {
    initialize_layer(body, params, buffers, rng);
    initialize_layer(shortcut, params + parameter_count_v<Body>, buffers ? buffers + buffer_count_v<Body> : nullptr,
                     rng);
  }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    body.forward(ctx.child(0), w, x, ws.body_out, ws.body);
    shortcut.forward(ctx.child(1), w.at(parameter_count_v<Body>, buffer_count_v<Body>), x, ws.shortcut_out,
                     ws.shortcut);
    require_same_shape("Residual", "body output", ws.body_out, "shortcut output", ws.shortcut_out);
    ensure_shape_like(y, ws.body_out);
    as_vector(y) = as_vector(ws.body_out) + as_vector(ws.shortcut_out);
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>&, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    body.backward(w, grads, x, ws.body_out, gy, gx ? &ws.grad_body : nullptr, ws.body);
    shortcut.backward(w.at(parameter_count_v<Body>, buffer_count_v<Body>), grads + parameter_count_v<Body>, x,
                      ws.shortcut_out, gy, gx ? &ws.grad_shortcut : nullptr, ws.shortcut);
    if (gx) {
      ensure_shape_like(*gx, x);
      as_vector(*gx) = as_vector(ws.grad_body) + as_vector(ws.grad_shortcut);
    }
  }
};

/// FreeMo's ResBlock(in, f) (official code `src/nets/layers.py` L976-1015, `ResNet_Block` in the 2021 release):
///   y = ReLU(L3(ReLU(L2(ReLU(L1(x)))))) + ReLU(Ls(x)),  L1: in->f/2, L2: f/2->f/2, L3: f/2->f, Ls: in->f.
/// Parameter names: body.{0,2,4}.{weight,bias} for L1..L3 and shortcut.0.{weight,bias} for Ls.
/// In the model it is always followed by LayerNorm(f); that is left to the caller (see the FreeMo branches).
template <std::size_t In, std::size_t F, class T = float>
using ResBlock = Residual<Sequential<Linear<In, F / 2, T>, ReLU<T>, Linear<F / 2, F / 2, T>, ReLU<T>,
                                     Linear<F / 2, F, T>, ReLU<T>>,
                          Sequential<Linear<In, F, T>, ReLU<T>>>;

}  // namespace freemo::nn
