// PyTorch checkpoint files (torch.save): the ZIP container (io/zip.hpp: the end records, ZIP64 fields, local headers,
// CRC-32), the pickle subset (io/torch_pickle.hpp: every opcode, the memo, marks, persistent ids, the allowed
// globals), the legacy format's storage list and records (io/torch_file.hpp), then the official names onto a tiny
// width of the paper model (model::import_official: shapes, dtypes, non-finite values).
#include "freemo/io/torch_file.hpp"
#include "freemo/model/official_checkpoint.hpp"
#include "fuzz_harness.hpp"

namespace {
/// The official structure at a tiny width (tests/reference/official_freemo.py TINY).
using TinyOfficial = freemo::model::PaperLikeFreeMo<6, 8, 4, 4, 3, 8, 13, 4, 4, 4, 4, 4, 25, float>;
}  // namespace

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size) {
  using namespace freemo;
  fuzz::expect_kit_errors([&] {
    const io::TorchFile file = io::parse_torch_file(std::string(fuzz::bytes_of(data, size)), "<fuzz>");
    for (const auto& [name, t] : file.state_dict) (void)t.values<double>();  // every view inside its storage
    fuzz::expect_kit_errors([&] {
      static model::Parameters<TinyOfficial> params;
      model::import_official(params, file, "<fuzz>");
    });
  });
  return 0;
}
