// The learned mixture-of-Gaussians prior of the mixture_prior extension (mixture_prior.cpp walks through it):
// p(z) = sum_k pi_k N(z; m_k, diag(s_k^2)) with its means m, log-scales log s and mixture logits a (pi = softmax(a))
// as the model's parameters `pose.prior.*`, and as its divergence the one-sample Monte Carlo estimate of KL(q || p) at
// the reparameterised draw. A header of its own, so other programs (bench/bench_generators.cpp) compose it too.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/model/concepts.hpp"
#include "freemo/nn/layer.hpp"

namespace extension {

namespace fm = freemo::model;
using freemo::Rng;
using freemo::Tensor;

/// The prior: K components over L latent dimensions. Parameters, in order: means (K, L), log_scales (K, L),
/// logits (K).
template <std::size_t L, std::size_t K, class T = float>
struct LearnedMixturePrior {
  using scalar_type = T;
  static constexpr std::size_t latent_dim = L;
  static constexpr std::size_t parameter_count = 2 * K * L + K;
  static std::string type_name() { return "LearnedMixturePrior<" + std::to_string(L) + "," + std::to_string(K) + ">"; }

  void describe(freemo::nn::ParameterTable& t, const freemo::nn::Scope& s) const {
    s.add_parameter(t, "means", {K, L}, 0);
    s.add_parameter(t, "log_scales", {K, L}, K * L);
    s.add_parameter(t, "logits", {K}, 2 * K * L);
  }
  /// Means N(0, 1), unit scales, equal weights.
  void initialize(T* p, T*, Rng& rng) const {
    for (std::size_t i = 0; i < K * L; ++i) p[i] = static_cast<T>(rng.normal());
    for (std::size_t i = K * L; i < parameter_count; ++i) p[i] = T(0);
  }

  /// z ~ p: a component k ~ pi, then z = m_k + s_k eps.
  void sample(freemo::nn::Weights<T> w, Tensor<T>& z, std::size_t batch, Rng& rng) const {
    const std::vector<double> pi = weights(w.params);
    freemo::ensure_shape(z, {batch, L});
    for (std::size_t b = 0; b < batch; ++b) {
      const double u = rng.uniform01();
      std::size_t k = 0;
      for (double acc = pi[0]; k + 1 < K && u >= acc; acc += pi[++k]) {
      }
      for (std::size_t j = 0; j < L; ++j)
        z.data()[b * L + j] = static_cast<T>(mean(w.params, k, j) + std::exp(log_scale(w.params, k, j)) * rng.normal());
    }
  }

  /// mean_b [log q(z_b) - log p(z_b)] and its gradients (see the top of this file).
  T divergence(freemo::nn::Weights<T> w, const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& z,
               const fm::DivergenceOptions&, fm::DivergenceGradients<T>* g, T* grads) const {
    const std::size_t B = mu.shape()[0];
    const double inv_b = 1.0 / static_cast<double>(B), half_log_2pi = 0.5 * std::log(2 * std::numbers::pi);
    const std::vector<double> pi = weights(w.params);
    if (g) {
      for (Tensor<T>* t : {&g->mu, &g->logvar, &g->z}) freemo::ensure_shape_like(*t, mu);
    }
    double total = 0;
    std::vector<double> a(K), r(K);
    for (std::size_t b = 0; b < B; ++b) {
      const T* zb = z.data() + b * L;
      // log q(z_b) and its partial derivatives (z held fixed)
      double log_q = 0;
      for (std::size_t j = 0; j < L; ++j) {
        const double m = mu.data()[b * L + j], lv = logvar.data()[b * L + j], d = zb[j] - m, iv = std::exp(-lv);
        log_q += -0.5 * d * d * iv - 0.5 * lv - half_log_2pi;
        if (g) {
          g->mu.data()[b * L + j] = static_cast<T>(inv_b * d * iv);
          g->logvar.data()[b * L + j] = static_cast<T>(inv_b * (0.5 * d * d * iv - 0.5));
          g->z.data()[b * L + j] = static_cast<T>(inv_b * -d * iv);
        }
      }
      // log p(z_b) = logsumexp_k a_k, a_k = log pi_k + log N(z_b; m_k, s_k^2); r = softmax(a) (responsibilities)
      double top = -INFINITY;
      for (std::size_t k = 0; k < K; ++k) {
        double ak = std::log(pi[k]);
        for (std::size_t j = 0; j < L; ++j) {
          const double ls = log_scale(w.params, k, j), d = (zb[j] - mean(w.params, k, j)) * std::exp(-ls);
          ak += -0.5 * d * d - ls - half_log_2pi;
        }
        a[k] = ak;
        top = std::max(top, ak);
      }
      double sum = 0;
      for (std::size_t k = 0; k < K; ++k) sum += std::exp(a[k] - top);
      const double log_p = top + std::log(sum);
      for (std::size_t k = 0; k < K; ++k) r[k] = std::exp(a[k] - log_p);
      total += log_q - log_p;
      if (!g) continue;
      // - d log p: z, and the prior's own parameters
      for (std::size_t k = 0; k < K; ++k)
        for (std::size_t j = 0; j < L; ++j) {
          const double ls = log_scale(w.params, k, j), iv = std::exp(-2 * ls), d = zb[j] - mean(w.params, k, j);
          g->z.data()[b * L + j] += static_cast<T>(inv_b * r[k] * d * iv);
          if (grads) {
            grads[k * L + j] += static_cast<T>(-inv_b * r[k] * d * iv);
            grads[K * L + k * L + j] += static_cast<T>(-inv_b * r[k] * (d * d * iv - 1));
          }
        }
      if (grads)
        for (std::size_t k = 0; k < K; ++k) grads[2 * K * L + k] += static_cast<T>(-inv_b * (r[k] - pi[k]));
    }
    return static_cast<T>(total * inv_b);
  }

 private:
  static double mean(const T* p, std::size_t k, std::size_t j) { return p[k * L + j]; }
  static double log_scale(const T* p, std::size_t k, std::size_t j) { return p[K * L + k * L + j]; }
  /// pi = softmax(logits)
  static std::vector<double> weights(const T* p) {
    std::vector<double> pi(K);
    double top = -INFINITY, sum = 0;
    for (std::size_t k = 0; k < K; ++k) top = std::max(top, static_cast<double>(p[2 * K * L + k]));
    for (std::size_t k = 0; k < K; ++k) sum += pi[k] = std::exp(p[2 * K * L + k] - top);
    for (auto& v : pi) v /= sum;
    return pi;
  }
};

}  // namespace extension
