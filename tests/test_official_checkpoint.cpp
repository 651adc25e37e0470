// Official PyTorch FreeMo checkpoints in and out: torch.save's ZIP and legacy formats read without Python, the
// official names mapped onto the kit's paper model at a tiny width, and the forward of one chunk equal to the official
// module's in both modes. Goldens: tests/reference/official_freemo.py golden (tests/golden/official_tiny: the official
// module's own torch.save files and outputs, float64 computation on float32 weights).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <unistd.h>

#include "freemo/io/torch_file.hpp"
#include "freemo/model/official_checkpoint.hpp"
#include "golden_util.hpp"

namespace test_official_checkpoint {

using namespace freemo;
// The official structure at the golden's tiny width (tests/reference/official_freemo.py TINY): pose 6, hidden 8,
// content 4 + style 4, latent 3, fc 8, G_r channels 4.
using Tiny = model::PaperLikeFreeMo<6, 8, 4, 4, 3, 8, 13, 4, 4, 4, 4, 4, 25, float>;
constexpr const char* golden_case = "official_tiny";

std::filesystem::path golden_path(const char* name) { return golden::case_dir(golden_case) / name; }

/// (T, B, P) time-major to the kit's (B, P, T).
Tensor<float> to_kit(const Tensor<double>& tbp) {
  const std::size_t T = tbp.shape()[0], B = tbp.shape()[1], P = tbp.shape()[2];
  Tensor<float> out = Tensor<float>::from_shape({B, P, T});
  for (std::size_t t = 0; t < T; ++t)
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t p = 0; p < P; ++p) out.data()[(b * P + p) * T + t] = static_cast<float>(tbp.data()[(t * B + b) * P + p]);
  return out;
}

Tensor<float> as_float(const Tensor<double>& x) {
  Tensor<float> out = Tensor<float>::from_shape(x.shape());
  std::transform(x.begin(), x.end(), out.begin(), [](double v) { return static_cast<float>(v); });
  return out;
}

TEST_CASE("the three torch.save layouts of the official trainer read to the same state dict") {
  const io::TorchFile zip = io::read_torch_file(golden_path("checkpoint.pt"));
  const io::TorchFile legacy = io::read_torch_file(golden_path("checkpoint_legacy.pt"));
  const io::TorchFile bare = io::read_torch_file(golden_path("state_dict.pt"));
  CHECK(zip.format == "zip");
  CHECK(legacy.format == "legacy");
  CHECK(bare.format == "zip");
  CHECK(zip.state_dict_key == "generator");
  CHECK(legacy.state_dict_key == "generator");
  CHECK(bare.state_dict_key.empty());
  CHECK(zip.epoch == 48);
  CHECK(zip.global_steps == 50000);
  CHECK(legacy.global_steps == 50000);
  CHECK(std::find(zip.other_keys.begin(), zip.other_keys.end(), "generator_optim") != zip.other_keys.end());
  const auto& names = model::official_names();
  REQUIRE(zip.state_dict.size() == names.size());  // 76 tensors, in the official order
  REQUIRE(legacy.state_dict.size() == names.size());
  REQUIRE(bare.state_dict.size() == names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    CHECK(zip.state_dict[i].first == names[i].first);
    CHECK(legacy.state_dict[i].first == names[i].first);
    const auto a = zip.state_dict[i].second.values<float>();
    CHECK(a == legacy.state_dict[i].second.values<float>());
    CHECK(a == bare.state_dict[i].second.values<float>());
  }
  const io::TorchTensor* w = zip.find("seq_encoder.lstm.weight_ih_l0");
  REQUIRE(w);
  CHECK(w->shape == Shape{32, 6});
  CHECK(w->dtype == io::TorchDtype::float32);
}

TEST_CASE("strided views, float64, pickle protocol 4 and Adam state in the checkpoint read as PyTorch has them") {
  const auto seed = [](const char* name) {
    return io::read_torch_file(std::filesystem::path(FREEMO_SOURCE_DIR) / "tests/fuzz/corpus/torch" / name);
  };
  const io::TorchFile strided = seed("seed-strided.pt");  // torch.arange(12.).reshape(3, 4).t()
  REQUIRE(strided.state_dict.size() == 1);
  CHECK(strided.state_dict[0].second.shape == Shape{4, 3});
  CHECK(strided.state_dict[0].second.values<double>() == std::vector<double>{0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11});
  const io::TorchFile base = seed("seed-state-dict.pt");
  for (const char* other : {"seed-state-dict-legacy.pt", "seed-protocol4.pt", "seed-float64.pt", "seed-training.pt",
                            "seed-training-legacy.pt"}) {
    CAPTURE(other);
    const io::TorchFile f = seed(other);
    REQUIRE(f.state_dict.size() == base.state_dict.size());
    for (std::size_t i = 0; i < f.state_dict.size(); ++i) {
      CHECK(f.state_dict[i].first == base.state_dict[i].first);
      CHECK(f.state_dict[i].second.values<float>() == base.state_dict[i].second.values<float>());
    }
  }
  CHECK(seed("seed-float64.pt").state_dict[0].second.dtype == io::TorchDtype::float64);
  CHECK(seed("seed-training-legacy.pt").global_steps == 1234);
}

TEST_CASE("the kit's forward of one chunk equals the official module's in both modes (1e-4 relative)") {
  const io::TorchFile file = io::read_torch_file(golden_path("checkpoint.pt"));
  auto params = std::make_unique<model::Parameters<Tiny>>();
  model::import_official(*params, file, "checkpoint.pt");
  const Tensor<float> history = to_kit(golden::load_double(golden_case, "history"));
  const Tensor<float> mfcc = as_float(golden::load_double(golden_case, "mfcc"));
  const Tensor<float> z = as_float(golden::load_double(golden_case, "z"));
  typename Tiny::Workspace ws;
  for (const char* mode : {"trans", "zero"}) {
    CAPTURE(mode);
    const Tensor<double> want = golden::load_double(golden_case, mode);  // (T, B, P)
    Tensor<float> zz = z;
    if (std::string(mode) == "zero") zz.fill(0.0f);  // the official zero mode: z = 0
    Tensor<float> got;
    params->net().predict_with_latent(params->weights(), std::string(mode) == "trans" ? model::Mode::trans
                                                                                       : model::Mode::zero,
                                      history, mfcc, zz, 25, got, ws);
    const Tensor<float> expected = to_kit(want);
    REQUIRE(got.shape() == expected.shape());
    double scale = 0, worst = 0;
    for (std::size_t i = 0; i < got.size(); ++i) {
      scale = std::max(scale, std::abs(static_cast<double>(expected.data()[i])));
      worst = std::max(worst, std::abs(static_cast<double>(got.data()[i]) -
                                       static_cast<double>(expected.data()[i])));
    }
    CHECK(scale > 0.1);  // the outputs carry signal
    CHECK(worst <= 1e-4 * scale);
  }
}

TEST_CASE("export then import gives the same weights, byte for byte, and the same file twice") {
  auto params = std::make_unique<model::Parameters<Tiny>>();
  model::import_official(*params, io::read_torch_file(golden_path("checkpoint.pt")), "checkpoint.pt");
  const auto tensors = model::export_official(*params);
  const std::string once = io::serialize_torch_file(tensors, "generator", {{"epoch", 48}, {"global_steps", 50000}});
  CHECK(once == io::serialize_torch_file(tensors, "generator", {{"epoch", 48}, {"global_steps", 50000}}));
  const io::TorchFile back = io::parse_torch_file(once, "exported");
  CHECK(back.epoch == 48);
  auto again = std::make_unique<model::Parameters<Tiny>>(Tiny{}, 99);
  model::import_official(*again, back, "exported");
  const auto a = params->parameters(), b = again->parameters();
  REQUIRE(a.size() == b.size());
  CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
  // and the official tensors of the golden, exactly
  const io::TorchFile golden_file = io::read_torch_file(golden_path("checkpoint.pt"));
  for (std::size_t i = 0; i < tensors.size(); ++i) CHECK(tensors[i].values == golden_file.state_dict[i].second.values<float>());
}

TEST_CASE("a state dict that does not fit is refused with every misfit named, the model unchanged") {
  const io::TorchFile file = io::read_torch_file(golden_path("checkpoint.pt"));
  auto small = std::make_unique<model::Parameters<model::SmallFreeMo<float>>>();
  const std::vector<float> before(small->parameters().begin(), small->parameters().end());
  try {
    model::import_official(*small, file, "checkpoint.pt");
    FAIL("no error");
  } catch (const format_error& e) {
    const std::string m = e.what();
    CHECK(m.find("does not fit") != std::string::npos);
    CHECK(m.find("'seq_encoder.lstm.weight_ih_l0' has shape (32, 6) in the file, (1024, 108) in the model") !=
          std::string::npos);
    CHECK(m.find("'aud2pose.aud_dec.model.12.bias' has shape (6,) in the file, (108,) in the model") !=
          std::string::npos);
  }
  CHECK(std::equal(before.begin(), before.end(), small->parameters().begin()));

  io::TorchFile missing = file;  // one tensor gone, one unknown
  missing.state_dict.erase(missing.state_dict.begin() + 3);
  missing.state_dict.emplace_back("discriminator.fc.weight", missing.state_dict.front().second);
  auto tiny = std::make_unique<model::Parameters<Tiny>>();
  try {
    model::import_official(*tiny, missing, "edited");
    FAIL("no error");
  } catch (const format_error& e) {
    const std::string m = e.what();
    CHECK(m.find("'seq_encoder.lstm.bias_hh_l0' (32,) is missing") != std::string::npos);
    CHECK(m.find("unexpected 'discriminator.fc.weight' (32, 6)") != std::string::npos);
  }
}

TEST_CASE("truncated, corrupt and hostile torch files are clear errors, never a crash or code") {
  for (const char* name : {"checkpoint.pt", "checkpoint_legacy.pt", "state_dict.pt"}) {
    CAPTURE(name);
    const std::string bytes = io::read_file(golden_path(name));
    // every cut of the first 4 KiB and a spread of cuts through the rest
    std::size_t refused = 0, cuts = 0;
    for (std::size_t cut = 0; cut < bytes.size(); cut += (cut < 4096 ? 7 : 997)) {
      ++cuts;
      try {
        (void)io::parse_torch_file(bytes.substr(0, cut), "cut");
      } catch (const format_error&) {
        ++refused;
      }
    }
    CHECK(refused == cuts);
  }
  // a flipped bit in a tensor record: the ZIP CRC-32 catches it
  std::string zip = io::read_file(golden_path("checkpoint.pt"));
  const io::ZipReader reader(zip, "checkpoint.pt");
  const io::ZipEntry* record = reader.find("checkpoint/data/0");
  REQUIRE(record);
  zip[static_cast<std::size_t>(record->offset) + 1] ^= 0x10;
  CHECK_THROWS_WITH_AS(io::parse_torch_file(zip, "flipped"), doctest::Contains("CRC-32"), format_error);

  // a pickle that would call os.system in Python: refused by name, nothing run
  io::PickleWriter w;
  w.global("os", "system");
  w.mark();
  w.string("touch /tmp/freemo-pwned");
  w.tuple();
  w.reduce();
  io::ZipWriter z;
  z.add("archive/data.pkl", w.finish());
  CHECK_THROWS_WITH_AS(io::parse_torch_file(z.finish(), "hostile"),
                       doctest::Contains("refers to the Python object 'os.system'"), format_error);
  CHECK_FALSE(std::filesystem::exists("/tmp/freemo-pwned"));

  // a dict with a key twice (never pickled by Python): refused rather than guessed
  io::PickleWriter twice;
  twice.empty_dict();
  twice.mark();
  for (int v : {1, 2}) {
    twice.string("w");
    twice.integer(v);
  }
  twice.setitems();
  io::ZipWriter z2;
  z2.add("archive/data.pkl", twice.finish());
  CHECK_THROWS_WITH_AS(io::parse_torch_file(z2.finish(), "twice"), doctest::Contains("with the key 'w' twice"),
                       format_error);

  // a compressed entry (what zipfile.ZIP_DEFLATED would write): named, not misread
  std::string deflated = io::read_file(golden_path("state_dict.pt"));
  const std::size_t cd = deflated.rfind(std::string("PK\x01\x02", 4));
  REQUIRE(cd != std::string::npos);
  deflated[cd + 10] = 8;
  CHECK_THROWS_WITH_AS(io::parse_torch_file(deflated, "deflated"), doctest::Contains("is compressed (method 8)"),
                       format_error);
  CHECK_THROWS_WITH_AS(io::parse_torch_file("not a checkpoint", "text"),
                       doctest::Contains("not a PyTorch checkpoint"), format_error);
}

TEST_CASE("import_torch and export_torch: the official norm_stats.npy travels with the model") {
  // file to file needs a preset's widths; the tiny golden fits none, which is reported for each preset
  const auto out = std::filesystem::temp_directory_path() / ("freemo-official-" + std::to_string(::getpid()));
  std::filesystem::create_directories(out);
  model::TorchImportOptions o;
  o.norm_stats = golden_path("norm_stats.npy");
  CHECK_THROWS_WITH_AS(model::import_torch(golden_path("checkpoint.pt"), out / "m.freemo", o),
                       doctest::Contains("fits no preset of the paper model; preset small: "), format_error);
  CHECK_FALSE(std::filesystem::exists(out / "m.freemo"));
  // the statistics as the official file holds them
  const auto stats = motion::load_norm_stats_npy<float>(golden_path("norm_stats.npy"));
  CHECK(stats.dims() == 6);
  std::filesystem::remove_all(out);
}

}  // namespace test_official_checkpoint
