// Must not compile: an extra loss term that names itself and its weight but computes nothing.
#include "model_roles.hpp"

struct NamedOnly {
  static std::string name() { return "named_only"; }
  double weight_at(std::uint64_t) const { return 1.0; }
  bool applies(cf::fm::Mode) const { return true; }
};

int main() {
  using Pose = cf::fm::PoseModeBranch<cf::Encoder, cf::Posterior, cf::LatentDecoder, cf::Decoder, cf::Prior>;
  return static_cast<int>(sizeof(cf::fm::FreeMo<Pose, cf::Rhythm, cf::fm::PaperObjective<NamedOnly>>));
}
