// A generator benchmark of one's own: a small composition registered with one call, Google Benchmark's main through
// freemo::bench::run (tests/consumer/generator_benchmark.cmake builds it against an installed kit and runs it).
#include "freemo/bench/generator_benchmarks.hpp"
#include "freemo/model/presets.hpp"

// The paper structure at widths 16 (content 8 + style 8, latent 8, G_r channels 4): a model of a few thousand
// parameters, so every case runs in milliseconds.
using Tiny = freemo::model::PaperLikeFreeMo<108, 16, 8, 8, 8, 16, 13, 4, 4, 4, 4, 4, 25>;

int main(int argc, char** argv) {
  freemo::bench::Sizes sizes;
  sizes.generate = {1, 4};
  sizes.train_batch = 4;
  sizes.threads = {1, 2};
  freemo::bench::register_generator<Tiny>("tiny", sizes);
  return freemo::bench::run(argc, argv);
}
