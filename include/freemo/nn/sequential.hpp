// Sequential<L0, L1, ...>: layers applied in order, held in one flat std::tuple (no nesting of types), with
// compile-time offsets into the model's flat parameter memory. Names follow torch.nn.Sequential: "0.weight", ...
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <tuple>
#include <utility>

#include "freemo/core/traits.hpp"
#include "freemo/nn/layer.hpp"

namespace freemo::nn {

template <class... Ls>
struct Sequential {
  static_assert(sizeof...(Ls) > 0, "freemo::nn::Sequential needs at least one layer");
  static_assert((check_layer<Ls>() && ...), "freemo::nn::Sequential: every element must satisfy freemo::nn::Layer");

  using scalar_type = typename std::tuple_element_t<0, std::tuple<Ls...>>::scalar_type;
  static_assert((std::is_same_v<typename Ls::scalar_type, scalar_type> && ...),
                "freemo::nn::Sequential: all layers must use the same scalar_type");
  using T = scalar_type;

  static constexpr std::size_t size = sizeof...(Ls);
  static constexpr std::array<std::size_t, size> param_offsets =
      exclusive_prefix_sums<size>({parameter_count_v<Ls>...});
  static constexpr std::array<std::size_t, size> buffer_offsets =
      exclusive_prefix_sums<size>({buffer_count_v<Ls>...});
  static constexpr std::size_t parameter_count = (parameter_count_v<Ls> + ...);
  static constexpr std::size_t buffer_count = (buffer_count_v<Ls> + ...);

  struct workspace_type {
    std::tuple<workspace_t<Ls>...> layers;
    std::array<Tensor<T>, size - 1> activations;  ///< output of layer i (input of layer i + 1)
    std::array<Tensor<T>, size - 1> gradients;    ///< gradient with respect to activations[i]
  };

  std::tuple<Ls...> layers;

  Sequential() = default;
  explicit Sequential(Ls... ls) : layers(std::move(ls)...) {}

  template <std::size_t I>
  auto& get() { return std::get<I>(layers); }
  template <std::size_t I>
  const auto& get() const { return std::get<I>(layers); }

  static const std::string& type_name() {
    static const std::string name = [] {
      std::string s = "Sequential<";
      std::size_t i = 0;
      ((s += (i++ ? "," : "") + layer_type_name<Ls>()), ...);
      return s + ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    for_each([&]<std::size_t I>(const auto& layer) {
      describe_layer(layer, table, scope.child(std::to_string(I), param_offsets[I], buffer_offsets[I]));
    });
  }

  void initialize(T* params, T* buffers, Rng& rng) const {
    for_each([&]<std::size_t I>(const auto& layer) {
      initialize_layer(layer, params + param_offsets[I], buffers ? buffers + buffer_offsets[I] : nullptr, rng);
    });
  }

  void forward(const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, workspace_type& ws) const {
    for_each([&]<std::size_t I>(const auto& layer) {
      const Tensor<T>& in = input_of<I>(x, ws);
      Tensor<T>& out = output_of<I>(y, ws);
      layer.forward(ctx.child(I), w.at(param_offsets[I], buffer_offsets[I]), in, out, std::get<I>(ws.layers));
    });
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx,
                workspace_type& ws) const {
    for_each_reversed([&]<std::size_t I>(const auto& layer) {
      const Tensor<T>* g_out = &gy;
      const Tensor<T>* out = &y;
      Tensor<T>* g_in = gx;
      if constexpr (I + 1 < size) {
        out = &ws.activations[I];
        g_out = &ws.gradients[I];
      }
      if constexpr (I > 0) g_in = &ws.gradients[I - 1];
      layer.backward(w.at(param_offsets[I], buffer_offsets[I]), grads + param_offsets[I], input_of<I>(x, ws), *out,
                     *g_out, g_in, std::get<I>(ws.layers));
    });
  }

 private:
  template <std::size_t I>
  static const Tensor<T>& input_of(const Tensor<T>& x, const workspace_type& ws) {
    if constexpr (I == 0)
      return x;
    else
      return ws.activations[I - 1];
  }
  template <std::size_t I>
  static Tensor<T>& output_of(Tensor<T>& y, workspace_type& ws) {
    if constexpr (I + 1 == size)
      return y;
    else
      return ws.activations[I];
  }
  template <class F>
  void for_each(F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (f.template operator()<I>(std::get<I>(layers)), ...);
    }(std::make_index_sequence<size>{});
  }
  template <class F>
  void for_each_reversed(F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (f.template operator()<size - 1 - I>(std::get<size - 1 - I>(layers)), ...);
    }(std::make_index_sequence<size>{});
  }
};

}  // namespace freemo::nn
