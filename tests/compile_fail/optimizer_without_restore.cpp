// Must not compile: a trainer's optimiser that cannot restore its state from a checkpoint.
#include "freemo/model/presets.hpp"
#include "freemo/model/train.hpp"

struct Forgetful {
  void step(std::span<float>, std::span<const float>) {}
  double lr() const { return 0.1; }
  std::uint64_t step_count() const { return 0; }
  std::vector<freemo::io::StoredTensor> state_tensors() const { return {}; }
};

using Net = freemo::model::PaperLikeFreeMo<4, 6, 3, 4, 3, 6, 3, 4, 4, 4, 4, 4, 5, float>;
int main() { return static_cast<int>(sizeof(freemo::model::Trainer<Net, Forgetful>)); }
