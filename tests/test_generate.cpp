// Generation (model/generate.hpp) with a tiny FreeMo: shapes and units; the official loop (each chunk predicted from
// the whole previous chunk, z from the prior at c = 1, z = 0 plus G_r at c = 0) against a hand-written loop over
// FreeMo::predict; the chunk audio against audio::features_for_motion_frames; seeds; all-zero codes give identical
// samples (no randomness at c = 0); streaming equals offline bit for bit for any push sizes; bad input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <xtensor/xview.hpp>

#include "freemo/model/generate.hpp"
#include "freemo/model/seam_smoothing.hpp"
#include "tiny_freemo.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_generate {

using namespace freemo;
using namespace freemo::model;
using freemo::test::TinyFreeMo;

namespace {

struct Fixture {
  Parameters<TinyFreeMo> model{TinyFreeMo{}, 7};
  motion::NormStats<float> stats;
  audio::Mfcc<float> mfcc{audio::MfccOptions::psf_paper()};
  std::vector<float> samples;  // 3.3 s of a chirp with noise, 16 kHz
  Tensor<float> features;
  Tensor<float> initial;       // (25, 108) localised
  Fixture() {
    Rng rng(3);
    stats.mean = Tensor<float>::from_shape({108});
    stats.stddev = Tensor<float>::from_shape({108});
    for (std::size_t d = 0; d < 108; ++d) {
      stats.mean(d) = static_cast<float>(0.1 * rng.normal());
      stats.stddev(d) = static_cast<float>(0.5 + rng.uniform01());
    }
    samples.resize(52800);
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const double t = static_cast<double>(i) / 16000.0;
      samples[i] = static_cast<float>(0.3 * std::sin(2 * M_PI * (200 + 150 * t) * t) + 0.02 * rng.normal());
    }
    features = mfcc.compute(samples);
    initial = Tensor<float>::from_shape({25, 108});
    for (auto& v : initial) v = static_cast<float>(rng.normal());
  }
};

Fixture& fx() {
  static Fixture f;
  return f;
}

}  // namespace

TEST_CASE("generate: shape, and the official loop written out by hand") {
  auto& f = fx();
  const std::vector<int> codes{1, 0, 0, 1};
  GenerateOptions o;
  o.samples = 3;
  o.seed = 11;
  const Tensor<float> out = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, codes, f.initial, o);
  REQUIRE(out.shape() == Shape{3, 100, 108});
  for (float v : out) REQUIRE(std::isfinite(v));

  // By hand: normalise the initial chunk into (B, D, T), predict chunk by chunk, denormalise.
  Tensor<float> prev = Tensor<float>::from_shape({3, 108, 25});
  for (std::size_t b = 0; b < 3; ++b)
    for (std::size_t d = 0; d < 108; ++d)
      for (std::size_t t = 0; t < 25; ++t)
        prev(b, d, t) = (f.initial(t, d) - f.stats.mean(d)) / f.stats.stddev(d);
  Rng rng(11);
  TinyFreeMo::Workspace ws;
  double worst = 0;
  for (std::size_t s = 0; s < 4; ++s) {
    const Tensor<float> rows = audio::features_for_motion_frames(f.features, 25 * s, 25 * (s + 1), 4);
    Tensor<float> audio = Tensor<float>::from_shape({3, 13, 100});
    for (std::size_t b = 0; b < 3; ++b)
      for (std::size_t c = 0; c < 13; ++c)
        for (std::size_t a = 0; a < 100; ++a) audio(b, c, a) = rows(a, c);
    Tensor<float> next;
    f.model.net().predict(f.model.weights(), codes[s] ? Mode::trans : Mode::zero, prev, audio, 25, rng, next, ws);
    for (std::size_t b = 0; b < 3; ++b)
      for (std::size_t d = 0; d < 108; ++d)
        for (std::size_t t = 0; t < 25; ++t) {
          const double want = static_cast<double>(next(b, d, t)) * f.stats.stddev(d) + f.stats.mean(d);
          worst = std::max(worst, std::abs(want - out(b, 25 * s + t, d)) / (1.0 + std::abs(want)));
        }
    prev = next;
  }
  MESSAGE("generate vs the hand-written loop: worst relative difference " << worst);
  CHECK(worst < 1e-6);  // the same network calls; only the float denormalisation's rounding differs
  // The last chunk runs past the 3.3 s of audio: its features are zero-padded (rows 330..399).
  CHECK(f.features.shape()[0] < 400);
}

TEST_CASE("generate: seeds, samples and the zero mode") {
  auto& f = fx();
  GenerateOptions o;
  o.samples = 4;
  o.seed = 1;
  const std::vector<int> trans{1, 1, 0};
  const Tensor<float> a = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, trans, f.initial, o);
  const Tensor<float> b = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, trans, f.initial, o);
  CHECK(a == b);
  o.seed = 2;
  const Tensor<float> c = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, trans, f.initial, o);
  CHECK(a != c);
  // Samples differ from each other after a c = 1 chunk (z drawn per sample) ...
  double spread = 0;
  for (std::size_t i = 0; i < 75 * 108; ++i) spread = std::max(spread, std::abs(double(a.data()[i]) - a.data()[75 * 108 + i]));
  CHECK(spread > 1e-4);
  // ... and agree when every code is 0 (z = 0: nothing random), whatever the seed: bitwise between seeds, and up to
  // float rounding between samples (the vector kernels' rounding of a batch row depends on where the row starts).
  const std::vector<int> zero{0, 0, 0};
  const Tensor<float> z1 = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, zero, f.initial, o);
  o.seed = 99;
  const Tensor<float> z2 = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, zero, f.initial, o);
  CHECK(z1 == z2);
  double between = 0;
  for (std::size_t s = 1; s < 4; ++s)
    for (std::size_t i = 0; i < 75 * 108; ++i)
      between = std::max(between, std::abs(double(z1.data()[i]) - z1.data()[s * 75 * 108 + i]) /
                                      (1.0 + std::abs(double(z1.data()[i]))));
  MESSAGE("all-zero codes: worst relative difference between samples " << between << " (after c = 1: " << spread
                                                                          << ")");
  CHECK(between < 1e-5);
}

TEST_CASE("streaming generation equals offline, bit for bit, for any push sizes") {
  auto& f = fx();
  const std::vector<int> codes{0, 1, 0, 1};
  GenerateOptions o;
  o.samples = 2;
  o.seed = 5;
  const Tensor<float> offline = generate(f.model.net(), f.model.weights(), f.stats, f.features, 4, codes, f.initial, o);
  for (std::size_t push : {std::size_t{160}, std::size_t{16000}, std::size_t{7001}, std::size_t{52800}}) {
    StreamingGenerator<TinyFreeMo> sg(f.model.net(), f.model.weights(), f.stats, f.mfcc, codes, f.initial, o);
    std::vector<Tensor<float>> chunks;
    std::size_t emitted_before_end = 0;
    for (std::size_t i = 0; i < f.samples.size(); i += push) {
      const std::size_t n = std::min(push, f.samples.size() - i);
      for (auto& c : sg.push(std::span<const float>(f.samples.data() + i, n))) chunks.push_back(std::move(c));
    }
    emitted_before_end = chunks.size();
    for (auto& c : sg.finish()) chunks.push_back(std::move(c));
    CAPTURE(push);
    CHECK(emitted_before_end == 3);  // chunks 0-2 are complete within the 3.3 s; chunk 3 waits for the end
    REQUIRE(chunks.size() == 4);
    bool same = true;
    for (std::size_t s = 0; s < 4; ++s)
      for (std::size_t b = 0; b < 2; ++b)
        same = same && std::equal(chunks[s].data() + b * 25 * 108, chunks[s].data() + (b + 1) * 25 * 108,
                                  offline.data() + (b * 100 + s * 25) * 108);
    CHECK(same);
    CHECK_THROWS_AS(sg.finish(), value_error);
    // the callback overloads hand over the same chunks, one call each
    StreamingGenerator<TinyFreeMo> cb(f.model.net(), f.model.weights(), f.stats, f.mfcc, codes, f.initial, o);
    std::vector<Tensor<float>> handed;
    const auto keep = [&](const Tensor<float>& c) { handed.push_back(c); };
    std::size_t made = 0;
    for (std::size_t i = 0; i < f.samples.size(); i += push)
      made += cb.push(std::span<const float>(f.samples.data() + i, std::min(push, f.samples.size() - i)), keep);
    made += cb.finish(keep);
    CHECK(made == 4);
    REQUIRE(handed.size() == 4);
    for (std::size_t s = 0; s < 4; ++s) CHECK(handed[s] == chunks[s]);
  }
}

TEST_CASE("seam smoothing: the official draw_utils rule, by hand") {
  // A step at the seam of frame 25: 0 before, 1 from it on. Smoothed frames 22..28 (t mod 25 in {22, 23, 24, 0, 1,
  // 2, 3}, t in [10, F - 3)), each the mean of frames t-3..t+3 with the frames before t already smoothed:
  //   t = 22: (0 x 6 + 1) / 7 = 1/7;  t = 23: (1/7 + 0 + 0 + 1 + 1) / 7 = 15/49;
  //   t = 24: (1/7 + 15/49 + 0 + 1 + 1 + 1) / 7 = 169/343;  t = 25: (1/7 + 15/49 + 169/343 + 4) / 7 = 1695/2401.
  Tensor<double> x = Tensor<double>::from_shape({32, 1});
  for (std::size_t t = 0; t < 32; ++t) x(t, 0) = t < 25 ? 0.0 : 1.0;
  const Tensor<double> y = smoothed_seams(x);
  CHECK(y(22, 0) == doctest::Approx(1.0 / 7).epsilon(1e-14));
  CHECK(y(23, 0) == doctest::Approx(15.0 / 49).epsilon(1e-14));
  CHECK(y(24, 0) == doctest::Approx(169.0 / 343).epsilon(1e-14));
  CHECK(y(25, 0) == doctest::Approx(1695.0 / 2401).epsilon(1e-14));
  for (std::size_t t = 26; t <= 28; ++t) CHECK(y(t, 0) < 1.0);  // still pulled down by the smoothed frames before
  for (std::size_t t : {0, 1, 2, 3, 9, 10, 21, 29, 30, 31}) CHECK(y(t, 0) == x(t, 0));
  // Only frames with 3 frames after them: in 27 frames, 22 and 23 are smoothed, 24 is not.
  Tensor<double> s27 = xt::view(x, xt::range(0, 27), xt::all());
  smooth_seams(s27);
  CHECK(s27(23, 0) == doctest::Approx(15.0 / 49).epsilon(1e-14));
  CHECK(s27(24, 0) == 0.0);
}

TEST_CASE("seam smoothing: a straight line is unchanged, batches smooth each sample, bad input refused") {
  Tensor<double> line = Tensor<double>::from_shape({3, 80, 2});
  for (std::size_t s = 0; s < 3; ++s)
    for (std::size_t t = 0; t < 80; ++t)
      for (std::size_t d = 0; d < 2; ++d) line(s, t, d) = 0.5 * double(t) * double(s + 1) - double(d);
  const Tensor<double> same = smoothed_seams(line);
  for (std::size_t i = 0; i < line.size(); ++i) CHECK(same.data()[i] == doctest::Approx(line.data()[i]).epsilon(1e-12));
  Tensor<float> step = Tensor<float>::from_shape({2, 60, 1});
  for (std::size_t t = 0; t < 60; ++t) step(0, t, 0) = step(1, t, 0) = t < 50 ? 0.f : 2.f;
  smooth_seams(step);
  CHECK(step(0, 47, 0) == doctest::Approx(2.0 / 7).epsilon(1e-6));  // the seam at 50: frame 47 = 50 - 3
  CHECK(step(1, 47, 0) == step(0, 47, 0));
  CHECK(step(0, 22, 0) == 0.f);
  Tensor<float> bad = Tensor<float>::from_shape({30});
  CHECK_THROWS_AS(smooth_seams(bad), shape_error);
  Tensor<float> inf = Tensor<float>::from_shape({30, 2});
  inf.fill(0.f);
  inf(5, 1) = std::numeric_limits<float>::infinity();
  CHECK_THROWS_AS(smooth_seams(inf), value_error);
  // NaN marks a missing point (a model's absent points): it stays missing, the other dimensions are smoothed.
  Tensor<float> absent = Tensor<float>::from_shape({30, 2});
  for (std::size_t t = 0; t < 30; ++t) {
    absent(t, 0) = t < 25 ? 0.f : 7.f;
    absent(t, 1) = std::numeric_limits<float>::quiet_NaN();
  }
  smooth_seams(absent);
  CHECK(absent(22, 0) == doctest::Approx(7.0 / 7).epsilon(1e-6));  // frames 19..25: one of them 7
  for (std::size_t t = 0; t < 30; ++t) CHECK(std::isnan(absent(t, 1)));
  Tensor<float> ok = Tensor<float>::from_shape({30, 2});
  CHECK_THROWS_AS(smooth_seams(ok, SeamSmoothingOptions{25, 0, 10}), value_error);
  CHECK_THROWS_AS(smooth_seams(ok, SeamSmoothingOptions{25, 13, 13}), value_error);
}

TEST_CASE("generate: bad input is refused with a reason") {
  auto& f = fx();
  GenerateOptions o;
  o.samples = 2;
  const auto& net = f.model.net();
  const auto w = f.model.weights();
  Tensor<float> bad_initial = Tensor<float>::from_shape({24, 108});
  bad_initial.fill(0);
  CHECK_THROWS_WITH_AS(generate(net, w, f.stats, f.features, 4, {1}, bad_initial, o),
                       doctest::Contains("initial pose has shape (24, 108)"), shape_error);
  Tensor<float> nan_initial = f.initial;
  nan_initial(3, 3) = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_AS(generate(net, w, f.stats, f.features, 4, {1}, nan_initial, o), value_error);
  Tensor<float> three = Tensor<float>::from_shape({3, 25, 108});
  three.fill(0);
  CHECK_THROWS_AS(generate(net, w, f.stats, f.features, 4, {1}, three, o), shape_error);  // 3 initial poses, 2 samples
  Tensor<float> wrong_features = Tensor<float>::from_shape({100, 12});
  wrong_features.fill(0);
  CHECK_THROWS_AS(generate(net, w, f.stats, wrong_features, 4, {1}, f.initial, o), shape_error);
  CHECK_THROWS_AS(generate(net, w, f.stats, f.features, 4, {2}, f.initial, o), value_error);
  o.samples = 0;
  CHECK_THROWS_AS(generate(net, w, f.stats, f.features, 4, {1}, f.initial, o), value_error);
}

TEST_CASE("generate: sample counts and output sizes are bounded before anything is allocated") {
  auto& f = fx();
  const auto& net = f.model.net();
  const auto w = f.model.weights();
  GenerateOptions o;
  o.samples = max_generate_samples + 1;  // --samples 1000000 reached 10.5 GB before it failed
  CHECK_THROWS_WITH_AS(generate(net, w, f.stats, f.features, 4, {1}, f.initial, o),
                       doctest::Contains("samples must be 1 to 1024, not 1025"), value_error);
  o.samples = max_generate_samples;
  // 1024 samples of 100,000 chunks would be 2.8e11 values: refused by size, not by an allocation failure.
  const std::vector<int> codes(100000, 0);
  CHECK_THROWS_WITH_AS(generate(net, w, f.stats, f.features, 4, codes, f.initial, o),
                       doctest::Contains("over the limit of 268435456"), value_error);
  o.samples = 2;
  CHECK(generate(net, w, f.stats, f.features, 4, {1, 0}, f.initial, o).shape() == Shape{2, 50, 108});
}

}  // namespace test_generate
