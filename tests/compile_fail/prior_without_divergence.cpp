// Must not compile: a prior that samples z but does not say how far a posterior is from it (no divergence).
#include "model_roles.hpp"

struct SamplingOnlyPrior {
  using scalar_type = float;
  static constexpr std::size_t latent_dim = 3;
  void sample(freemo::nn::Weights<float>, freemo::Tensor<float>& z, std::size_t batch, freemo::Rng&) const {
    freemo::ensure_shape(z, {batch, 3});
  }
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, SamplingOnlyPrior>;
  return static_cast<int>(sizeof(cf::fm::FreeMo<Pose, cf::Rhythm>));
}
