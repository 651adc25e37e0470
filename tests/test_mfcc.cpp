// MFCC parity and options:
//  - the project's fixtures (tests/fixtures/audio) against goldens made by tests/reference/make_mfcc_goldens.py:
//    psf_paper / psf_dev against the numpy reimplementation of python_speech_features 0.6.1 (tolerance 1e-4
//    absolute on every coefficient), kaldi against torchaudio.compliance.kaldi.mfcc on float64 samples (1e-3 absolute);
//  - the real recordings of FREEMO_DATA (docs/data.md) against goldens the real python_speech_features 0.6.1
//    computed (1e-4 absolute; skipped with a message when the data folder is absent);
//  - hand-computable facts: frame counts, the DCT of a constant, silent frames, option validation, short input.
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/io/npy.hpp"

using namespace freemo;
using namespace freemo::audio;
namespace fs = std::filesystem;

#ifndef FREEMO_GOLDEN_DIR
#define FREEMO_GOLDEN_DIR "tests/golden"
#endif

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_mfcc {

namespace {

const fs::path repo_root = freemo::test::source_dir();
const fs::path fixtures = repo_root / "tests" / "fixtures" / "audio";
const fs::path golden_mfcc = fs::path(FREEMO_GOLDEN_DIR) / "mfcc";

MfccOptions preset(const std::string& name) {
  if (name == "psf_paper") return MfccOptions::psf_paper();
  if (name == "psf_dev") return MfccOptions::psf_dev();
  return MfccOptions::kaldi();
}

/// Largest absolute difference; fails the check (with the worst element) when above tol or when shapes differ.
template <class T>
double check_close(const Tensor<T>& a, const Tensor<double>& g, double tol, const std::string& what) {
  INFO(what);
  REQUIRE(a.dimension() == 2);
  REQUIRE(g.dimension() == 2);
  REQUIRE(a.shape()[0] == g.shape()[0]);
  REQUIRE(a.shape()[1] == g.shape()[1]);
  double worst = 0;
  std::size_t at = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double d = std::abs(double(a.data()[i]) - g.data()[i]);
    if (!(d <= worst)) {
      worst = d;
      at = i;
    }
  }
  const std::size_t C = g.shape()[1];
  INFO("worst at frame " << at / C << " coefficient " << at % C << ": " << double(a.data()[at]) << " vs golden "
                         << g.data()[at]);
  CHECK(worst <= tol);
  MESSAGE(what << ": max |diff| " << worst << " (tolerance " << tol << ")");
  return worst;
}

}  // namespace

TEST_CASE("frame counts follow psf framesig and Kaldi snip-edges") {
  const Mfcc<double> paper(MfccOptions::psf_paper()), dev(MfccOptions::psf_dev()), kaldi(MfccOptions::kaldi());
  CHECK(paper.num_frames(399) == 0);
  CHECK(paper.num_frames(400) == 1);
  CHECK(paper.num_frames(401) == 2);  // 1 + ceil(1 / 160)
  CHECK(paper.num_frames(560) == 2);
  CHECK(paper.num_frames(561) == 3);
  CHECK(paper.num_frames(16000) == 99);  // 1 + ceil(15600 / 160) = 1 + ceil(97.5) = 99
  CHECK(dev.num_frames(16000) == 26);    // 1 + ceil(15600 / 640) = 1 + 24.375 -> 26
  CHECK(kaldi.num_frames(16000) == 98);  // 1 + floor(15600 / 160) = 98
  CHECK(kaldi.num_frames(16079) == 98);
  CHECK(kaldi.num_frames(16080) == 99);
  CHECK(paper.num_coefficients() == 13);
  CHECK(dev.num_coefficients() == 64);
}

TEST_CASE("a silent signal gives log(eps) energies and a zero cepstrum (hand computation)") {
  // psf: every power is exactly 0 -> replaced by float64 eps; log(eps) = -36.0436533891171...; the DCT of a constant
  // vector v of length 26 is (sqrt(26) v, 0, ..., 0), and C0 is then replaced by log(eps) as well.
  const std::vector<float> zeros(1000, 0.0f);
  const Tensor<double> f = Mfcc<double>(MfccOptions::psf_paper()).compute(zeros);
  REQUIRE(f.shape()[0] == 5);
  const double log_eps = std::log(2.220446049250313e-16);
  for (std::size_t t = 0; t < 5; ++t) {
    CHECK(f(t, 0) == doctest::Approx(log_eps).epsilon(1e-15));
    for (std::size_t c = 1; c < 13; ++c) CHECK(std::abs(f(t, c)) < 1e-10);
  }
  // Kaldi: log(max(0, float eps)) for the energy and every filter.
  const Tensor<double> k = Mfcc<double>(MfccOptions::kaldi()).compute(zeros);
  REQUIRE(k.shape()[0] == 4);
  CHECK(k(0, 0) == doctest::Approx(std::log(1.1920928955078125e-07)).epsilon(1e-15));
  CHECK(std::abs(k(3, 5)) < 1e-12);
}

TEST_CASE("psf energy is the sum of the power spectrum (hand computation on an impulse)") {
  // A unit impulse at the first sample (int16 scale 32768 * 2^-15 = 1) with pre-emphasis: the first frame holds
  // y = (1, -0.97, 0, ...); |Y_k|^2 = 1 + 0.97^2 - 2 * 0.97 cos(2 pi k / 512); psf energy = sum_{k=0}^{256} |Y_k|^2
  // / 512.
  std::vector<double> x(400, 0.0);
  x[0] = 1.0 / 32768;
  const Tensor<double> f = Mfcc<double>(MfccOptions::psf_paper()).compute(x);
  double e = 0;
  for (int k = 0; k <= 256; ++k) e += 1 + 0.97 * 0.97 - 2 * 0.97 * std::cos(2 * M_PI * k / 512);
  CHECK(f(0, 0) == doctest::Approx(std::log(e / 512)).epsilon(1e-12));
}

TEST_CASE("options are validated with clear messages") {
  auto rejects = [](MfccOptions o, const std::string& fragment) {
    INFO("expected a value_error containing '" << fragment << "'");
    try {
      Mfcc<float> m(o);
      FAIL("no exception");
    } catch (const value_error& e) {
      INFO("message: " << e.what());
      CHECK(std::string(e.what()).find(fragment) != std::string::npos);
    }
  };
  MfccOptions o = MfccOptions::psf_paper();
  o.num_coefficients = 27;
  rejects(o, "more coefficients (27) than filters (26)");
  o = MfccOptions::psf_paper();
  o.high_freq = 8001;
  rejects(o, "above the Nyquist frequency 8000");
  o = MfccOptions::psf_paper();
  o.fft_size = 256;
  rejects(o, "longer than the FFT");
  o = MfccOptions::psf_dev();
  o.frame_shift = 0;
  rejects(o, "frame_shift");
  o = MfccOptions::kaldi();
  o.low_freq = 9000;
  rejects(o, "low_freq");
  o = MfccOptions::kaldi();
  o.preemphasis = 1.5;
  rejects(o, "preemphasis");
  o = MfccOptions::kaldi();
  o.sample_rate = -1;
  rejects(o, "sample_rate");
  CHECK_NOTHROW(MfccOptions::psf_paper().validate());
  CHECK_NOTHROW(MfccOptions::psf_dev().validate());
  CHECK_NOTHROW(MfccOptions::kaldi().validate());
  CHECK(MfccOptions::preset("kaldi").name == "kaldi");
  CHECK_THROWS_AS(MfccOptions::preset("htk"), value_error);
}

TEST_CASE("an input shorter than one frame is refused") {
  const Mfcc<float> m(MfccOptions::psf_paper());
  const std::vector<float> short_input(399, 0.1f);
  CHECK_THROWS_WITH_AS(m.compute(short_input), doctest::Contains("shorter than one frame (400 samples"),
                       value_error);
  CHECK_THROWS_AS(m.compute(std::vector<float>{}), value_error);
  auto ws = m.make_workspace();
  std::vector<float> out(13);
  const std::vector<float> x(800, 0.0f);
  CHECK_THROWS_AS(m.compute(std::span<const float>(x), std::span<float>(out), ws), shape_error);
}

TEST_CASE("fixtures match their goldens: psf presets 1e-4, kaldi 1e-3") {
  for (const std::string clip : {"speech_a", "speech_b"}) {
    const Audio a = read_audio(fixtures / (clip + ".wav"));
    REQUIRE(a.sample_rate == 16000);
    for (const std::string p : {"psf_paper", "psf_dev", "kaldi"}) {
      const Tensor<double> g = io::load_npy<double>(golden_mfcc / (clip + "." + p + ".npy"));
      const double tol = p == "kaldi" ? 1e-3 : 1e-4;
      check_close(Mfcc<double>(preset(p)).compute(a.samples), g, tol, clip + " " + p + " <double>");
      check_close(Mfcc<float>(preset(p)).compute(a.samples), g, tol, clip + " " + p + " <float, double compute>");
      // The int16-scale view divided back is the same signal: identical features.
      const std::vector<float> i16 = a.int16_scale();
      std::vector<double> back(i16.begin(), i16.end());
      for (auto& v : back) v /= 32768.0;
      const Tensor<double> f1 = Mfcc<double>(preset(p)).compute(a.samples);
      const Tensor<double> f2 = Mfcc<double>(preset(p)).compute(back);
      CHECK(f1 == f2);
    }
  }
}

TEST_CASE("float compute stays close on speech (measured, not a parity claim)") {
  const Audio a = read_audio(fixtures / "speech_a.wav");
  for (const std::string p : {"psf_paper", "psf_dev", "kaldi"}) {
    const Tensor<double> g = io::load_npy<double>(golden_mfcc / ("speech_a." + p + ".npy"));
    // Float FFT rounding is ~1e-7 of a frame's peak, so filters far below it lose accuracy in their log: measured
    // 5e-5 (psf) and 4e-4 (kaldi) here, up to 1.2e-4 on the real clips.
    check_close(Mfcc<float, float>(preset(p)).compute(a.samples), g, 2e-3, "speech_a " + p + " <float, float>");
  }
}

TEST_CASE("a FLAC of a WAV gives bitwise the same features") {
  const Audio w = read_audio(fixtures / "speech_a.wav"), f = read_audio(fixtures / "speech_a.flac");
  REQUIRE(w.samples == f.samples);
  const Mfcc<float> m(MfccOptions::psf_paper());
  CHECK(m.compute(w.samples) == m.compute(f.samples));
}

TEST_CASE("a const extractor gives identical results from several threads") {
  const Audio a = read_audio(fixtures / "speech_b.wav");
  const Mfcc<float> m(MfccOptions::psf_paper());
  const Tensor<float> ref = m.compute(a.samples);
  std::vector<Tensor<float>> got(4);
  std::vector<std::thread> th;
  for (int i = 0; i < 4; ++i) th.emplace_back([&, i] { got[i] = m.compute(a.samples); });
  for (auto& t : th) t.join();
  for (const auto& g : got) CHECK(g == ref);
}

TEST_CASE("real recordings match python_speech_features 0.6.1 within 1e-4 (FREEMO_DATA)") {
  const fs::path data = freemo::test::data_dir();
  if (!fs::exists(data / "golden" / "mfcc")) {
    MESSAGE("skipped: the real-data folder is absent (set FREEMO_DATA: docs/data.md)");
    return;
  }
  const std::vector<std::pair<std::string, std::string>> clips = {{"ted/audio", "clip000028_tCAkv4ggPgI"},
                                                                  {"ted/audio", "clip000040_TWeBl1yQ1oI"},
                                                                  {"ted/audio", "clip000040_ozfGHONpdTA"},
                                                                  {"zeggs", "067_Speech_2_part1"}};
  double worst[2] = {0, 0};
  for (const auto& [dir, clip] : clips) {
    const fs::path wav = data / dir / (clip + ".wav");
    const Audio a = read_audio(wav);
    REQUIRE(a.sample_rate == 16000);
    int i = 0;
    for (const std::string p : {"psf_paper", "psf_dev"}) {
      const Tensor<double> g = io::load_npy<double>(data / "golden" / "mfcc" / (clip + "." + p + ".npy"));
      const double e = check_close(Mfcc<double>(preset(p)).compute(a.samples), g, 1e-4, clip + " " + p);
      worst[i] = std::max(worst[i], e);
      check_close(Mfcc<float>(preset(p)).compute(a.samples), g, 1e-4, clip + " " + p + " <float output>");
      ++i;
    }
  }
  MESSAGE("real data: worst psf_paper " << worst[0] << ", psf_dev " << worst[1]);
}

TEST_CASE("psf_dev: a hop longer than the window can leave a last frame of padding only") {
  // 401 samples, L = 400, H = 640: psf framesig gives 1 + ceil(1 / 640) = 2 frames, the second is
  // padsignal[640:1040], all zeros -> log(eps) energy and a zero cepstrum.
  std::vector<float> x(401);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = float(std::sin(0.05 * double(i)) * 0.3);
  const Tensor<double> f = Mfcc<double>(MfccOptions::psf_dev()).compute(x);
  REQUIRE(f.shape()[0] == 2);
  CHECK(f(1, 0) == doctest::Approx(std::log(2.220446049250313e-16)).epsilon(1e-15));
  CHECK(std::abs(f(1, 1)) < 1e-10);
  CHECK(f(0, 0) > -10);
}

}  // namespace test_mfcc
