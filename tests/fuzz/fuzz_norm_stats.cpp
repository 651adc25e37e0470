// Normalisation statistics in the official norm_stats.npy layout: .npy bytes read as float64 (io::parse_npy), then
// the shape and value checks of norm_stats_from_official_array.
#include "freemo/io/npy.hpp"
#include "freemo/motion/normalize.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    const auto array = freemo::io::parse_npy<double>(freemo::fuzz::bytes_of(data, size), "<fuzz>");
    (void)freemo::motion::norm_stats_from_official_array<float>(array, "<fuzz>");
  });
  return 0;
}
