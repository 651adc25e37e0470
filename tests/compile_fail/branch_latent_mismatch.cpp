// Must not compile: a prior over another latent size than the posterior's.
#include "model_roles.hpp"

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder,
                                      cf::fm::StandardNormalPrior<5, float>>;
  return static_cast<int>(sizeof(Pose));
}
