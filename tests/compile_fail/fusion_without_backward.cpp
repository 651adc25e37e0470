// Must not compile: a fusion of the two branches that computes the prediction but not its gradients.
#include "model_roles.hpp"

struct ForwardOnlyFusion {
  template <class T>
  void forward(const freemo::Tensor<T>& pose, const freemo::Tensor<T>&, freemo::Tensor<T>& prediction) const {
    prediction = pose;
  }
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, cf::Prior>;
  return static_cast<int>(
      sizeof(cf::fm::FreeMo<Pose, cf::Rhythm, cf::fm::PaperObjective<>, ForwardOnlyFusion>));
}
