// Must not compile: a latent decoder without the reconstruction path L_reg needs.
#include "model_roles.hpp"

struct NoReconstruct : cf::Nothing {
  static constexpr std::size_t latent_dim = 3, content_dim = 3, style_dim = 4;
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>&,
               const freemo::Tensor<float>&, cf::fm::DecoderCode<float>&, workspace_type&) const {}
  void backward(freemo::nn::Weights<float>, float*, const cf::fm::DecoderCode<float>&, freemo::Tensor<float>*,
                freemo::Tensor<float>*, workspace_type&) const {}
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, NoReconstruct, cf::Decoder, cf::Prior>;
  return static_cast<int>(sizeof(Pose));
}
