// Must not compile: a posterior distribution that draws z but cannot give the draw's gradient.
#include "model_roles.hpp"

struct DrawOnly {
  template <class T>
  void sample(const freemo::Tensor<T>& mu, const freemo::Tensor<T>&, const freemo::Tensor<T>&,
              freemo::Tensor<T>& z) const {
    z = mu;
  }
};

int main() {
  using Pose =
      cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, cf::Prior, DrawOnly>;
  return static_cast<int>(sizeof(Pose));
}
