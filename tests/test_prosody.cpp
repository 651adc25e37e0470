// Prosody features (audio/prosody.hpp, onset.hpp, pitch.hpp) on signals with known answers: clicks at known times
// give onsets within one frame (10 ms); sines and a harmonic tone of known f0 give pitch within 1 %; silence is
// unvoiced with the floor energy; white noise is mostly unvoiced; the peak picker follows librosa's rule on
// hand-made envelopes. Then real speech: LibriVox clips from Debian's pocketsphinx-testdata, the project's audio
// fixtures when present, and the TED clips with their word alignments when the real data (docs/data.md) is present.
#include <doctest/doctest.h>

#include "test_support.hpp"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "freemo/audio/prosody.hpp"
#include "freemo/text/textgrid.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_prosody {

using namespace freemo;
using namespace freemo::audio;
namespace fs = std::filesystem;

namespace {

constexpr double pi = 3.14159265358979323846;
const fs::path repo_root = freemo::test::source_dir();

/// Mono samples in [-1, 1] of a 16 kHz WAV (libsndfile's float read; the first channel if there are several).
std::vector<float> read_wav(const fs::path& p) {
  SF_INFO info{};
  SNDFILE* f = sf_open(p.c_str(), SFM_READ, &info);
  REQUIRE_MESSAGE(f != nullptr, p.string());
  REQUIRE(info.samplerate == 16000);
  std::vector<float> all(std::size_t(info.frames) * std::size_t(info.channels));
  REQUIRE(sf_readf_float(f, all.data(), info.frames) == info.frames);
  sf_close(f);
  std::vector<float> x(std::size_t(info.frames));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = all[i * std::size_t(info.channels)];
  return x;
}

template <class T>
std::vector<T> sine(double f0, double seconds, double amp = 0.5, double sr = 16000) {
  std::vector<T> x(std::size_t(seconds * sr));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = T(amp * std::sin(2 * pi * f0 * double(i) / sr + 0.3));
  return x;
}

template <class T>
double median(std::vector<T> v) {
  REQUIRE(!v.empty());
  std::sort(v.begin(), v.end());
  return double(v[v.size() / 2]);
}

}  // namespace

TEST_CASE("onsets: clicks at known times are found within one frame, and nothing else") {
  const double sr = 16000;
  const std::vector<double> click_times = {0.25, 0.6013, 1.0, 1.3771, 1.8, 2.2049, 2.61};
  std::vector<float> x(std::size_t(3.0 * sr), 0.0f);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 1e-4f);  // -80 dBFS background, so the spectrum is not all floor
  for (float& v : x) v = noise(rng);
  for (double t : click_times) {
    const auto s = std::size_t(std::llround(t * sr));
    x[s] += 0.9f;
    x[s + 1] -= 0.5f;
  }
  const OnsetDetector<float> det;
  CHECK(det.options().frame_rate() == 100.0);
  const std::vector<float> env = det.strength(x);
  CHECK(env.size() == 1 + x.size() / 160);
  const std::vector<double> got = det.onset_times(x);
  INFO("onsets found: " << got.size());
  REQUIRE(got.size() == click_times.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    INFO("click at " << click_times[i] << " s, onset at " << got[i] << " s");
    CHECK(std::abs(got[i] - click_times[i]) <= 0.010);  // one frame
  }
}

TEST_CASE("onsets: tone bursts, in double precision") {
  // 440 Hz bursts of 100 ms starting abruptly at known times and fading out over 50 ms (an abrupt stop would
  // splash broadband energy, itself an onset); onsets at the burst starts (within one frame).
  const double sr = 16000;
  const std::vector<double> starts = {0.3, 0.9, 1.45};
  std::vector<double> x(std::size_t(1.8 * sr), 0.0);
  const std::size_t len = std::size_t(0.15 * sr), fade = std::size_t(0.05 * sr);
  for (double s : starts)
    for (std::size_t i = 0; i < len; ++i) {
      const double g = i + fade < len ? 1.0 : 0.5 + 0.5 * std::cos(pi * double(i + fade - len) / double(fade));
      x[std::size_t(s * sr) + i] = 0.3 * g * std::sin(2 * pi * 440 * double(i) / sr);
    }
  const OnsetDetector<double> det;
  const std::vector<double> got = det.onset_times(x);
  REQUIRE(got.size() == starts.size());
  for (std::size_t i = 0; i < got.size(); ++i) CHECK(std::abs(got[i] - starts[i]) <= 0.010);
}

TEST_CASE("onsets: librosa's peak-picking rule on hand-made envelopes") {
  const OnsetDetector<double> det;  // 100 fps: pre_max 3, post_max 1, pre_avg 10, post_avg 11, wait 3, delta 0.07
  std::vector<double> e(60, 0.0);
  e[10] = 0.8;   // a peak: the max of e[7..10], above the mean of e[0..20] + delta
  e[13] = 1.0;   // the max of e[10..13], but within wait (3 frames) of 10: dropped
  e[20] = 0.9;   // kept
  e[30] = 0.05;  // a local max, but below the mean of e[20..40] + delta: dropped
  e[45] = 0.5;
  e[46] = 0.5;   // equal neighbours: 45 is the max of e[42..45], 46 the max of e[43..46]; 46 is within wait of 45
  const auto p = det.pick(e);
  CHECK(p == std::vector<std::size_t>{10, 20, 45});
  CHECK(det.pick(std::vector<double>(20, 0.3)).empty());  // constant envelope
  CHECK(det.pick(std::vector<double>{}).empty());
  // Silence: no onsets, an all-zero envelope.
  const std::vector<float> silence(16000, 0.0f);
  const OnsetDetector<float> detf;
  CHECK(detf.onset_frames(silence).empty());
  const auto env = detf.strength(silence);
  CHECK(std::all_of(env.begin(), env.end(), [](float v) { return v == 0.0f; }));
}

TEST_CASE("pitch: sines and a harmonic tone of known f0 within 1 %") {
  const PitchTracker<float> yin;
  for (double f0 : {70.0, 100.0, 155.5, 220.0, 330.0, 480.0}) {
    const auto x = sine<float>(f0, 0.6);
    const PitchTrack<float> tr = yin.track(x);
    CHECK(tr.f0.size() == 1 + x.size() / 160);
    // Interior frames (whole analysis window inside the signal).
    for (std::size_t t = 4; t + 4 < tr.f0.size(); ++t) {
      INFO("f0 " << f0 << " frame " << t << " got " << tr.f0[t]);
      REQUIRE(tr.voiced[t] == 1);
      CHECK(std::abs(tr.f0[t] - f0) <= 0.01 * f0);
      CHECK(tr.periodicity[t] > 0.9f);
    }
  }
  // A tone with a weak fundamental and strong 2nd/3rd harmonics (as voiced speech): still f0, not an octave up.
  const double f0 = 125;
  std::vector<double> x(9600);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double ph = 2 * pi * f0 * double(i) / 16000;
    x[i] = 0.2 * std::sin(ph) + 0.5 * std::sin(2 * ph + 1) + 0.4 * std::sin(3 * ph + 2) + 0.2 * std::sin(5 * ph);
  }
  const PitchTrack<double> tr = PitchTracker<double>().track(x);
  for (std::size_t t = 4; t + 4 < tr.f0.size(); ++t) {
    INFO("frame " << t << " got " << tr.f0[t]);
    REQUIRE(tr.voiced[t] == 1);
    CHECK(std::abs(tr.f0[t] - f0) <= 0.01 * f0);
  }
}

TEST_CASE("prosody: silence is unvoiced with the floor energy; noise is mostly unvoiced; a sine's energy") {
  const ProsodyExtractor<float> pe;
  const std::vector<float> silence(8000, 0.0f);
  const Prosody<float> p = pe.compute(silence);
  CHECK(p.frame_rate == 100.0);
  CHECK(p.num_frames() == 51);
  CHECK(p.onset_strength.size() == 51);
  CHECK(p.pitch.f0.size() == 51);
  for (std::size_t t = 0; t < p.num_frames(); ++t) {
    CHECK(p.pitch.voiced[t] == 0);
    CHECK(p.pitch.f0[t] == 0.0f);
    CHECK(p.log_energy[t] == doctest::Approx(std::log(1e-10)));
  }
  CHECK(p.onset_frames.empty());

  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.0f, 0.1f);
  std::vector<float> noise(16000);
  for (float& v : noise) v = g(rng);
  const PitchTrack<float> tn = pe.pitch_tracker().track(noise);
  const auto voiced = std::count(tn.voiced.begin(), tn.voiced.end(), std::uint8_t(1));
  CHECK(voiced <= std::ptrdiff_t(tn.voiced.size() / 20));  // at most 5 % of white-noise frames voiced

  // A sine of amplitude a over a whole 400-sample window: sum x^2 = 400 a^2 / 2 (5 periods of 200 Hz fit exactly).
  const auto s = sine<float>(200, 0.5, 0.5);
  const auto e = pe.log_energy(s);
  for (std::size_t t = 3; t + 3 < e.size(); ++t) CHECK(e[t] == doctest::Approx(std::log(400 * 0.25 / 2)).epsilon(1e-4));
  // Energy is exact at the edges too: frame 0 sums samples 0..199 only.
  double first = 0;
  for (std::size_t i = 0; i < 200; ++i) first += double(s[i]) * double(s[i]);
  CHECK(e[0] == doctest::Approx(std::log(first)).epsilon(1e-5));
}

TEST_CASE("prosody: options are validated, and a const extractor is shared by threads") {
  ProsodyOptions o;
  o.pitch.fmin = 10;  // period 1600 samples does not fit twice in 1024
  CHECK_THROWS_WITH_AS(ProsodyExtractor<float>{o}, doctest::Contains("frame_length 1024 is too short for fmin 10"),
                       value_error);
  o = {};
  o.hop_length = 0;
  CHECK_THROWS_AS(ProsodyExtractor<float>{o}, value_error);
  o = {};
  o.onset.n_fft = 511;
  CHECK_THROWS_WITH_AS(ProsodyExtractor<float>{o}, doctest::Contains("n_fft 511 must be even"), value_error);
  o = {};
  o.pitch.fmax = 9000;
  CHECK_THROWS_AS(ProsodyExtractor<float>{o}, value_error);

  const ProsodyExtractor<float> pe;
  const auto x = sine<float>(180, 1.0);
  const Prosody<float> ref = pe.compute(x);
  std::vector<Prosody<float>> outs(4);
  std::vector<std::thread> threads;
  for (auto& out : outs) threads.emplace_back([&] { out = pe.compute(x); });
  for (auto& t : threads) t.join();
  for (const auto& out : outs) {
    CHECK(out.log_energy == ref.log_energy);
    CHECK(out.onset_strength == ref.onset_strength);
    CHECK(out.pitch.f0 == ref.pitch.f0);
  }
}

TEST_CASE("prosody: real read speech (LibriVox clips of pocketsphinx-testdata, the project's audio fixtures)") {
  std::vector<fs::path> files;
  const fs::path librivox = "/usr/share/pocketsphinx/test/data/librivox";
  const fs::path fixtures = repo_root / "tests" / "fixtures" / "audio";
  for (const fs::path& dir : {librivox, fixtures})
    if (fs::is_directory(dir))
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".wav") {
          SF_INFO info{};
          if (SNDFILE* f = sf_open(e.path().c_str(), SFM_READ, &info)) {
            sf_close(f);
            // Speech-length 16 kHz files only (the fixtures also hold tiny or synthetic test files).
            if (info.samplerate == 16000 && info.frames >= 16000 * 2) files.push_back(e.path());
          }
        }
  if (files.empty()) {
    MESSAGE("skipped: no speech WAVs found in " << librivox.string() << " (apt-get install pocketsphinx-testdata) or "
                                                << fixtures.string());
    return;
  }
  const ProsodyExtractor<float> pe;
  for (const fs::path& f : files) {
    INFO(f.string());
    const auto x = read_wav(f);
    const double seconds = double(x.size()) / 16000;
    const Prosody<float> p = pe.compute(x);
    const double rate = double(p.onset_times.size()) / seconds;
    const auto nv = std::count(p.pitch.voiced.begin(), p.pitch.voiced.end(), std::uint8_t(1));
    const double voiced = double(nv) / double(p.num_frames());
    std::vector<float> f0s;
    for (std::size_t t = 0; t < p.num_frames(); ++t)
      if (p.pitch.voiced[t]) f0s.push_back(p.pitch.f0[t]);
    MESSAGE(f.filename().string() << ": " << seconds << " s, " << p.onset_times.size() << " onsets (" << rate
                                  << "/s), voiced fraction " << voiced);
    // Read speech has 3-6 syllables per second; onsets should be of that order.
    CHECK(rate >= 1.0);
    CHECK(rate <= 10.0);
    CHECK(voiced >= 0.2);
    CHECK(voiced <= 0.9);
    if (!f0s.empty()) {
      INFO("median f0 " << median(f0s));
      CHECK(median(f0s) >= 70.0);
      CHECK(median(f0s) <= 300.0);
    }
  }
}

TEST_CASE("prosody: TED speech with its word alignment (real data)") {
  const fs::path dir = freemo::test::data_dir() / "ted" / "audio";
  if (!fs::exists(dir)) {
    MESSAGE("skipped: real data not found at " << dir.string() << " (set FREEMO_DATA to the real-data folder: docs/data.md)");
    return;
  }
  const ProsodyExtractor<float> pe;
  for (const char* name : {"clip000028_tCAkv4ggPgI", "clip000040_TWeBl1yQ1oI", "clip000040_ozfGHONpdTA"}) {
    INFO(name);
    const auto x = read_wav(dir / (std::string(name) + ".wav"));
    const text::TextGrid g = text::read_textgrid(dir / (std::string(name) + ".TextGrid"));
    const Prosody<float> p = pe.compute(x);
    std::size_t words = 0;
    double in_words_voiced = 0, in_words = 0, pause_voiced = 0, pause = 0, e_word = 0, e_pause = 0;
    for (const auto& iv : g.tiers[0].intervals) {
      words += !iv.text.empty();
      for (auto t = std::size_t(std::ceil(iv.xmin * 100)); t < std::size_t(iv.xmax * 100) && t < p.num_frames();
           ++t) {
        if (iv.text.empty()) {
          pause += 1, pause_voiced += p.pitch.voiced[t], e_pause += p.log_energy[t];
        } else {
          in_words += 1, in_words_voiced += p.pitch.voiced[t], e_word += p.log_energy[t];
        }
      }
    }
    const double per_word = double(p.onset_times.size()) / double(words);
    MESSAGE(std::string(name) << ": " << p.onset_times.size() << " onsets for " << words << " words; voiced in words "
                 << in_words_voiced / in_words << ", in pauses " << pause_voiced / std::max(pause, 1.0));
    CHECK(per_word >= 0.4);
    CHECK(per_word <= 3.0);
    CHECK(in_words_voiced / in_words >= 0.3);
    if (pause >= 30) {  // at least 0.3 s of pauses: they are quieter and less voiced than the words
      CHECK(pause_voiced / pause < in_words_voiced / in_words);
      CHECK(e_pause / pause < e_word / in_words);
    }
  }
}

}  // namespace test_prosody
