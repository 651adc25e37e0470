// One OpenPose keypoint frame (JSON) into one of the two layouts the reader fills (parse_openpose_frame), then the
// motion's own checks. The input's length picks the layout (even: freemo54, odd: body25_hands), so each run parses
// the JSON once and both layouts are covered.
#include "freemo/motion/openpose.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  using namespace freemo::motion;
  freemo::fuzz::expect_kit_errors([&] {
    Motion<float> m = Motion<float>::zeros(size % 2 == 0 ? freemo54() : body25_hands(), 1);
    parse_openpose_frame(freemo::fuzz::bytes_of(data, size), "<fuzz>", m, 0);
    m.validate();
  });
  return 0;
}
