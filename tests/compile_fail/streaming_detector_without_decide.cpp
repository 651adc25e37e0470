// Must not compile: a streaming switch detector that listens to the audio but never decides.
#include "freemo/model/generate.hpp"
#include "model_roles.hpp"

struct ListenOnly {
  void observe(std::span<const float>) {}
};

int main() {
  using Net = cf::fm::FreeMo<cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder,
                                                    cf::Prior>,
                             cf::Rhythm>;
  return static_cast<int>(sizeof(cf::fm::StreamingGenerator<Net, ListenOnly>));
}
