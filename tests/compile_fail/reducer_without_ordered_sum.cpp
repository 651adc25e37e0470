// Must not compile: a trainer's gradient reducer that can gather and broadcast but not add the shards' gradients.
#include <span>

#include "freemo/model/presets.hpp"
#include "freemo/model/train.hpp"

struct NoSum {
  std::size_t rank() const { return 0; }
  std::size_t ranks() const { return 1; }
  template <class T>
  void all_gather(std::span<T>, std::span<const std::size_t>) {}
  template <class T>
  void broadcast(std::span<T>, std::size_t) {}
};

using Net = freemo::model::PaperLikeFreeMo<4, 6, 3, 4, 3, 6, 3, 4, 4, 4, 4, 4, 5, float>;
int main() {
  return static_cast<int>(sizeof(freemo::model::Trainer<Net, freemo::optim::AdamStepLR<float>, NoSum>));
}
