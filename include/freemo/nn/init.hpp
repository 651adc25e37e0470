// PyTorch's default initialisations, so a freshly made model has the statistics of a freshly made PyTorch module.
#pragma once

#include <cmath>
#include <cstddef>

#include "freemo/core/random.hpp"

namespace freemo::nn {

/// Fills n values with U(-bound, bound).
template <class T>
void fill_uniform(T* data, std::size_t n, double bound, Rng& rng) {
  for (std::size_t i = 0; i < n; ++i) data[i] = static_cast<T>(rng.uniform(-bound, bound));
}

template <class T>
void fill_constant(T* data, std::size_t n, T value) {
  for (std::size_t i = 0; i < n; ++i) data[i] = value;
}

/// torch.nn.init.kaiming_uniform_(w, a=sqrt(5)), the default of Linear and Conv1d weights: the bound
/// gain * sqrt(3 / fan_in) with gain = sqrt(2 / (1 + a^2)) simplifies to 1 / sqrt(fan_in).
template <class T>
void kaiming_uniform_default(T* data, std::size_t n, std::size_t fan_in, Rng& rng) {
  fill_uniform(data, n, fan_in ? 1.0 / std::sqrt(static_cast<double>(fan_in)) : 0.0, rng);
}

/// The default bias initialisation of Linear and Conv1d: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
template <class T>
void bias_uniform_default(T* data, std::size_t n, std::size_t fan_in, Rng& rng) {
  fill_uniform(data, n, fan_in ? 1.0 / std::sqrt(static_cast<double>(fan_in)) : 0.0, rng);
}

}  // namespace freemo::nn
