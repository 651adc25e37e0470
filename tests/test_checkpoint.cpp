// CRC-32, atomic files and checkpoints: round trips, every truncation and single-byte corruption, model mismatches,
// failed loads leaving the model unchanged, failed saves leaving the old file, optimiser state.
#include <doctest/doctest.h>

#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "freemo/io/checkpoint.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_checkpoint {

using namespace freemo;
using namespace freemo::io;
namespace fs = std::filesystem;

namespace {
// A layer with a parameter and a buffer, so checkpoints see both kinds: y = x * scale + shift (shift is a buffer).
template <class T>
struct ScaleShift {
  using scalar_type = T;
  using workspace_type = nn::NoWorkspace;
  static constexpr std::size_t parameter_count = 2;
  static constexpr std::size_t buffer_count = 2;
  static std::string type_name() { return "ScaleShift<2>"; }
  void describe(nn::ParameterTable& t, const nn::Scope& s) const {
    s.add_parameter(t, "scale", {2}, 0);
    s.add_buffer(t, "shift", {2}, 0);
  }
  void initialize(T* p, T* b, Rng& rng) const {
    for (int i = 0; i < 2; ++i) {
      p[i] = static_cast<T>(rng.normal());
      b[i] = static_cast<T>(rng.normal());
    }
  }
  void forward(const nn::Context&, nn::Weights<T> w, const Tensor<T>& x, Tensor<T>& y, nn::NoWorkspace&) const {
    ensure_shape_like(y, x);
    for (std::size_t i = 0; i < x.size(); ++i) y.data()[i] = x.data()[i] * w.params[i % 2] + w.buffers[i % 2];
  }
  void backward(nn::Weights<T>, T*, const Tensor<T>&, const Tensor<T>&, const Tensor<T>&, Tensor<T>*,
                nn::NoWorkspace&) const {}
};

template <class T>
using Net = nn::Sequential<nn::Linear<3, 2, T>, nn::Tanh<T>, ScaleShift<T>>;

/// A fresh, empty directory under the system's temporary directory, removed at scope exit.
struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("freemo-test-checkpoint-" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::permissions(path, fs::perms::owner_all, fs::perm_options::add, ec);
    fs::remove_all(path, ec);
  }
  [[nodiscard]] std::vector<std::string> entries() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(path)) out.push_back(e.path().filename().string());
    return out;
  }
};

template <class M>
std::vector<typename M::scalar_type> snapshot(const M& m) {
  std::vector<typename M::scalar_type> v(m.parameters().begin(), m.parameters().end());
  v.insert(v.end(), m.buffers().begin(), m.buffers().end());
  return v;
}

template <class F>
std::string format_message(F&& fn) {
  try {
    fn();
  } catch (const format_error& e) {
    return e.what();
  }
  FAIL("no format_error");
  return {};
}
bool has(const std::string& msg, const std::string& part) { return msg.find(part) != std::string::npos; }

/// A small valid checkpoint: the model, two metadata entries and an extra tensor.
std::string small_file() {
  nn::Model<Net<float>> m(Net<float>{}, 3);
  const std::vector<float> extra{1.f, 2.f, 3.f};
  return serialize_checkpoint(make_checkpoint(m, {{"mean", "0.5"}, {"dataset", "ted"}},
                                              {StoredTensor::from("stats.std", TensorKind::extra, {3},
                                                                  std::span<const float>(extra))}));
}
}  // namespace

TEST_CASE("crc32 is zlib's CRC-32, whole and incremental") {
  CHECK(crc32(std::string_view("")) == 0u);
  CHECK(crc32(std::string_view("123456789")) == 0xCBF43926u);
  CHECK(crc32(std::string_view("The quick brown fox jumps over the lazy dog")) == 0x414FA339u);
  const std::string_view text = "The quick brown fox jumps over the lazy dog";
  CHECK(crc32(text.substr(10), crc32(text.substr(0, 10))) == 0x414FA339u);
  Crc32 c;
  for (char ch : text) c.update(&ch, 1);
  CHECK(c.value() == 0x414FA339u);
}

TEST_CASE("atomic writes replace the file, leave no temporary files, and keep the old file on failure") {
  TempDir dir;
  const fs::path target = dir.path / "file.bin";
  write_file_atomically(target, "first");
  CHECK(read_file(target) == "first");
  write_file_atomically(target, std::string(100000, 'x'));
  CHECK(read_file(target) == std::string(100000, 'x'));
  write_file_atomically(target, "");
  CHECK(read_file(target).empty());
  write_file_atomically(target, "kept");
  CHECK(dir.entries() == std::vector<std::string>{"file.bin"});

  // The target is a directory: the rename fails, nothing is left behind.
  fs::create_directory(dir.path / "adir");
  CHECK_THROWS_AS(write_file_atomically(dir.path / "adir", "x"), io_error);
  CHECK(fs::is_directory(dir.path / "adir"));
  // Inside a directory that does not exist: the message names the path and the reason.
  try {
    write_file_atomically(dir.path / "missing" / "f.bin", "x");
    FAIL("no io_error");
  } catch (const io_error& e) {
    const std::string msg = e.what();
    CHECK(has(msg, (dir.path / "missing" / "f.bin").string()));
    CHECK(has(msg, "the folder '" + (dir.path / "missing").string() + "' does not exist"));
  }

  // A write that fails half-way (file-size limit): the old file keeps its contents, the temporary file is gone.
  {
    const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit old_limit{};
    REQUIRE(::getrlimit(RLIMIT_FSIZE, &old_limit) == 0);
    rlimit small = old_limit;
    small.rlim_cur = 1000;
    REQUIRE(::setrlimit(RLIMIT_FSIZE, &small) == 0);
    bool threw = false;
    try {
      write_file_atomically(target, std::string(5000, 'y'));
    } catch (const io_error& e) {
      threw = true;
      CHECK(has(e.what(), target.string()));
    }
    ::setrlimit(RLIMIT_FSIZE, &old_limit);
    std::signal(SIGXFSZ, old_handler);
    CHECK(threw);
  }
  CHECK(read_file(target) == "kept");
  std::vector<std::string> names = dir.entries();
  std::sort(names.begin(), names.end());
  CHECK(names == std::vector<std::string>{"adir", "file.bin"});

  try {
    (void)read_file(dir.path / "nothing-here");
    FAIL("no io_error");
  } catch (const io_error& e) {
    CHECK(has(e.what(), "nothing-here"));
    CHECK(has(e.what(), "No such file or directory"));
  }
  CHECK_THROWS_AS((void)read_file(dir.path / "adir"), io_error);
}

TEST_CASE("checkpoint round trip in float and double, with metadata and extra tensors") {
  TempDir dir;
  auto round_trip = [&](auto tag) {
    using T = decltype(tag);
    nn::Model<Net<T>> a(Net<T>{}, 1), b(Net<T>{}, 2);
    REQUIRE(snapshot(a) != snapshot(b));
    const std::vector<T> extra{T(0.25), T(-1), T(3e-7)};
    const fs::path file = dir.path / (std::string("model-") + nn::scalar_name<T>() + ".fmo");
    save(a, file, {{"note", "x=1"}, {"", "empty key is fine"}},
         {StoredTensor::from("stats.mean", TensorKind::extra, {3}, std::span<const T>(extra))});
    const Checkpoint ckpt = load(b, file);
    CHECK(snapshot(a) == snapshot(b));
    CHECK(ckpt.model_type == nn::Model<Net<T>>::type_name());
    CHECK(ckpt.metadata.at("note") == "x=1");
    CHECK(ckpt.metadata.at("") == "empty key is fine");
    const StoredTensor* s = ckpt.find("stats.mean");
    REQUIRE(s);
    CHECK(s->kind == TensorKind::extra);
    CHECK(s->values<T>() == extra);
    const StoredTensor* shift = ckpt.find("2.shift");
    REQUIRE(shift);
    CHECK(shift->kind == TensorKind::buffer);
    CHECK(shift->scalar == scalar_type_of<T>());
    CHECK(ckpt.find("0.weight")->shape == Shape{2, 3});
  };
  round_trip(float{});
  round_trip(double{});
  CHECK(dir.entries().size() == 2);  // no temporary files
}

TEST_CASE("the encoding is explicit little-endian with the documented layout") {
  Checkpoint c{"M", {{"k", "v"}}, {}};
  const double value = 1.0;
  c.tensors.push_back(StoredTensor::from("t", TensorKind::buffer, {1}, std::span<const double>(&value, 1)));
  const std::string bytes = serialize_checkpoint(c);
  std::string expected("\x89" "FREEMO\n", 8);
  expected += std::string("\x01\x00\x00\x00", 4);                      // version
  expected += std::string("\x01\x00\x00\x00", 4) + "M";                // model type
  expected += std::string("\x01\x00\x00\x00", 4);                      // one metadata entry
  expected += std::string("\x01\x00\x00\x00", 4) + "k" + std::string("\x01\x00\x00\x00", 4) + "v";
  expected += std::string("\x01\x00\x00\x00", 4);                      // one tensor
  const std::size_t record = expected.size();
  expected += std::string("\x01\x00\x00\x00", 4) + "t";                // name
  expected += std::string("\x01\x02", 2);                              // buffer, float64
  expected += std::string("\x01\x00\x00\x00", 4);                      // rank 1
  expected += std::string("\x01\x00\x00\x00\x00\x00\x00\x00", 8);      // dim 1
  expected += std::string("\x00\x00\x00\x00\x00\x00\xf0\x3f", 8);      // 1.0 little-endian
  const std::uint32_t tcrc = crc32(std::string_view(expected).substr(record));
  for (int i = 0; i < 4; ++i) expected.push_back(static_cast<char>((tcrc >> (8 * i)) & 0xFF));
  const std::uint32_t fcrc = crc32(expected);
  for (int i = 0; i < 4; ++i) expected.push_back(static_cast<char>((fcrc >> (8 * i)) & 0xFF));
  CHECK(bytes == expected);
  const Checkpoint back = parse_checkpoint(bytes, "mem");
  CHECK(back.tensors.at(0).values<double>() == std::vector<double>{1.0});
}

TEST_CASE("every truncation of a checkpoint is a format_error") {
  const std::string file = small_file();
  REQUIRE_NOTHROW(parse_checkpoint(file, "small"));
  std::size_t truncated_messages = 0, naming_tensor = 0;
  for (std::size_t n = 0; n < file.size(); ++n) {
    const std::string msg = format_message([&] { (void)parse_checkpoint(std::string_view(file).substr(0, n), "small"); });
    CHECK(has(msg, "checkpoint 'small'"));
    if (has(msg, "truncated at byte " + std::to_string(n))) ++truncated_messages;
    if (has(msg, "tensor '2.scale'")) ++naming_tensor;
  }
  // All but the empty file (and prefixes that end exactly between records, which a count makes impossible) say
  // "truncated"; those inside the second parameter name it.
  CHECK(truncated_messages > file.size() * 9 / 10);
  CHECK(naming_tensor > 0);
  const std::string inside = format_message([&] { (void)parse_checkpoint(file.substr(0, file.size() - 30), "small"); });
  CHECK(has(inside, "truncated"));

  // The same through real files.
  TempDir dir;
  for (std::size_t n : {std::size_t{0}, std::size_t{5}, std::size_t{40}, file.size() - 1}) {
    const fs::path p = dir.path / ("cut-" + std::to_string(n));
    write_file_atomically(p, std::string_view(file).substr(0, n));
    const std::string msg = format_message([&] { (void)load_checkpoint(p); });
    CHECK(has(msg, p.string()));
  }
}

TEST_CASE("every single flipped byte of a checkpoint is detected") {
  const std::string file = small_file();
  std::size_t tensor_crc_hits = 0;
  for (std::size_t i = 0; i < file.size(); ++i) {
    for (unsigned char mask : {0x01, 0x80, 0xFF}) {
      std::string bad = file;
      bad[i] = static_cast<char>(static_cast<unsigned char>(bad[i]) ^ mask);
      const std::string msg = format_message([&] { (void)parse_checkpoint(bad, "flipped"); });
      if (has(msg, "checksum mismatch in tensor")) ++tensor_crc_hits;
    }
  }
  CHECK(tensor_crc_hits > 0);
  // A flip inside the data of '0.weight' is reported as that tensor's checksum mismatch.
  const std::size_t at = file.find("0.weight") + 8 + 1 + 1 + 4 + 16 + 5;
  std::string bad = file;
  bad[at] ^= 0x10;
  const std::string msg = format_message([&] { (void)parse_checkpoint(bad, "flipped"); });
  CHECK(has(msg, "checksum mismatch in tensor '0.weight'"));
}

TEST_CASE("wrong magic, unknown version, trailing bytes, corrupt sizes") {
  const std::string file = small_file();
  std::string bad = file;
  bad[1] = 'X';
  CHECK(has(format_message([&] { (void)parse_checkpoint(bad, "f"); }), "not a freemo checkpoint"));
  CHECK(has(format_message([&] { (void)parse_checkpoint("PK\x03\x04 a zip file, not ours", "f"); }),
            "not a freemo checkpoint"));
  CHECK(has(format_message([&] { (void)parse_checkpoint("hi", "f"); }), "not a freemo checkpoint"));
  bad = file;
  bad[8] = 2;  // version 2
  const std::string v = format_message([&] { (void)parse_checkpoint(bad, "f"); });
  CHECK(has(v, "unknown format version 2"));
  CHECK(has(v, "reads version 1"));
  CHECK(has(format_message([&] { (void)parse_checkpoint(file + "x", "f"); }), "unexpected bytes after the end"));

  // Hand-made headers whose counts and sizes cannot be true (checked before any checksum or allocation).
  auto header = [] {
    std::string h(checkpoint_magic);
    detail::put_u32(h, checkpoint_version);
    detail::put_str(h, "M", "");
    detail::put_u32(h, 0);  // no metadata
    return h;
  };
  std::string many = header();
  detail::put_u32(many, 0xFFFFFFFFu);
  CHECK(has(format_message([&] { (void)parse_checkpoint(many, "f"); }), "impossible"));
  auto tensor_head = [&](std::uint32_t rank, std::vector<std::uint64_t> dims) {
    std::string h = header();
    detail::put_u32(h, 1);
    detail::put_str(h, "big", "");
    detail::put_u8(h, 0);
    detail::put_u8(h, 2);
    detail::put_u32(h, rank);
    for (auto d : dims) detail::put_u64(h, d);
    h += std::string(64, '\0');
    return h;
  };
  const std::string overflow = format_message([&] {
    (void)parse_checkpoint(tensor_head(3, {1ull << 40, 1ull << 40, 1ull << 40}), "f");
  });
  CHECK(has(overflow, "overflows"));
  CHECK(has(overflow, "'big'"));
  const std::string huge = format_message([&] { (void)parse_checkpoint(tensor_head(2, {1ull << 30, 1ull << 20}), "f"); });
  CHECK(has(huge, "truncated"));
  CHECK(has(huge, "'big'"));
  CHECK(has(format_message([&] { (void)parse_checkpoint(tensor_head(1000, {}), "f"); }), "rank 1000"));
  std::string long_name = header();
  detail::put_u32(long_name, 1);
  detail::put_u32(long_name, 0x7FFFFFFFu);  // a name longer than the file
  long_name += std::string(20, 'a');
  CHECK(has(format_message([&] { (void)parse_checkpoint(long_name, "f"); }), "truncated"));
}

TEST_CASE("loading refuses another model, a missing, renamed or reshaped tensor, another scalar type") {
  TempDir dir;
  nn::Model<Net<float>> model(Net<float>{}, 5);
  const auto before = snapshot(model);
  auto check_refused = [&](const fs::path& p, std::vector<std::string> parts) {
    const std::string msg = format_message([&] { (void)load(model, p); });
    INFO(msg);
    CHECK(has(msg, p.string()));
    for (const auto& part : parts) CHECK(has(msg, part));
    CHECK(snapshot(model) == before);  // never half-loaded
  };

  nn::Model<nn::Linear<3, 5>> other;
  save(other, dir.path / "other");
  check_refused(dir.path / "other", {"Linear<3,5>", nn::Model<Net<float>>::type_name()});

  nn::Model<Net<float>> source(Net<float>{}, 9);
  auto edited = [&](const char* name, auto edit) {
    Checkpoint c = make_checkpoint(source);
    edit(c);
    save_checkpoint(dir.path / name, c);
    return dir.path / name;
  };
  // The last tensor is wrong: the earlier ones must not have been copied either.
  check_refused(edited("renamed", [](Checkpoint& c) { c.tensors.back().name = "2.shifts"; }),
                {"buffer '2.shift' of shape (2,) is missing", "unexpected buffer '2.shifts'"});
  check_refused(edited("missing", [](Checkpoint& c) { c.tensors.erase(c.tensors.begin() + 1); }),
                {"parameter '0.bias' of shape (2,) is missing"});
  check_refused(edited("reshaped", [](Checkpoint& c) { c.tensors[0].shape = {3, 2}; }),
                {"'0.weight' has shape (3, 2) in the file, (2, 3) in the model"});
  check_refused(edited("kind", [](Checkpoint& c) { c.tensors.back().kind = TensorKind::parameter; }),
                {"'2.shift' is a parameter in the file, a buffer in the model"});
  check_refused(edited("added", [](Checkpoint& c) {
                  const float v = 1;
                  c.tensors.push_back(
                      StoredTensor::from("3.weight", TensorKind::parameter, {1}, std::span<const float>(&v, 1)));
                }),
                {"unexpected parameter '3.weight'"});
  // Valid checksums, a NaN inside: refused, naming the tensor and the index, the model unchanged.
  check_refused(edited("nan", [](Checkpoint& c) {
                  const float v[2] = {1.0f, std::numeric_limits<float>::quiet_NaN()};
                  c.tensors.back() = StoredTensor::from("2.shift", TensorKind::buffer, {2}, std::span<const float>(v));
                }),
                {"buffer '2.shift' holds a non-finite value (nan) at index 1"});
  nn::Model<Net<double>> as_double(Net<double>{}, 9);
  save(as_double, dir.path / "double");
  check_refused(dir.path / "double", {"float64 in the file, float32 in the model"});

  // Extra tensors do not disturb loading; the good file loads.
  save(source, dir.path / "good", {}, optimizer_state(optim::Adam<float>()));
  (void)load(model, dir.path / "good");
  CHECK(snapshot(model) == snapshot(source));
}

TEST_CASE("saving refuses invalid checkpoints") {
  nn::Model<Net<float>> m;
  const float v = 1;
  auto one = [&](const char* name, TensorKind kind) {
    return StoredTensor::from(name, kind, {1}, std::span<const float>(&v, 1));
  };
  CHECK_THROWS_AS(make_checkpoint(m, {}, {one("x", TensorKind::parameter)}), value_error);
  CHECK_THROWS_AS(serialize_checkpoint(make_checkpoint(m, {}, {one("0.weight", TensorKind::extra)})), value_error);
  CHECK_THROWS_AS(serialize_checkpoint(Checkpoint{"M", {}, {one("", TensorKind::extra)}}), value_error);
  StoredTensor wrong = one("w", TensorKind::extra);
  wrong.shape = {2};
  CHECK_THROWS_AS(serialize_checkpoint(Checkpoint{"M", {}, {wrong}}), value_error);
  CHECK_THROWS_AS(StoredTensor::from("s", TensorKind::extra, {2}, std::span<const float>(&v, 1)), shape_error);
  CHECK_THROWS_AS((void)one("f", TensorKind::extra).values<double>(), value_error);
}

TEST_CASE("optimiser and scheduler state survive a checkpoint") {
  TempDir dir;
  nn::Model<Net<float>> model(Net<float>{}, 4);
  optim::Adam<float> adam({.lr = 1e-3, .amsgrad = true});
  optim::SGD<float> sgd({.lr = 0.1, .momentum = 0.9});
  optim::StepLR sched(adam, 2, 0.5);
  std::vector<float> q(model.parameters().begin(), model.parameters().end());
  for (int s = 0; s < 3; ++s) {
    for (std::size_t i = 0; i < model.gradients().size(); ++i) model.gradients()[i] = 0.1f * float(i + s) - 0.3f;
    adam.step(model);
    sgd.step(std::span<float>(q), std::span<const float>(model.gradients()));
    sched.step(adam);
  }
  auto extras = optimizer_state(adam);
  for (auto& t : optimizer_state(sgd, "sgd.")) extras.push_back(std::move(t));
  for (auto& t : scheduler_state(sched)) extras.push_back(std::move(t));
  save(model, dir.path / "train", {{"epoch", "3"}}, extras);

  nn::Model<Net<float>> model2(Net<float>{}, 99);
  optim::Adam<float> adam2({.lr = 1.0, .amsgrad = true});
  optim::SGD<float> sgd2({.lr = 0.5, .momentum = 0.9});
  optim::StepLR sched2(1.0, 2, 0.5);
  const Checkpoint ckpt = load(model2, dir.path / "train");
  restore_optimizer_state(adam2, ckpt);
  restore_optimizer_state(sgd2, ckpt, "sgd.");
  restore_scheduler_state(sched2, ckpt);
  CHECK(adam2.step_count() == 3);
  CHECK(adam2.lr() == adam.lr());
  CHECK(sgd2.lr() == sgd.lr());
  CHECK(sched2.last_epoch() == 3);
  CHECK(sched2.lr() == sched.lr());

  std::vector<float> q2 = q;
  for (std::size_t i = 0; i < model.gradients().size(); ++i)
    model.gradients()[i] = model2.gradients()[i] = 0.05f * float(i) - 0.2f;
  adam.step(model);
  adam2.step(model2);
  sgd.step(std::span<float>(q), std::span<const float>(model.gradients()));
  sgd2.step(std::span<float>(q2), std::span<const float>(model2.gradients()));
  CHECK(snapshot(model) == snapshot(model2));
  CHECK(q == q2);
  CHECK(sched.step() == sched2.step());

  optim::Adam<float> plain;  // amsgrad off: refuses the amsgrad state and stays unchanged
  CHECK(has(format_message([&] { restore_optimizer_state(plain, ckpt); }), "amsgrad"));
  CHECK(plain.step_count() == 0);
  optim::Adam<double> wrong_type({.amsgrad = true});
  CHECK(has(format_message([&] { restore_optimizer_state(wrong_type, ckpt); }), "float32"));
  CHECK(has(format_message([&] { restore_optimizer_state(adam2, ckpt, "nothing."); }), "'nothing.step'"));
}

}  // namespace test_checkpoint
