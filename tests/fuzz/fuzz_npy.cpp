// NumPy .npy bytes: the header dictionary, dtypes, byte orders, Fortran order and data sizes (io::parse_npy), then
// the motion shapes of npy_motion.hpp (motions_from_array) for the freemo54 layout.
#include "freemo/io/npy.hpp"
#include "freemo/motion/npy_motion.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    const auto array = freemo::io::parse_npy<float>(freemo::fuzz::bytes_of(data, size), "<fuzz>");
    for (const auto& m : freemo::motion::motions_from_array<float>(array, freemo::motion::freemo54(), 25.0, "<fuzz>"))
      m.validate();
  });
  return 0;
}
