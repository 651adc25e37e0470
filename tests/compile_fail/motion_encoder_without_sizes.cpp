// Must not compile: a motion encoder that is a layer but does not state its sizes.
#include "model_roles.hpp"

struct SizelessEncoder : cf::Nothing {
  void forward(const freemo::nn::Context&, freemo::nn::Weights<float>, const freemo::Tensor<float>& x,
               freemo::Tensor<float>& y, workspace_type&) const {
    y = x;
  }
  void backward(freemo::nn::Weights<float>, float*, const freemo::Tensor<float>&, const freemo::Tensor<float>&,
                const freemo::Tensor<float>&, freemo::Tensor<float>*, workspace_type&) const {}
};

int main() {
  using Pose = cf::fm::PoseModeBranch<SizelessEncoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, cf::Prior>;
  return static_cast<int>(sizeof(Pose));
}
