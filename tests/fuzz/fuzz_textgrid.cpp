// Praat TextGrid files: encoding detection (UTF-8 with or without a byte-order mark, UTF-16 BE/LE), the UTF-8 check,
// and the long and short text formats (parse_textgrid).
#include "freemo/text/textgrid.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors(
      [&] { (void)freemo::text::parse_textgrid(freemo::fuzz::bytes_of(data, size), "<fuzz>"); });
  return 0;
}
