// Dataset manifests: tokens, quoted paths, comments, split words and speaker= columns, repeated motion files
// (parse_manifest). The files it names are not looked up (check_files off): the harness tests the text only.
#include "freemo/motion/dataset.hpp"
#include "fuzz_harness.hpp"

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  freemo::fuzz::expect_kit_errors([&] {
    freemo::motion::ManifestOptions options;
    options.check_files = false;
    const auto manifest =
        freemo::motion::parse_manifest(freemo::fuzz::bytes_of(data, size), "/data", "<fuzz>", options);
    (void)freemo::motion::assign_splits(manifest);
  });
  return 0;
}
