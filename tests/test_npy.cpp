// .npy reading and writing: numpy's own files, every supported dtype and order, and every way a file can be broken.
#include <doctest/doctest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <xtensor/xnpy.hpp>

#include "freemo/io/npy.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_npy {

using namespace freemo;
namespace fs = std::filesystem;

namespace {
/// A .npy file assembled by hand: header dict and raw data bytes, as numpy's format specification lays them out.
std::string npy_file(const std::string& dict, const std::string& data, int major = 1) {
  std::string header = dict;
  const std::size_t prefix = major == 1 ? 10 : 12;
  header.append((64 - (prefix + header.size() + 1) % 64) % 64, ' ');
  header += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(major);
  out += '\0';
  const std::size_t n = header.size();
  for (std::size_t b = 0; b < (major == 1 ? 2u : 4u); ++b) out += static_cast<char>((n >> (8 * b)) & 0xff);
  return out + header + data;
}
template <class S>
std::string raw(std::initializer_list<S> values, bool big_endian = false) {
  std::string out;
  for (S v : values) {
    char b[sizeof(S)];
    std::memcpy(b, &v, sizeof(S));
    if (big_endian) std::reverse(b, b + sizeof(S));
    out.append(b, sizeof(S));
  }
  return out;
}
fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("freemo-npy-test-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("files written by numpy read the same as with xtensor's reader") {
  // Every golden file was written by numpy.save; xt::load_npy is an independent reader of correct files.
  const fs::path file = fs::path(FREEMO_GOLDEN_DIR) / "linear" / "input.npy";
  REQUIRE_MESSAGE(fs::exists(file), "missing golden file " << file);
  const Tensor<double> ours = io::load_npy<double>(file);
  const Tensor<double> theirs = xt::load_npy<double>(file.string());
  CHECK(ours.shape() == theirs.shape());
  CHECK(ours == theirs);
}

TEST_CASE("dtypes, byte orders, Fortran order and versions are converted to row-major T") {
  SUBCASE("float32 little-endian, 2 x 3") {
    auto t = io::parse_npy<double>(
        npy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", raw<float>({1, 2, 3, 4, 5, 6.5f})));
    REQUIRE(shape_of(t) == Shape{2, 3});
    CHECK(t(1, 2) == 6.5);
  }
  SUBCASE("float64 big-endian") {
    auto t = io::parse_npy<float>(
        npy_file("{'descr': '>f8', 'fortran_order': False, 'shape': (3,), }", raw<double>({1.5, -2, 3}, true)));
    CHECK(t(0) == 1.5f);
    CHECK(t(1) == -2.0f);
  }
  SUBCASE("int16 (raw audio samples) and uint8 and bool") {
    auto a = io::parse_npy<float>(
        npy_file("{'descr': '<i2', 'fortran_order': False, 'shape': (2,), }", raw<std::int16_t>({-32768, 32767})));
    CHECK(a(0) == -32768.0f);
    CHECK(a(1) == 32767.0f);
    auto b = io::parse_npy<float>(npy_file("{'descr': '|u1', 'fortran_order': False, 'shape': (2,), }", "\x07\xff"));
    CHECK(b(1) == 255.0f);
    auto c = io::parse_npy<float>(npy_file("{'descr': '|b1', 'fortran_order': False, 'shape': (2,), }", std::string("\x01\x00", 2)));
    CHECK(c(0) == 1.0f);
    CHECK(c(1) == 0.0f);
  }
  SUBCASE("Fortran order: column-major data becomes the same logical array in row-major memory") {
    // Logical [[1, 2, 3], [4, 5, 6]] stored column by column.
    auto t = io::parse_npy<double>(
        npy_file("{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }", raw<double>({1, 4, 2, 5, 3, 6})));
    REQUIRE(shape_of(t) == Shape{2, 3});
    CHECK(t(0, 1) == 2.0);
    CHECK(t(1, 0) == 4.0);
    CHECK(t.data()[1] == 2.0);
  }
  SUBCASE("format version 2.0 and a scalar") {
    auto t = io::parse_npy<double>(npy_file("{'descr': '<f8', 'fortran_order': False, 'shape': (), }",
                                            raw<double>({42}), 2));
    CHECK(t.dimension() == 0);
    CHECK(t() == 42.0);
  }
  SUBCASE("an empty array") {
    auto t = io::parse_npy<float>(npy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (0, 4), }", ""));
    CHECK(shape_of(t) == Shape{0, 4});
  }
}

TEST_CASE("save_npy round-trips float and double and writes a header numpy reads") {
  const fs::path dir = temp_dir();
  Tensor<float> f = {{1.0f, -2.5f, 3.25f}, {4.0f, 5.0f, 6.0f}};
  io::save_npy(dir / "f.npy", f);
  CHECK(io::load_npy<float>(dir / "f.npy") == f);
  CHECK(xt::load_npy<float>((dir / "f.npy").string()) == f);  // an independent reader agrees
  Tensor<double> d = {0.1, 0.2, 0.3};
  io::save_npy(dir / "d.npy", d);
  CHECK(io::load_npy<double>(dir / "d.npy") == d);
  const std::string bytes = io::npy_bytes(d);
  CHECK(bytes.find("'shape': (3,)") != std::string::npos);
  CHECK((bytes.size() - 3 * sizeof(double)) % 64 == 0);  // data starts on a 64-byte boundary
  fs::remove_all(dir);
}

TEST_CASE("every broken file is a format_error that names the file and the reason") {
  const std::string good = io::npy_bytes(Tensor<double>{{1.0, 2.0}, {3.0, 4.0}});
  SUBCASE("every truncation") {
    for (std::size_t n = 0; n < good.size(); ++n) {
      CAPTURE(n);
      CHECK_THROWS_AS((void)io::parse_npy<double>(std::string_view(good).substr(0, n), "cut.npy"), format_error);
    }
  }
  SUBCASE("messages") {
    auto message = [](const std::string& bytes) {
      try {
        (void)io::parse_npy<double>(bytes, "bad.npy");
      } catch (const format_error& e) {
        return std::string(e.what());
      }
      return std::string("no error");
    };
    CHECK(message(good.substr(0, good.size() - 1)).find("truncated") != std::string::npos);
    CHECK(message(good.substr(0, good.size() - 1)).find("bad.npy") != std::string::npos);
    CHECK(message(good + "xx").find("bytes after the data") != std::string::npos);
    CHECK(message("hello world, this is not numpy").find("magic") != std::string::npos);
    CHECK(message(npy_file("{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", std::string(16, '\0')))
              .find("unsupported dtype") != std::string::npos);
    CHECK(message(npy_file("{'descr': '<f8', 'shape': (1,), }", std::string(8, '\0'))).find("fortran_order") !=
          std::string::npos);
    CHECK(message(npy_file("{'descr': '<f8', 'fortran_order': False, 'shape': (a,), }", "")).find("shape") !=
          std::string::npos);
    CHECK(message(npy_file("{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999, 99999999999), }", ""))
              .find("bad.npy") != std::string::npos);
  }
  SUBCASE("a missing file is an io_error naming it") {
    CHECK_THROWS_AS((void)io::load_npy<float>("/nonexistent/dir/x.npy"), io_error);
  }
}

}  // namespace test_npy
