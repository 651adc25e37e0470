// BVH text: the hierarchy and frame parser (parse_bvh), then forward kinematics of what it accepts (bvh_positions,
// which refuses positions that overflow float).
#include "freemo/motion/bvh.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    const freemo::motion::Bvh bvh = freemo::motion::parse_bvh(freemo::fuzz::bytes_of(data, size), "<fuzz>");
    (void)freemo::motion::bvh_positions<float>(bvh);
  });
  return 0;
}
