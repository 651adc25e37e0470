// The layer contract. A layer is an immutable description (compile-time widths, run-time settings such as a slope);
// its parameters, running statistics and per-call workspace live outside it, so one trained model is `const` and can
// be called from several threads at once, each with its own workspace.
//
// What a layer `L` provides (see `check_layer<L>()` for the messages a violation gives):
//   using scalar_type = T;                 // float or double
//   using workspace_type = W;              // default-constructible; forward fills it, backward reads it
//   static constexpr std::size_t parameter_count;  // trainable scalars (optional, default 0)
//   static constexpr std::size_t buffer_count;     // running statistics (optional, default 0)
//   void forward(const Context&, Weights<T>, const Tensor<T>& x, Tensor<T>& y, W&) const;
//   void backward(Weights<T>, T* grads, const Tensor<T>& x, const Tensor<T>& y, const Tensor<T>& gy,
//                 Tensor<T>* gx, W&) const;
//   void describe(ParameterTable&, const Scope&) const;        // names and shapes (needed when it has any)
//   void initialize(T* params, T* buffers, Rng&) const;         // PyTorch's default initialisation (likewise)
//
// Gradient conventions (as PyTorch's autograd): parameter gradients are ACCUMULATED into `grads` (+=), so a layer
// used several times in one step sums its contributions; the input gradient is WRITTEN into `*gx` (=), and `gx` may
// be null when the caller does not need it (the first layer of a network), which skips that work.
#pragma once

#include <concepts>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::nn {

/// Per-call settings of a forward pass.
struct Context {
  bool training = false;    ///< training mode: batch statistics in BatchNorm, masks in Dropout
  std::uint64_t seed = 0;   ///< seed of this call's random streams (Dropout); the caller varies it per step

  /// The context of the `index`-th child of a composite layer: the same mode, an independent random stream.
  [[nodiscard]] Context child(std::size_t index) const {
    return Context{training, mix_seed(seed ^ (0xd1b54a32d192ed03ULL * (index + 1)))};
  }
};

/// Where a layer finds its slice of the model's parameter and buffer memory.
template <class T>
struct Weights {
  const T* params = nullptr;   ///< the layer's parameters, in the order `describe` lists them
  const T* buffers = nullptr;  ///< running statistics read in evaluation mode
  T* running = nullptr;        ///< where a training-mode forward writes updated statistics; null leaves them as is

  [[nodiscard]] Weights at(std::size_t param_offset, std::size_t buffer_offset) const {
    return Weights{params ? params + param_offset : nullptr, buffers ? buffers + buffer_offset : nullptr,
                   running ? running + buffer_offset : nullptr};
  }
};

/// One named tensor inside a model's flat parameter (or buffer) memory.
struct TensorInfo {
  std::string name;      ///< dotted path, as PyTorch's state_dict names it ("body.0.weight")
  Shape shape;           ///< PyTorch's shape for that tensor
  std::size_t offset{};  ///< first element in the flat memory
  [[nodiscard]] std::size_t size() const { return element_count(shape); }
};

/// The named views of a model: every parameter and every buffer with its offset and shape.
struct ParameterTable {
  std::vector<TensorInfo> parameters;
  std::vector<TensorInfo> buffers;
};

/// A position inside a composite layer: its name prefix and where its memory starts.
struct Scope {
  std::string prefix;
  std::size_t param_offset = 0;
  std::size_t buffer_offset = 0;

  [[nodiscard]] Scope child(std::string_view name, std::size_t param_off, std::size_t buffer_off) const {
    return Scope{prefix + std::string(name) + ".", param_offset + param_off, buffer_offset + buffer_off};
  }
  void add_parameter(ParameterTable& table, std::string_view name, Shape shape, std::size_t offset) const {
    table.parameters.push_back({prefix + std::string(name), std::move(shape), param_offset + offset});
  }
  void add_buffer(ParameterTable& table, std::string_view name, Shape shape, std::size_t offset) const {
    table.buffers.push_back({prefix + std::string(name), std::move(shape), buffer_offset + offset});
  }
};

/// Workspace of a layer that keeps nothing between forward and backward.
struct NoWorkspace {};

// ---- traits with defaults for the optional members ------------------------------------------------------------------

template <class L>
constexpr std::size_t parameter_count_v = [] {
  if constexpr (requires { L::parameter_count; })
    return static_cast<std::size_t>(L::parameter_count);
  else
    return std::size_t{0};
}();

template <class L>
constexpr std::size_t buffer_count_v = [] {
  if constexpr (requires { L::buffer_count; })
    return static_cast<std::size_t>(L::buffer_count);
  else
    return std::size_t{0};
}();

namespace detail {
template <class L, class T = typename L::scalar_type, class W = typename L::workspace_type>
concept has_forward = requires(const L& l, const Context& ctx, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, W& ws) {
  l.forward(ctx, w, x, y, ws);
};
template <class L, class T = typename L::scalar_type, class W = typename L::workspace_type>
concept has_backward = requires(const L& l, Weights<T> w, T* g, const Tensor<T>& x, const Tensor<T>& y,
                                const Tensor<T>& gy, Tensor<T>* gx, W& ws) { l.backward(w, g, x, y, gy, gx, ws); };
template <class L>
concept has_describe = requires(const L& l, ParameterTable& t, const Scope& s) { l.describe(t, s); };
template <class L, class T = typename L::scalar_type>
concept has_initialize = requires(const L& l, T* p, T* b, Rng& rng) { l.initialize(p, b, rng); };
}  // namespace detail

/// The contract every layer, and every composition of layers, satisfies.
template <class L>
concept Layer = requires { typename L::scalar_type; typename L::workspace_type; } &&
                std::floating_point<typename L::scalar_type> &&
                std::default_initializable<typename L::workspace_type> && detail::has_forward<L> &&
                detail::has_backward<L> &&
                ((parameter_count_v<L> == 0 && buffer_count_v<L> == 0) ||
                 (detail::has_describe<L> && detail::has_initialize<L>));

/// Checks `L` against the contract requirement by requirement, so a violation reads as one sentence saying what is
/// missing rather than a page of template instantiations. Composites call it on each element.
template <class L>
consteval bool check_layer() {
  constexpr bool has_scalar = requires { typename L::scalar_type; };
  static_assert(has_scalar, "freemo layer contract: the type has no member `using scalar_type = float;` (or double)");
  constexpr bool has_workspace = requires { typename L::workspace_type; };
  static_assert(has_workspace,
                "freemo layer contract: the type has no member `using workspace_type = ...;` "
                "(use freemo::nn::NoWorkspace when forward keeps nothing for backward)");
  if constexpr (has_scalar && has_workspace) {
    static_assert(std::floating_point<typename L::scalar_type>,
                  "freemo layer contract: scalar_type must be a floating-point type (float or double)");
    static_assert(std::default_initializable<typename L::workspace_type>,
                  "freemo layer contract: workspace_type must be default-constructible");
    static_assert(detail::has_forward<L>,
                  "freemo layer contract: missing `void forward(const Context&, Weights<T>, const Tensor<T>& x, "
                  "Tensor<T>& y, workspace_type&) const`");
    static_assert(detail::has_backward<L>,
                  "freemo layer contract: missing `void backward(Weights<T>, T* grads, const Tensor<T>& x, const "
                  "Tensor<T>& y, const Tensor<T>& gy, Tensor<T>* gx, workspace_type&) const`");
    if constexpr (parameter_count_v<L> != 0 || buffer_count_v<L> != 0) {
      static_assert(detail::has_describe<L>,
                    "freemo layer contract: a layer with parameters needs `void describe(ParameterTable&, const "
                    "Scope&) const` naming them");
      static_assert(detail::has_initialize<L>,
                    "freemo layer contract: a layer with parameters needs `void initialize(T* params, T* buffers, "
                    "Rng&) const`");
    }
  }
  return Layer<L>;
}

/// The workspace type of a layer.
template <class L>
using workspace_t = typename L::workspace_type;

/// Describe and initialise, doing nothing for a layer without parameters.
template <class L>
void describe_layer(const L& layer, ParameterTable& table, const Scope& scope) {
  if constexpr (detail::has_describe<L>) layer.describe(table, scope);
}
template <class L, class T>
void initialize_layer(const L& layer, T* params, T* buffers, Rng& rng) {
  if constexpr (detail::has_initialize<L>) layer.initialize(params, buffers, rng);
}

/// A readable name of a layer type for checkpoints and messages: `L::type_name()` when it has one.
template <class L>
std::string layer_type_name() {
  if constexpr (requires { { L::type_name() } -> std::convertible_to<std::string>; })
    return std::string(L::type_name());
  else
    return "custom";
}

/// Name of a scalar type as it appears in messages and checkpoints.
template <class T>
constexpr const char* scalar_name() {
  if constexpr (std::is_same_v<T, float>)
    return "float32";
  else if constexpr (std::is_same_v<T, double>)
    return "float64";
  else
    return "unknown";
}

}  // namespace freemo::nn
