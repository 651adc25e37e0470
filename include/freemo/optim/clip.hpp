// Gradient-norm clipping over one flat span of gradients, as torch.nn.utils.clip_grad_norm_ 1.13: the norm is over
// all gradients together, clip_coef = max_norm / (total + 1e-6), and every gradient is multiplied by
// min(clip_coef, 1). FreeMo clips the L2 norm over all parameters at 5 (official trainer/Trainer.py).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <type_traits>

#include "freemo/core/error.hpp"
#include "freemo/optim/vector_kernels.hpp"

namespace freemo::optim {

namespace detail {
/// The sum of g^2 in double: on AVX-512 for float in 32 running sums (vector_kernels.hpp), elsewhere in order. Either
/// way the value depends on the gradients only.
template <class T>
double sum_of_squares(std::span<const T> grads) {
#if FREEMO_HAVE_OPTIM_AVX512
  if constexpr (std::is_same_v<std::remove_const_t<T>, float>)
    if (optim_avx512_supported()) return sum_of_squares_avx512(grads.data(), grads.size());
#endif
  double total = 0.0;
  for (T g : grads) total += static_cast<double>(g) * static_cast<double>(g);
  return total;
}
}  // namespace detail

/// Scales `grads` in place so that their `norm_type`-norm is at most `max_norm`; returns the norm before clipping.
/// `norm_type` is any p > 0 or infinity (the largest |g|). Sums are accumulated in double (torch accumulates in the
/// gradients' precision, so the float32 norm may differ in its last bits; the 2-norm's sum of squares runs in 32
/// partial sums on AVX-512). An empty span has norm 0.
/// error_if_nonfinite: a NaN or infinite norm throws value_error and leaves `grads` untouched; otherwise such a
/// norm is used as torch does (the gradients become NaN or zero).
template <class T>
double clip_grad_norm(std::span<T> grads, double max_norm, double norm_type = 2.0, bool error_if_nonfinite = false) {
  if (!(norm_type > 0.0))
    throw value_error("clip_grad_norm: norm_type must be positive or infinity, got " + std::to_string(norm_type));
  if (grads.empty()) return 0.0;
  double total = 0.0;
  if (std::isinf(norm_type)) {
    for (T g : grads) {
      const double a = std::abs(static_cast<double>(g));
      if (std::isnan(a)) {
        total = a;
        break;
      }
      total = std::max(total, a);
    }
  } else if (norm_type == 2.0) {
    total = detail::sum_of_squares(std::span<const T>(grads));
    total = std::sqrt(total);
  } else if (norm_type == 1.0) {
    for (T g : grads) total += std::abs(static_cast<double>(g));
  } else {
    for (T g : grads) total += std::pow(std::abs(static_cast<double>(g)), norm_type);
    total = std::pow(total, 1.0 / norm_type);
  }
  if (error_if_nonfinite && !std::isfinite(total))
    throw value_error("clip_grad_norm: the total norm of order " + std::to_string(norm_type) +
                      " of the gradients is non-finite, so it cannot be clipped");
  // torch: clip_coef = max_norm / (total_norm + 1e-6) on a tensor of the gradients' type, where python's
  // `float / tensor` is `tensor.reciprocal() * float`; then clamp(max=1), which keeps a NaN.
  const T coef = (T(1) / (static_cast<T>(total) + static_cast<T>(1e-6))) * static_cast<T>(max_norm);
  const T clamped = coef > T(1) ? T(1) : coef;
  for (T& g : grads) g *= clamped;
  return total;
}

}  // namespace freemo::optim
