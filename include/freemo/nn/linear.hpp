// Linear<In, Out>: y = x W^T + b over the last dimension, as torch.nn.Linear (any number of leading dimensions).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "freemo/nn/flops.hpp"
#include "freemo/nn/init.hpp"
#include "freemo/nn/layer.hpp"
#include "freemo/nn/products.hpp"

namespace freemo::nn {

template <std::size_t In, std::size_t Out, class T = float, bool Bias = true>
struct Linear {
  static_assert(In > 0 && Out > 0, "freemo::nn::Linear: In and Out must be positive");
  using scalar_type = T;
  using workspace_type = NoWorkspace;
  static constexpr std::size_t in_features = In;
  static constexpr std::size_t out_features = Out;
  static constexpr std::size_t weight_offset = 0;
  static constexpr std::size_t bias_offset = In * Out;
  static constexpr std::size_t parameter_count = In * Out + (Bias ? Out : 0);

  static const std::string& type_name() {
    static const std::string name = [] {
      return "Linear<" + std::to_string(In) + "," + std::to_string(Out) + (Bias ? "" : ",nobias") + ">";
    }();
    return name;
  }

  void describe(ParameterTable& table, const Scope& scope) const {
    scope.add_parameter(table, "weight", {Out, In}, weight_offset);
    if constexpr (Bias) scope.add_parameter(table, "bias", {Out}, bias_offset);
  }

  void initialize(T* params, T*, Rng& rng) const {
    kaiming_uniform_default(params + weight_offset, In * Out, In, rng);
    if constexpr (Bias) bias_uniform_default(params + bias_offset, Out, In, rng);
  }

  void forward(const Context&, Weights<T> w, const Tensor<T>& x, Tensor<T>& y, NoWorkspace&) const {
    if (x.dimension() == 0 || x.shape().back() != In)  // the name is built only for the message
      require_last_dim("Linear<" + std::to_string(In) + "," + std::to_string(Out) + ">", "input", x, In);
    ensure_shape_like_with_last(y, x, Out);
    auto X = as_matrix(x);
    auto Y = as_matrix(y);
    const auto W = matrix_at(w.params + weight_offset, Out, In);
    count_flops(2 * static_cast<std::uint64_t>(X.rows()) * In * Out);  // flops.hpp
    detail::product<detail::Op::none, detail::Op::transpose>(Y, X, W, false, detail::WeightOperand::b);
    if constexpr (Bias) Y.rowwise() += vector_at(w.params + bias_offset, Out).transpose();
  }

  void backward(Weights<T> w, T* grads, const Tensor<T>& x, const Tensor<T>&, const Tensor<T>& gy, Tensor<T>* gx,
                NoWorkspace&) const {
    require_last_dim(type_name(), "output gradient", gy, Out);
    auto X = as_matrix(x);
    auto GY = as_matrix(gy);
    auto GW = matrix_at(grads + weight_offset, Out, In);
    if (X.rows() == 1) {
      // One row: a rank-1 update, row by row. Eigen's GEMM with inner size 1 takes almost twice as long. (It is
      // float in the bf16 precision too: an outer product has no sums for bf16 operands to speed up.)
      for (Eigen::Index o = 0; o < GW.rows(); ++o) GW.row(o) += GY(0, o) * X.row(0);
    } else {
      detail::product<detail::Op::transpose, detail::Op::none>(GW, GY, X, true);
    }
    if constexpr (Bias) vector_at(grads + bias_offset, Out) += GY.colwise().sum().transpose();
    if (gx) {
      ensure_shape_like(*gx, x);
      detail::product<detail::Op::none, detail::Op::none>(as_matrix(*gx), GY, matrix_at(w.params + weight_offset, Out, In),
                                                          false, detail::WeightOperand::b);
    }
  }
};

}  // namespace freemo::nn
