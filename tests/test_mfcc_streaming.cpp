// Streaming MFCC against the offline extractor (bitwise, for random chunk sizes including single samples, with the
// psf last-frame padding at flush), and the alignment of features to motion frames (official-code rules).
#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "freemo/audio/align.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/streaming.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_mfcc_streaming {

using namespace freemo;
using namespace freemo::audio;
namespace fs = std::filesystem;

namespace {

const fs::path fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "audio";

/// Streams `x` in random chunks of 0 .. max_chunk samples (a quarter of them single samples) and returns all
/// frames, flush included.
template <class T, class C>
std::vector<T> stream_all(const Mfcc<T, C>& m, const std::vector<float>& x, std::mt19937& rng,
                          std::size_t max_chunk) {
  MfccStream<T, C> s(m);
  std::vector<T> out;
  std::uniform_int_distribution<std::size_t> pick(0, max_chunk);
  std::size_t pos = 0;
  bool counts_ok = true;
  while (pos < x.size()) {
    std::size_t n = std::min(pick(rng), x.size() - pos);
    if (rng() % 4 == 0) n = std::min<std::size_t>(1, x.size() - pos);  // many single samples
    const std::size_t before = out.size();
    const std::size_t made = s.push(std::span<const float>(x.data() + pos, n), out);
    counts_ok = counts_ok && (out.size() - before == made * m.num_coefficients());
    pos += n;
  }
  CHECK(counts_ok);
  s.flush(out);
  CHECK(s.frames_emitted() == m.num_frames(x.size()));
  return out;
}

template <class T, class C>
void check_bitwise(const MfccOptions& opt, const std::vector<float>& x, unsigned seed) {
  const Mfcc<T, C> m(opt);
  const Tensor<T> offline = m.compute(x);
  std::mt19937 rng(seed);
  for (const std::size_t max_chunk : {std::size_t{1}, std::size_t{7}, std::size_t{500}, std::size_t{5000}}) {
    INFO(opt.name << " sizeof(T) " << sizeof(T) << " sizeof(C) " << sizeof(C) << " chunks up to " << max_chunk
                  << ", " << x.size() << " samples");
    const std::vector<T> streamed = stream_all(m, x, rng, max_chunk);
    REQUIRE(streamed.size() == offline.size());
    CHECK(std::memcmp(streamed.data(), offline.data(), streamed.size() * sizeof(T)) == 0);
  }
}

}  // namespace

TEST_CASE("streamed frames are bitwise identical to the offline ones, padded last frame included") {
  const Audio a = read_audio(fixtures / "speech_b.wav");
  // Lengths that leave 0, 1 and many samples for the padded last frame, and (0) the rest of the clip.
  for (const std::size_t n : {std::size_t{400}, std::size_t{401}, std::size_t{560}, std::size_t{7777}, std::size_t{0}}) {
    const std::size_t len = n ? n : a.samples.size() - 3000;
    const std::vector<float> x(a.samples.begin() + 3000,
                               a.samples.begin() + 3000 + static_cast<std::ptrdiff_t>(len));
    for (const char* p : {"psf_paper", "psf_dev", "kaldi"}) {
      check_bitwise<double, double>(MfccOptions::preset(p), x, 1u + unsigned(n));
      check_bitwise<float, double>(MfccOptions::preset(p), x, 2u + unsigned(n));
      check_bitwise<float, float>(MfccOptions::preset(p), x, 3u + unsigned(n));
    }
  }
}

TEST_CASE("a stream refuses a signal shorter than one frame and use after flush; reset starts again") {
  const Mfcc<float> m(MfccOptions::psf_paper());
  MfccStream<float> s(m);
  std::vector<float> out;
  const std::vector<float> x(399, 0.25f);
  CHECK(s.push(x, out) == 0);
  CHECK_THROWS_WITH_AS(s.flush(out), doctest::Contains("shorter than one frame"), value_error);
  s.reset();
  const std::vector<float> y(1000, 0.25f);
  CHECK(s.push(y, out) == 4);  // frames starting at 0, 160, 320, 480 are complete (480 + 400 <= 1000)
  CHECK(s.flush(out) == 1);    // 1 + ceil(600 / 160) = 5 frames in all
  CHECK(out.size() == 5 * 13);
  CHECK_THROWS_AS(s.push(y, out), value_error);
  CHECK_THROWS_AS(s.flush(out), value_error);
  s.reset();
  out.clear();
  CHECK(s.push(std::vector<float>{}, out) == 0);
  CHECK(s.samples_pushed() == 0);
}

TEST_CASE("feature frames per motion frame: 4 for psf_paper, 1 for psf_dev at 25 fps") {
  CHECK(feature_frames_per_motion_frame(MfccOptions::psf_paper(), 25) == 4);
  CHECK(feature_frames_per_motion_frame(MfccOptions::psf_dev(), 25) == 1);
  CHECK(feature_frames_per_motion_frame(MfccOptions::kaldi(), 50) == 2);
  CHECK_THROWS_AS(feature_frames_per_motion_frame(MfccOptions::psf_paper(), 30), value_error);
  CHECK_THROWS_AS(feature_frames_per_motion_frame(MfccOptions::psf_dev(), 50), value_error);
}

TEST_CASE("features of motion frames [a, b) with zero and reflect padding (numpy np.pad semantics)") {
  // 10 feature frames of 2 coefficients, row i = (i, 100 + i).
  Tensor<double> f = Tensor<double>::from_shape({10, 2});
  for (std::size_t i = 0; i < 10; ++i) {
    f(i, 0) = double(i);
    f(i, 1) = 100.0 + double(i);
  }
  // psf_paper-like: 4 rows per motion frame; motion frames [1, 3) -> rows 4..11, of which 4..9 exist.
  const Tensor<double> z = features_for_motion_frames(f, 1, 3, 4, ChunkPadding::zeros);
  REQUIRE(z.shape()[0] == 8);
  const double zeros_expected[8] = {4, 5, 6, 7, 8, 9, 0, 0};
  for (std::size_t i = 0; i < 8; ++i) CHECK(z(i, 0) == zeros_expected[i]);
  CHECK(z(7, 1) == 0);
  CHECK(z(5, 1) == 109);
  // np.pad([4..9], (0, 2), 'reflect') -> ..., 9, 8, 7
  const Tensor<double> r = features_for_motion_frames(f, 1, 3, 4, ChunkPadding::reflect);
  const double reflect_expected[8] = {4, 5, 6, 7, 8, 9, 8, 7};
  for (std::size_t i = 0; i < 8; ++i) CHECK(r(i, 0) == reflect_expected[i]);
  CHECK(r(6, 1) == 108);
  // Longer padding than the slice: np.pad([8, 9], (0, 5), 'reflect') = [8, 9, 8, 9, 8, 9, 8];
  // np.pad([0, 1, 2], (0, 9), 'reflect') = [0 1 2 1 0 1 2 1 0 1 2 1]; a single row is repeated.
  const Tensor<double> r2 = features_for_motion_frames(f, 8, 15, 1, ChunkPadding::reflect);
  const double r2_expected[7] = {8, 9, 8, 9, 8, 9, 8};
  for (std::size_t i = 0; i < 7; ++i) CHECK(r2(i, 0) == r2_expected[i]);
  Tensor<double> g = Tensor<double>::from_shape({3, 1});
  for (std::size_t i = 0; i < 3; ++i) g(i, 0) = double(i);
  const Tensor<double> r3 = features_for_motion_frames(g, 0, 12, 1, ChunkPadding::reflect);
  const double r3_expected[12] = {0, 1, 2, 1, 0, 1, 2, 1, 0, 1, 2, 1};
  for (std::size_t i = 0; i < 12; ++i) CHECK(r3(i, 0) == r3_expected[i]);
  const Tensor<double> r4 = features_for_motion_frames(f, 9, 12, 1, ChunkPadding::reflect);
  for (std::size_t i = 0; i < 3; ++i) CHECK(r4(i, 0) == 9);
  // Entirely past the end: zeros work, reflect has nothing to mirror.
  const Tensor<double> z2 = features_for_motion_frames(f, 20, 22, 4, ChunkPadding::zeros);
  CHECK(z2.shape()[0] == 8);
  CHECK(z2(3, 1) == 0);
  CHECK_THROWS_AS(features_for_motion_frames(f, 20, 22, 4, ChunkPadding::reflect), value_error);
  CHECK_THROWS_AS(features_for_motion_frames(f, 3, 2, 4), value_error);
  CHECK_THROWS_AS(features_for_motion_frames(Tensor<double>::from_shape({10}), 0, 1, 4), shape_error);
}

TEST_CASE("one second chunks of a real clip: 100 psf_paper rows and 25 psf_dev rows per chunk") {
  const Audio a = read_audio(fixtures / "speech_a.wav");  // 2.76 s -> chunk 2 is partial
  const Tensor<float> paper = Mfcc<float>(MfccOptions::psf_paper()).compute(a.samples);
  const Tensor<float> dev = Mfcc<float>(MfccOptions::psf_dev()).compute(a.samples);
  const std::size_t rp = feature_frames_per_motion_frame(MfccOptions::psf_paper(), 25);
  const std::size_t rd = feature_frames_per_motion_frame(MfccOptions::psf_dev(), 25);
  for (std::size_t s = 0; s < 3; ++s) {
    const Tensor<float> cp = features_for_motion_frames(paper, 25 * s, 25 * s + 25, rp, ChunkPadding::zeros);
    const Tensor<float> cd = features_for_motion_frames(dev, 25 * s, 25 * s + 25, rd, ChunkPadding::zeros);
    CHECK(cp.shape()[0] == 100);
    CHECK(cp.shape()[1] == 13);
    CHECK(cd.shape()[0] == 25);
    CHECK(cd.shape()[1] == 64);
    for (std::size_t i = 0; i < 100; ++i) {
      const std::size_t row = 100 * s + i;
      CHECK(cp(i, 5) == (row < paper.shape()[0] ? paper(row, 5) : 0.0f));
    }
  }
}

}  // namespace test_mfcc_streaming
