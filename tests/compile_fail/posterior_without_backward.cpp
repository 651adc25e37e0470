// Must not compile: a posterior encoder with a forward but no backward.
#include "model_roles.hpp"

struct ForwardOnlyPosterior : cf::Nothing {
  static constexpr std::size_t style_dim = 4, latent_dim = 3;
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>&,
               const freemo::Tensor<float>&, freemo::Tensor<float>&, freemo::Tensor<float>&, workspace_type&) const {}
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, ForwardOnlyPosterior, cf::LatentDecoder, cf::Decoder, cf::Prior>;
  return static_cast<int>(sizeof(Pose));
}
