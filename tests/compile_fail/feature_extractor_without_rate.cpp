// Must not compile: a feature extractor that does not say how many rows a second of audio gives.
#include <span>

#include "freemo/motion/dataset.hpp"

struct Energy {
  double sample_rate() const { return 16000; }
  std::size_t coefficients() const { return 1; }
  freemo::Tensor<float> compute(std::span<const float>) const { return freemo::Tensor<float>::from_shape({1, 1}); }
};

int main() {
  const auto d = freemo::motion::Dataset<float>::from_clips({}, {}, freemo::motion::AutoLabeller{}, Energy{});
  return static_cast<int>(d.dims());
}
