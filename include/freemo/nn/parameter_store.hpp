// ParameterStore<Net>: the one owner of a network's memory. Parameters, their gradients and the running statistics
// (buffers: BatchNorm's running mean and variance) each live in ONE contiguous buffer, with named views from
// `table()`, so optimisers, gradient clipping and checkpoints (io/checkpoint.hpp) walk a single span. Net is any
// description with a scalar_type that names and initialises its memory (describe / initialize, optional without
// any): an nn layer (nn::Model<Net> adds its forward and backward) or a whole FreeMo (model::Parameters<Net> adds
// its objective).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/nn/layer.hpp"

namespace freemo::nn {

/// A named tensor inside a model's memory, viewed in place.
template <class T>
struct TensorView {
  const TensorInfo* info = nullptr;
  std::span<T> values;
};

template <class Net>
class ParameterStore {
 public:
  using net_type = Net;
  using scalar_type = typename Net::scalar_type;
  using T = scalar_type;
  static constexpr std::size_t parameter_count = parameter_count_v<Net>;
  static constexpr std::size_t buffer_count = buffer_count_v<Net>;

  /// Allocates the memory and initialises it as PyTorch would, from `seed`.
  explicit ParameterStore(Net net = Net{}, std::uint64_t seed = 0)
      : net_(std::move(net)), params_(parameter_count), grads_(parameter_count), buffers_(buffer_count) {
    describe_layer(net_, table_, Scope{});
    reinitialize(seed);
  }

  void reinitialize(std::uint64_t seed) {
    Rng rng(seed);
    initialize_layer(net_, params_.data(), buffers_.data(), rng);
  }

  [[nodiscard]] const Net& net() const { return net_; }
  [[nodiscard]] static std::string type_name() { return layer_type_name<Net>(); }

  [[nodiscard]] std::span<T> parameters() { return params_; }
  [[nodiscard]] std::span<const T> parameters() const { return params_; }
  [[nodiscard]] std::span<T> gradients() { return grads_; }
  [[nodiscard]] std::span<const T> gradients() const { return grads_; }
  [[nodiscard]] std::span<T> buffers() { return buffers_; }
  [[nodiscard]] std::span<const T> buffers() const { return buffers_; }

  /// Every parameter and buffer, by name, offset and shape.
  [[nodiscard]] const ParameterTable& table() const { return table_; }

  /// The parameter, gradient or buffer called `name`, or an error listing what exists.
  [[nodiscard]] TensorView<T> parameter_view(std::string_view name) {
    return find<T>(name, params_, table_.parameters);
  }
  [[nodiscard]] TensorView<const T> parameter_view(std::string_view name) const {
    return find<const T>(name, params_, table_.parameters);
  }
  [[nodiscard]] TensorView<T> gradient_view(std::string_view name) { return find<T>(name, grads_, table_.parameters); }
  [[nodiscard]] TensorView<T> buffer(std::string_view name) { return find<T>(name, buffers_, table_.buffers); }
  [[nodiscard]] TensorView<const T> buffer(std::string_view name) const {
    return find<const T>(name, buffers_, table_.buffers);
  }

  void zero_grad() { std::fill(grads_.begin(), grads_.end(), T(0)); }

  /// Read-only weights: a forward with them never changes the model, in either mode.
  [[nodiscard]] Weights<T> weights() const { return Weights<T>{params_.data(), buffers_.data(), nullptr}; }
  /// Weights whose running statistics a training-mode forward updates (BatchNorm).
  [[nodiscard]] Weights<T> training_weights() { return Weights<T>{params_.data(), buffers_.data(), buffers_.data()}; }

 protected:
  template <class V, class Buffer>
  static TensorView<V> find(std::string_view name, Buffer& buffer, const std::vector<TensorInfo>& infos) {
    for (const auto& info : infos)
      if (info.name == name) return TensorView<V>{&info, std::span<V>(buffer.data() + info.offset, info.size())};
    std::string known;
    for (const auto& info : infos) known += (known.empty() ? "" : ", ") + info.name;
    throw value_error("no tensor named '" + std::string(name) + "' in " + type_name() + " (it has: " + known + ")");
  }

  Net net_;
  AlignedVector<T> params_, grads_, buffers_;
  ParameterTable table_;
};

}  // namespace freemo::nn
