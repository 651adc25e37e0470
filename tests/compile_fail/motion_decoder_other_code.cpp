// Must not compile: a latent decoder that hands its own code type to a motion decoder that takes DecoderCode.
#include "model_roles.hpp"

struct GruCode {
  freemo::Tensor<float> h, input;
};
struct GruCodeLatentDecoder : cf::LatentDecoder {
  using code_type = GruCode;
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>&,
               const freemo::Tensor<float>&, GruCode&, workspace_type&) const {}
  void backward(freemo::nn::Weights<float>, float*, const GruCode&, freemo::Tensor<float>*, freemo::Tensor<float>*,
                workspace_type&) const {}
  void reconstruct(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>&, GruCode&,
                   workspace_type&) const {}
  void reconstruct_backward(freemo::nn::Weights<float>, float*, const GruCode&, freemo::Tensor<float>*,
                            workspace_type&) const {}
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, GruCodeLatentDecoder, cf::Decoder, cf::Prior>;
  return static_cast<int>(sizeof(Pose));
}
