// Extension: a learned mixture-of-Gaussians prior p(z) = sum_k pi_k N(z; m_k, diag(s_k^2)), trained end to end with
// the rest of the model. Its parameters (means m, log-scales log s, mixture logits a; pi = softmax(a)) live in the
// model's one parameter buffer as `pose.prior.*`, and its divergence is the c = 1 term of L_vae: a mixture has no
// closed-form KL to the posterior q = N(mu, exp(logvar)), so it is the one-sample Monte Carlo estimate at the
// reparameterised draw z = mu + exp(logvar / 2) eps,
//   KL(q || p) ~ mean over the batch of  log q(z) - log p(z),
// whose gradient reaches mu and logvar both directly and through z (the model adds the z part to the
// reparameterisation's backward).
//   build/bin/extend_mixture_prior tests/fixtures/dataset/manifest.txt
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "extension_check.hpp"
#include "mixture_prior.hpp"
#include "freemo/model/presets.hpp"

namespace fm = freemo::model;
using extension::LearnedMixturePrior;  // mixture_prior.hpp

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
