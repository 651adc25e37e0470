// A second FreeMo configuration, made from type aliases and one user-written policy, with no edit of the kit:
//   f_enc  RecurrentMotionEncoder over nn::GRU instead of nn::LSTM (a kit policy, another recurrent layer)
//   prior  MixturePrior, a user policy: z from an equal-weight mixture of K unit Gaussians around fixed centres
//          (it is what `predict` samples in trans mode; the training objective's KL term stays against N(0, I))
// The rest are the paper policies at small sizes. It runs the training objective forward and backward in both modes
// on random data, and one inference step, and prints the shapes and losses.
//   build/bin/gru_freemo
#include <cmath>
#include <cstdio>
#include <string>

#include "freemo/model/presets.hpp"
#include "freemo/nn/gru.hpp"

namespace fm = freemo::model;
using freemo::Rng;
using freemo::Tensor;

/// A user prior: z ~ (1/K) sum_k N(c_k, I), centres c_k = +-2 on the first K coordinates. It models
/// freemo::model::Prior: no parameters, `latent_dim`, `sample(z, batch, rng)`.
template <std::size_t L, std::size_t K, class T = float>
struct MixturePrior {
  using scalar_type = T;
  static constexpr std::size_t latent_dim = L;
  static std::string type_name() { return "MixturePrior<" + std::to_string(L) + "," + std::to_string(K) + ">"; }
  void sample(Tensor<T>& z, std::size_t batch, Rng& rng) const {
    freemo::ensure_shape(z, {batch, L});
    for (std::size_t b = 0; b < batch; ++b) {
      const auto k = static_cast<std::size_t>(rng.uniform01() * K) % K;
      for (std::size_t j = 0; j < L; ++j)
        z.data()[b * L + j] = static_cast<T>(rng.normal() + (j == k % L ? 2.0 : 0.0));
    }
  }
};

// Sizes: pose 108, hidden 256, content 128 + style 128, latent 128, fc 256, MFCC 13 x 100, 25 frames.
using T = float;
using Encoder = fm::RecurrentMotionEncoder<freemo::nn::GRU<108, 256, T>, 128, 128>;  // the swap: one alias
using Pose = fm::PoseModeBranch<Encoder, fm::ResPosteriorEncoder<128, 256, 128, T>,
                                fm::AddLatentDecoder<128, 128, 128, 256, 256, T>,
                                fm::LstmMotionDecoder<128, 256, 108, T>, MixturePrior<128, 4, T>>;
using Rhythm = fm::RhythmicBranch<fm::Audio2Pose<13, 32, 64, 128, 128, 64, 108, 25, T>>;
using GruFreeMo = fm::FreeMo<Pose, Rhythm>;

int main() {
  fm::Parameters<GruFreeMo> model(GruFreeMo{}, 1);
  std::printf("%s\n%zu parameters in %zu tensors (first: %s)\n", GruFreeMo::type_name().c_str(),
              GruFreeMo::parameter_count, model.table().parameters.size(),
              model.table().parameters.front().name.c_str());
  Rng rng(2);
  auto randn = [&](const freemo::Shape& s) {
    Tensor<T> t = Tensor<T>::from_shape(s);
    for (auto& v : t) v = static_cast<T>(rng.normal());
    return t;
  };
  const std::size_t B = 4;
  fm::Window<T> in;
  in.history = randn({B, 108, 25});
  in.future = randn({B, 108, 25});
  in.audio = randn({B, 13, 100});
  GruFreeMo::Workspace ws;
  for (const fm::Mode mode : {fm::Mode::trans, fm::Mode::zero}) {
    model.zero_grad();
    fm::Outputs<T> out;
    const fm::LossTerms L =
        model.train_objective(freemo::nn::Context{true, 7}, mode, in, fm::paper_loss_options(), 1000, out, ws);
    double norm = 0;
    for (auto g : model.gradients()) norm += static_cast<double>(g) * static_cast<double>(g);
    std::printf("%s: prediction (%zu, %zu, %zu), mu (%zu, %zu); L_rec %.4f L_vae %.4f L_r %.4f L_reg %.4f L_vel %.4f "
                "total %.4f; |grad| %.4f\n",
                mode == fm::Mode::trans ? "trans" : "zero ", out.prediction.shape()[0], out.prediction.shape()[1],
                out.prediction.shape()[2], out.mu.shape()[0], out.mu.shape()[1], L.rec, L.vae, L.rhythm, L.reg,
                L.velocity, L.total, std::sqrt(norm));
    if (!std::isfinite(L.total) || !(norm > 0)) return 1;
  }
  Tensor<T> next;
  model.net().predict(model.weights(), fm::Mode::trans, in.history, in.audio, 25, rng, next, ws);
  std::printf("predict (trans, mixture prior): (%zu, %zu, %zu)\n", next.shape()[0], next.shape()[1], next.shape()[2]);
  return 0;
}
