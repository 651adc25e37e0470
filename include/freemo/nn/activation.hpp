// Element-wise activations: ReLU, LeakyReLU, Tanh, Sigmoid (torch.nn semantics, any shape).
#pragma once

#include <cmath>
#include <string>

#include "freemo/nn/layer.hpp"

namespace freemo::nn {

namespace detail {
/// Applies `f(x)` element-wise into `y` and `g(x, y, gy)` into `gx`: the shared body of every activation.
template <class T, class F>
void map_forward(const Tensor<T>& x, Tensor<T>& y, F f) {
  ensure_shape_like(y, x);
  const T* xp = x.data();
  T* yp = y.data();
  const std::size_t n = x.size();
  for (std::size_t i = 0; i < n; ++i) yp[i] = f(xp[i]);
}
template <class T, class G>
void map_backward(const char* who, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx, G g) {
  if (!gx) return;
  require_same_shape(who, "output gradient", gy, "output", y);
  ensure_shape_like(*gx, x);
  const T* xp = x.data();
  const T* yp = y.data();
  const T* gp = gy.data();
  T* op = gx->data();
  const std::size_t n = x.size();
  for (std::size_t i = 0; i < n; ++i) op[i] = g(xp[i], yp[i], gp[i]);
}
}  // namespace detail

/// max(0, x). The gradient at exactly 0 is 0, as in PyTorch.
template <class T = float>
struct ReLU {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static std::string type_name() { return "ReLU"; }
  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    detail::map_forward(x, y, [](T v) { return v > T(0) ? v : T(0); });
  }
  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    detail::map_backward("ReLU", x, y, gy, gx, [](T, T out, T g) { return out > T(0) ? g : T(0); });
  }
};

/// x for x > 0, slope * x otherwise (torch.nn.LeakyReLU, default slope 0.01; FreeMo's Audio2Pose uses 0.2).
template <class T = float>
struct LeakyReLU {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  T negative_slope = T(0.01);
  static std::string type_name() { return "LeakyReLU"; }
  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    const T s = negative_slope;
    detail::map_forward(x, y, [s](T v) { return v > T(0) ? v : v * s; });
  }
  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    const T s = negative_slope;
    detail::map_backward("LeakyReLU", x, y, gy, gx, [s](T in, T, T g) { return in > T(0) ? g : g * s; });
  }
};

template <class T = float>
struct Tanh {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static std::string type_name() { return "Tanh"; }
  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    detail::map_forward(x, y, [](T v) { return std::tanh(v); });
  }
  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    detail::map_backward("Tanh", x, y, gy, gx, [](T, T out, T g) { return g * (T(1) - out * out); });
  }
};

/// 1 / (1 + exp(-x)), evaluated without overflow for large |x|.
template <class T>
T sigmoid(T v) {
  if (v >= T(0)) return T(1) / (T(1) + std::exp(-v));
  const T e = std::exp(v);
  return e / (T(1) + e);
}

template <class T = float>
struct Sigmoid {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static std::string type_name() { return "Sigmoid"; }
  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    detail::map_forward(x, y, [](T v) { return sigmoid(v); });
  }
  void backward(Weights<T>, T*, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    detail::map_backward("Sigmoid", x, y, gy, gx, [](T, T out, T g) { return g * out * (T(1) - out); });
  }
};

/// Passes its input through (the shortcut of a plain residual block).
template <class T = float>
struct Identity {
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static std::string type_name() { return "Identity"; }
  void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const { y = x; }
  void backward(Weights<T>, T*, const Tensor<T>&, const Tensor<T>&, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    if (gx) *gx = gy;
  }
};

}  // namespace freemo::nn
