// Extension: a learned mixture-of-Gaussians prior p(z) = sum_k pi_k N(z; m_k, diag(s_k^2)), trained end to end with
// the rest of the model. Its parameters (means m, log-scales log s, mixture logits a; pi = softmax(a)) live in the
// model's one parameter buffer as `pose.prior.*`, and its divergence is the c = 1 term of L_vae: a mixture has no
// closed-form KL to the posterior q = N(mu, exp(logvar)), so it is the one-sample Monte Carlo estimate at the
// reparameterised draw z = mu + exp(logvar / 2) eps,
//   KL(q || p) ~ mean over the batch of  log q(z) - log p(z),
// whose gradient reaches mu and logvar both directly and through z (the model adds the z part to the
// reparameterisation's backward).
//   build/bin/extend_mixture_prior tests/fixtures/dataset/manifest.txt
#include <cmath>
#include <cstdio>
#include <exception>
#include <numbers>
#include <string>
#include <vector>

#include "extension_check.hpp"
#include "freemo/model/presets.hpp"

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

// The paper structure at small widths, with the learned prior of 4 components.
template <class T>
using MixtureFreeMo =
    fm::FreeMo<fm::PoseModeBranch<fm::LstmMotionEncoder<108, 16, 8, 8, T>, fm::ResPosteriorEncoder<8, 16, 8, T>,
                                  fm::AddLatentDecoder<8, 8, 8, 16, 16, T>, fm::LstmMotionDecoder<8, 16, 108, T>,
                                  LearnedMixturePrior<8, 4, T>>,
               fm::RhythmicBranch<fm::Audio2Pose<13, 4, 4, 4, 4, 4, 108, 25, T>>>;

int main(int argc, char** argv) try {
  extension::Checks checks{"mixture_prior"};
  // The objective's gradient, the prior's parameters included (they are named pose.prior.*).
  extension::check_gradients<MixtureFreeMo<double>>(checks, 25, 100);

  const auto data = extension::load_dataset(argc, argv);
  fm::Parameters<MixtureFreeMo<float>> model(MixtureFreeMo<float>{}, 1);
  const auto means = model.parameter("pose.prior.means");
  const std::vector<float> before(means.begin(), means.end());
  // The KL weight anneals from 1e-5 (paper-era schedule); start the run where it has grown, so the prior learns.
  fm::TrainOptions o = extension::small_run();
  o.loss.kl = fm::LossWeight{1.0};
  fm::Trainer<MixtureFreeMo<float>> trained(model, data, o);
  extension::check_training(checks, trained, model, data, 60);
  double moved = 0;
  for (std::size_t i = 0; i < before.size(); ++i) moved = std::max(moved, std::abs(double(means[i]) - before[i]));
  checks.expect(moved > 0, "the prior's means moved in training (largest change " + std::to_string(moved) + ")");
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_mixture_prior: %s\n", e.what());
  return 1;
}
