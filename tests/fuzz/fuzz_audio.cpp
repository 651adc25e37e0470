// Audio files through libsndfile from memory (read_audio_memory: every container and codec libsndfile reads), with
// the kit's checks: frame limits, truncation, non-finite samples. The file's own rate is kept (sample_rate 0):
// resampling takes decoded floats, not file bytes, and libsoxr's per-call filter design would make each run
// a hundred times slower.
#include "freemo/audio/audio_file.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    freemo::audio::ReadOptions keep_rate;
    keep_rate.sample_rate = 0;
    (void)freemo::audio::read_audio_memory(freemo::fuzz::bytes_of(data, size), "<fuzz>", keep_rate);
  });
  return 0;
}
