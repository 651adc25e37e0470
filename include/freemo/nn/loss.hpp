// Losses of FreeMo's training objective, each returning its value and writing d(value)/d(input) (written, not
// accumulated; pass nullptr to skip), plus the VAE reparameterisation.
//
//   mse_loss             torch.nn.functional.mse_loss(reduction='mean'); with a mask, the mean over the selected
//                        elements only, i.e. FreeMo's `mse(pred[mask], gt[mask])` with mask = conf >= 0.01
//                        (official code src/losses/losses.py KeypointLoss)
//   l1_loss              torch.nn.functional.l1_loss(reduction='mean') (gradient sign(p - t), 0 at 0 as torch)
//   kl_standard_normal   KL(N(mu, exp(logvar)) || N(0, I)) per row, mean over rows (official KLLoss; paper L_vae)
//   reparameterize       z = mu + exp(0.5 logvar) * eps with the noise passed in (official `reparameterize`)
//
// Empty selections: torch returns NaN for the mean of zero elements; these losses return 0 with a zero gradient,
// so a batch whose mask selects nothing contributes nothing instead of poisoning the step.
// Sums are accumulated in double whatever T is.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <type_traits>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"

namespace freemo::nn {

/// Tensor<T> in a position that does not take part in deduction, so a plain `nullptr` can be passed there.
template <class T>
using out_t = std::type_identity_t<Tensor<T>>;

namespace detail {
template <class T>
void check_loss_inputs(const char* who, const Tensor<T>& pred, const Tensor<T>& target, const Tensor<T>* mask) {
  require_same_shape(who, "pred", pred, "target", target);
  if (mask) require_same_shape(who, "mask", *mask, "pred", pred);
}

/// Shared body of the element-wise mean losses: `f(d)` is the loss of one difference d = p - t, `g(d)` its derivative.
template <class T, class F, class G>
T masked_mean_loss(const char* who, const Tensor<T>& pred, const Tensor<T>& target, Tensor<T>* grad,
                   const Tensor<T>* mask, F f, G g) {
  check_loss_inputs(who, pred, target, mask);
  const std::size_t n = pred.size();
  const T* p = pred.data();
  const T* t = target.data();
  const T* m = mask ? mask->data() : nullptr;
  std::size_t count = 0;
  double sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (m && m[i] == T(0)) continue;
    ++count;
    sum += static_cast<double>(f(p[i] - t[i]));
  }
  if (grad) {
    ensure_shape_like(*grad, pred);
    T* gp = grad->data();
    const T scale = count ? T(1) / static_cast<T>(count) : T(0);
    for (std::size_t i = 0; i < n; ++i)
      gp[i] = (count == 0 || (m && m[i] == T(0))) ? T(0) : g(p[i] - t[i]) * scale;
  }
  return count ? static_cast<T>(sum / static_cast<double>(count)) : T(0);
}

template <class T>
std::size_t latent_rows(const char* who, const Tensor<T>& mu, const Tensor<T>& logvar) {
  require_same_shape(who, "mu", mu, "logvar", logvar);
  if (mu.dimension() == 0)
    throw shape_error(std::string(who) + ": mu has shape " + shape_string(mu.shape()) +
                      ", expected (..., latent) with rank >= 1");
  const std::size_t d = mu.shape().back();
  return d ? mu.size() / d : 0;
}

/// One row's KL divergence to N(0, I): -0.5 * sum_j (1 + logvar_j - mu_j^2 - exp(logvar_j)), summed in double.
template <class T>
T kl_row(const T* m, const T* lv, std::size_t d) {
  double s = 0.0;
  for (std::size_t j = 0; j < d; ++j) s += static_cast<double>(T(1) + lv[j] - m[j] * m[j] - std::exp(lv[j]));
  return static_cast<T>(-0.5 * s);
}
}  // namespace detail

/// Mean squared error over all elements, or, with `mask` (same shape; selected where mask != 0), over the selected
/// elements only. Empty selection: 0 and a zero gradient (torch: NaN).
template <class T>
T mse_loss(const Tensor<T>& pred, const Tensor<T>& target, out_t<T>* grad, const out_t<T>* mask = nullptr) {
  return detail::masked_mean_loss(
      "mse_loss", pred, target, grad, mask, [](T d) { return d * d; }, [](T d) { return T(2) * d; });
}

/// Mean absolute error, optionally masked as `mse_loss`. The gradient is sign(p - t) / count, 0 where p == t.
template <class T>
T l1_loss(const Tensor<T>& pred, const Tensor<T>& target, out_t<T>* grad, const out_t<T>* mask = nullptr) {
  return detail::masked_mean_loss(
      "l1_loss", pred, target, grad, mask, [](T d) { return std::abs(d); },
      [](T d) { return d > T(0) ? T(1) : (d < T(0) ? T(-1) : T(0)); });
}

/// Per-row KL divergences to N(0, I): rows are all leading dimensions, the last dimension is the latent.
/// Returns a tensor of shape (rows,) with KL_r = -0.5 * sum_d (1 + logvar - mu^2 - exp(logvar)).
/// FreeMo gates the KL term on these (loss 0 unless some row exceeds kl_tolerance).
template <class T>
Tensor<T> kl_standard_normal_rows(const Tensor<T>& mu, const Tensor<T>& logvar) {
  const std::size_t rows = detail::latent_rows("kl_standard_normal_rows", mu, logvar);
  const std::size_t d = rows ? mu.size() / rows : 0;
  Tensor<T> kl = Tensor<T>::from_shape({rows});
  for (std::size_t r = 0; r < rows; ++r) kl.data()[r] = detail::kl_row(mu.data() + r * d, logvar.data() + r * d, d);
  return kl;
}

/// Whether some row's KL divergence to N(0, I) (as kl_standard_normal_rows computes it) exceeds `tolerance`,
/// without forming the rows.
template <class T>
bool some_kl_row_exceeds(const Tensor<T>& mu, const Tensor<T>& logvar, double tolerance) {
  const std::size_t rows = detail::latent_rows("kl_standard_normal_rows", mu, logvar);
  const std::size_t d = rows ? mu.size() / rows : 0;
  for (std::size_t r = 0; r < rows; ++r)
    if (static_cast<double>(detail::kl_row(mu.data() + r * d, logvar.data() + r * d, d)) > tolerance) return true;
  return false;
}

/// Mean over rows of the per-row KL divergence to N(0, I) (official KLLoss). Gradients (written, nullptr to skip):
/// d/dmu = mu / rows, d/dlogvar = 0.5 (exp(logvar) - 1) / rows. No rows: 0 and zero gradients.
template <class T>
T kl_standard_normal(const Tensor<T>& mu, const Tensor<T>& logvar, out_t<T>* grad_mu, out_t<T>* grad_logvar) {
  const std::size_t rows = detail::latent_rows("kl_standard_normal", mu, logvar);
  const T* m = mu.data();
  const T* lv = logvar.data();
  const std::size_t n = mu.size();
  double s = 0.0;
  for (std::size_t j = 0; j < n; ++j) s += static_cast<double>(T(1) + lv[j] - m[j] * m[j] - std::exp(lv[j]));
  const T scale = rows ? T(1) / static_cast<T>(rows) : T(0);
  if (grad_mu) {
    ensure_shape_like(*grad_mu, mu);
    for (std::size_t j = 0; j < n; ++j) grad_mu->data()[j] = m[j] * scale;
  }
  if (grad_logvar) {
    ensure_shape_like(*grad_logvar, logvar);
    for (std::size_t j = 0; j < n; ++j) grad_logvar->data()[j] = T(0.5) * (std::exp(lv[j]) - T(1)) * scale;
  }
  return rows ? static_cast<T>(-0.5 * s / static_cast<double>(rows)) : T(0);
}

/// z = mu + exp(0.5 * logvar) * eps, with the standard-normal noise `eps` given by the caller (same shape).
template <class T>
void reparameterize(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, Tensor<T>& z) {
  require_same_shape("reparameterize", "mu", mu, "logvar", logvar);
  require_same_shape("reparameterize", "eps", eps, "mu", mu);
  ensure_shape_like(z, mu);
  const std::size_t n = mu.size();
  for (std::size_t i = 0; i < n; ++i)
    z.data()[i] = mu.data()[i] + std::exp(T(0.5) * logvar.data()[i]) * eps.data()[i];
}

/// Gradients of `reparameterize` given dL/dz = `gz`: dL/dmu = gz, dL/dlogvar = gz * 0.5 * exp(0.5 logvar) * eps.
/// Both written (=); either may be nullptr.
template <class T>
void reparameterize_backward(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, const Tensor<T>& gz,
                             out_t<T>* gmu, out_t<T>* glogvar) {
  require_same_shape("reparameterize_backward", "mu", mu, "logvar", logvar);
  require_same_shape("reparameterize_backward", "eps", eps, "mu", mu);
  require_same_shape("reparameterize_backward", "z gradient", gz, "mu", mu);
  const std::size_t n = mu.size();
  if (gmu) {
    ensure_shape_like(*gmu, mu);
    for (std::size_t i = 0; i < n; ++i) gmu->data()[i] = gz.data()[i];
  }
  if (glogvar) {
    ensure_shape_like(*glogvar, logvar);
    for (std::size_t i = 0; i < n; ++i)
      glogvar->data()[i] = gz.data()[i] * T(0.5) * std::exp(T(0.5) * logvar.data()[i]) * eps.data()[i];
  }
}

/// Fills `eps` (keeping its shape) with independent standard-normal draws from `rng` (torch.randn_like's role).
template <class T>
void fill_standard_normal(Tensor<T>& eps, Rng& rng) {
  for (auto& v : eps) v = static_cast<T>(rng.normal());
}

/// A new tensor of `shape` filled with standard-normal draws from `rng`.
template <class T>
Tensor<T> standard_normal(const Shape& shape, Rng& rng) {
  Tensor<T> eps = Tensor<T>::from_shape(shape);
  fill_standard_normal(eps, rng);
  return eps;
}

}  // namespace freemo::nn
