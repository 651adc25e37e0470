// Positive control of the model-role cases: the tiny paper composition they start from builds and runs.
#include "model_roles.hpp"

int main() {
  using Net = cf::fm::FreeMo<cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder,
                                                    cf::Prior>,
                             cf::Rhythm>;
  cf::fm::Parameters<Net> model(Net{}, 1);
  return model.parameters().size() == Net::parameter_count ? 0 : 1;
}
