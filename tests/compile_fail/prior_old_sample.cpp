// Must not compile: a prior whose sample() takes no weights (a prior may have parameters, so it receives them).
#include "model_roles.hpp"

struct OldPrior {
  using scalar_type = float;
  static constexpr std::size_t latent_dim = 3;
  void sample(freemo::Tensor<float>& z, std::size_t batch, freemo::Rng&) const { freemo::ensure_shape(z, {batch, 3}); }
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, OldPrior>;
  return static_cast<int>(sizeof(Pose));
}
