// Must not compile: a training labeller that names its labels the wrong way (no label(window, clip, options)).
#include "freemo/motion/dataset.hpp"

struct Annotations {
  int operator()(std::size_t) const { return 1; }
};

int main() {
  const auto d = freemo::motion::Dataset<float>::from_clips({}, {}, Annotations{});
  return static_cast<int>(d.dims());
}
