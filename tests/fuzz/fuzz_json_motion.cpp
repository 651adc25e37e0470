// The official JSON motion layout [samples][frames][P·D] (or [frames][P·D]) into freemo54 motions
// (parse_official_json), then the motions' own checks.
#include "freemo/motion/json_motion.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    const auto set = freemo::motion::parse_official_json<float>(freemo::fuzz::bytes_of(data, size),
                                                                freemo::motion::freemo54(), 25.0, "<fuzz>");
    for (const auto& m : set) m.validate();
  });
  return 0;
}
