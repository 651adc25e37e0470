// Model<Net>: an nn layer together with its memory (a ParameterStore: parameters, gradients and running statistics,
// each in ONE contiguous buffer with named views), and its forward and backward. `forward` is const: a trained model
// is shared by threads, each passing its own workspace.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/nn/layer.hpp"
#include "freemo/nn/parameter_store.hpp"

namespace freemo::nn {

template <class Net>
class Model : public ParameterStore<Net> {
  static_assert(check_layer<Net>(), "freemo::nn::Model: Net must satisfy freemo::nn::Layer");
  using Store = ParameterStore<Net>;

 public:
  using typename Store::scalar_type;
  using typename Store::T;
  using workspace_type = workspace_t<Net>;

  /// Allocates the memory and initialises it as PyTorch would, from `seed`.
  explicit Model(Net net = Net{}, std::uint64_t seed = 0) : Store(std::move(net), seed) {}

  /// The parameter called `name`, or an error listing what exists (buffer(name) likewise).
  [[nodiscard]] TensorView<T> parameter(std::string_view name) { return this->parameter_view(name); }
  [[nodiscard]] TensorView<const T> parameter(std::string_view name) const { return this->parameter_view(name); }
  [[nodiscard]] TensorView<T> gradient(std::string_view name) { return this->gradient_view(name); }

  /// y = net(x). Const and thread-safe with one workspace per thread; running statistics are left unchanged.
  void forward(const Context& ctx, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    this->net_.forward(ctx, this->weights(), x, y, ws);
  }
  /// Training forward: as `forward`, and updates running statistics when `ctx.training`.
  void train_forward(const Context& ctx, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) {
    this->net_.forward(ctx, ctx.training ? this->training_weights() : this->weights(), x, y, ws);
  }
  /// Accumulates d(loss)/d(parameters) into `gradients()` and writes d(loss)/dx into `*gx` (when not null).
  void backward(const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx, workspace_type& ws) {
    this->net_.backward(this->weights(), this->grads_.data(), x, y, gy, gx, ws);
  }
};

}  // namespace freemo::nn
