// CSV motion tables: header columns, rows, time column and confidences (parse_csv).
#include "freemo/motion/csv.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors(
      [&] { (void)freemo::motion::parse_csv<float>(freemo::fuzz::bytes_of(data, size), "<fuzz>"); });
  return 0;
}
