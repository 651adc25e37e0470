// Audio reading: header facts of the fixtures, sample scale of every format (int16/int24/int32/float/double WAV,
// FLAC, OGG), channel mean, resampling with libsoxr, and a clear error (never a crash) for missing, empty,
// unreadable, garbage and truncated files. Files other than the fixtures are written into a temporary folder.
#include <doctest/doctest.h>
#include <sndfile.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/resample.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_audio_file {

using namespace freemo;
using namespace freemo::audio;
namespace fs = std::filesystem;

namespace {

const fs::path fixtures = fs::path(__FILE__).parent_path() / "fixtures" / "audio";

/// A fresh folder under the system's temporary directory, removed at the end of the test.
struct TempDir {
  fs::path path;
  TempDir() {
    static std::atomic<int> n{0};
    const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
    path = fs::temp_directory_path() / ("freemo_audio_test_" + std::to_string(stamp) + "_" + std::to_string(n++));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  fs::path operator/(const std::string& name) const { return path / name; }
};

/// Writes `frames` interleaved float samples with libsndfile in the given format.
void write_sound(const fs::path& p, int format, int rate, int channels, const std::vector<float>& interleaved) {
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = channels;
  info.format = format;
  SNDFILE* f = sf_open(p.string().c_str(), SFM_WRITE, &info);
  REQUIRE_MESSAGE(f != nullptr, sf_strerror(nullptr));
  const auto frames = static_cast<sf_count_t>(interleaved.size() / static_cast<std::size_t>(channels));
  REQUIRE(sf_writef_float(f, interleaved.data(), frames) == frames);
  sf_close(f);
}

void copy_prefix(const fs::path& from, const fs::path& to, std::size_t bytes) {
  std::ifstream in(from, std::ios::binary);
  std::vector<char> buf(bytes);
  in.read(buf.data(), static_cast<std::streamsize>(bytes));
  REQUIRE(in.gcount() == static_cast<std::streamsize>(bytes));
  std::ofstream(to, std::ios::binary).write(buf.data(), static_cast<std::streamsize>(bytes));
}

double snr_db(const std::vector<float>& signal, const std::vector<float>& reference, std::size_t skip) {
  double e = 0, r = 0;
  for (std::size_t i = skip; i + skip < reference.size(); ++i) {
    e += (double(signal[i]) - reference[i]) * (double(signal[i]) - reference[i]);
    r += double(reference[i]) * reference[i];
  }
  return 10 * std::log10(r / e);
}

}  // namespace

TEST_CASE("probe_audio reports rate, channels, frames, duration and sample format") {
  const AudioInfo a = probe_audio(fixtures / "speech_a.wav");
  CHECK(a.sample_rate == 16000);
  CHECK(a.channels == 1);
  CHECK(a.frames == 44225);
  CHECK(a.duration == doctest::Approx(44225.0 / 16000));
  CHECK(a.container == "WAV");
  CHECK(a.sample_format == "PCM_16");
  CHECK(a.sample_format_description.find("16 bit") != std::string::npos);
  CHECK(a.container_description.find("WAV") != std::string::npos);
  const AudioInfo s = probe_audio(fixtures / "speech_a_stereo44k_float.wav");
  CHECK(s.sample_rate == 44100);
  CHECK(s.channels == 2);
  CHECK(s.frames == 17640);
  CHECK(s.sample_format == "FLOAT");
  const AudioInfo f = probe_audio(fixtures / "speech_a.flac");
  CHECK(f.container == "FLAC");
  CHECK(f.sample_format == "PCM_16");
  CHECK(f.frames == 44225);
  const AudioInfo o = probe_audio(fixtures / "speech_a.ogg");
  CHECK(o.container == "OGG");
  CHECK(o.sample_format == "VORBIS");
  CHECK(o.frames == 44225);
}

TEST_CASE("an int16 WAV reads as value / 32768; int16_scale gives the int16 values back") {
  const Audio a = read_audio(fixtures / "speech_a.wav");
  REQUIRE(a.samples.size() == 44225);
  CHECK(a.sample_rate == 16000);
  CHECK(a.duration() == doctest::Approx(2.7640625));
  const std::vector<float> v = a.int16_scale();
  float peak = 0;
  bool integral = true;
  std::size_t first_nonzero = v.size();
  for (std::size_t i = 0; i < v.size(); ++i) {
    integral = integral && v[i] == std::round(v[i]) && std::abs(a.samples[i]) <= 1.0f;
    peak = std::max(peak, std::abs(v[i]));
    if (v[i] != 0 && first_nonzero == v.size()) first_nonzero = i;
  }
  CHECK(integral);
  CHECK(peak == 25318.0f);       // numpy on the same file: abs(x).max()
  CHECK(first_nonzero == 170);   // numpy: np.nonzero(x)[0][0]
}

TEST_CASE("int24, int32, float and double WAVs and FLAC give the same [-1, 1] samples") {
  TempDir tmp;
  const Audio ref = read_audio(fixtures / "speech_a.wav");
  const std::vector<float> x(ref.samples.begin(), ref.samples.begin() + 8000);
  for (const auto& [name, fmt] : std::vector<std::pair<std::string, int>>{
           {"pcm24.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_24},
           {"pcm32.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_32},
           {"float.wav", SF_FORMAT_WAV | SF_FORMAT_FLOAT},
           {"double.wav", SF_FORMAT_WAV | SF_FORMAT_DOUBLE},
           {"pcm24.flac", SF_FORMAT_FLAC | SF_FORMAT_PCM_24}}) {
    INFO(name);
    write_sound(tmp / name, fmt, 16000, 1, x);
    const Audio a = read_audio(tmp / name);
    CHECK(a.samples == x);  // int16 values / 32768 are exact in every one of these formats
  }
  CHECK(probe_audio(tmp / "pcm24.wav").sample_format == "PCM_24");
  CHECK(probe_audio(tmp / "pcm32.wav").sample_format == "PCM_32");
  CHECK(probe_audio(tmp / "double.wav").sample_format == "DOUBLE");
  CHECK(read_audio(fixtures / "speech_a.flac").samples == ref.samples);
}

TEST_CASE("OGG Vorbis decodes to the right length and close to the WAV it was made from") {
  const Audio w = read_audio(fixtures / "speech_a.wav"), o = read_audio(fixtures / "speech_a.ogg");
  REQUIRE(o.samples.size() == w.samples.size());
  const double snr = snr_db(o.samples, w.samples, 0);
  MESSAGE("Vorbis q3 vs WAV: SNR " << snr << " dB");
  CHECK(snr > 15);  // lossy; measured 19.9 dB
}

TEST_CASE("stereo 44.1 kHz float: mean of the channels, resampled to 16 kHz with SOXR_HQ") {
  const fs::path p = fixtures / "speech_a_stereo44k_float.wav";
  // Channel mean at the file's own rate, against the channels read independently.
  const Audio native = read_audio(p, ReadOptions{0});
  REQUIRE(native.sample_rate == 44100);
  REQUIRE(native.samples.size() == 17640);
  SF_INFO info{};
  SNDFILE* f = sf_open(p.string().c_str(), SFM_READ, &info);
  REQUIRE(f);
  std::vector<float> lr(17640 * 2);
  REQUIRE(sf_readf_float(f, lr.data(), 17640) == 17640);
  sf_close(f);
  bool mean_ok = true;
  double right_over_left = 0, ll = 0;
  for (std::size_t i = 0; i < 17640; ++i) {
    mean_ok = mean_ok && native.samples[i] == float((double(lr[2 * i]) + lr[2 * i + 1]) / 2);
    right_over_left += double(lr[2 * i]) * lr[2 * i + 1];
    ll += double(lr[2 * i]) * lr[2 * i];
  }
  CHECK(mean_ok);
  CHECK(right_over_left / ll == doctest::Approx(0.5).epsilon(1e-3));  // the fixture's right channel is 0.5 x left
  // Resampled to 16 kHz: 17640 * 16000 / 44100 = 6400 samples, the same speech as speech_a.wav from 0.3 s (sample
  // 4800) at 0.75 x amplitude; only the band SOXR_HQ and SoX's rate cut near 8 kHz differs.
  const Audio a = read_audio(p);
  REQUIRE(a.sample_rate == 16000);
  REQUIRE(a.samples.size() == 6400);
  const Audio ref = read_audio(fixtures / "speech_a.wav");
  std::vector<float> expect(6400);
  for (std::size_t i = 0; i < 6400; ++i) expect[i] = 0.75f * ref.samples[4800 + i];
  const double snr = snr_db(a.samples, expect, 64);
  MESSAGE("44.1 kHz stereo float -> 16 kHz mono vs the 16 kHz original: SNR " << snr << " dB");
  CHECK(snr > 45);  // measured 62.5 dB
}

TEST_CASE("resample: length round(n * out / in), a 1 kHz sine keeps its amplitude and frequency") {
  std::vector<float> x(44100);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = float(0.5 * std::sin(2 * M_PI * 1000.0 * double(i) / 44100));
  const std::vector<float> y = resample(x, 44100, 16000);
  REQUIRE(y.size() == 16000);
  double worst = 0;
  for (std::size_t i = 200; i + 200 < y.size(); ++i)
    worst = std::max(worst, std::abs(y[i] - 0.5 * std::sin(2 * M_PI * 1000.0 * double(i) / 16000)));
  MESSAGE("1 kHz sine 44.1 -> 16 kHz: max deviation " << worst);
  CHECK(worst < 1e-5);  // measured 3.1e-7
  CHECK(resample(x, 16000, 16000) == x);
  CHECK(resampled_length(10, 16000, 48000) == 30);
  CHECK_THROWS_AS(resample(x, 0, 16000), value_error);
  CHECK_THROWS_AS(resample(x, 16000, std::nan("")), value_error);
}

TEST_CASE("missing, directory, empty, garbage and truncated files give clear errors") {
  TempDir tmp;
  auto fails_with = [](auto&& fn, const std::string& fragment, auto type_tag) {
    using E = decltype(type_tag);
    try {
      fn();
      FAIL("no exception; expected one containing '" << fragment << "'");
    } catch (const E& e) {
      INFO("message: " << e.what());
      CHECK(std::string(e.what()).find(fragment) != std::string::npos);
    }
  };
  const fs::path missing = tmp / "missing.wav";
  fails_with([&] { read_audio(missing); }, "no such file", io_error{""});
  fails_with([&] { probe_audio(missing); }, "missing.wav", io_error{""});
  fails_with([&] { read_audio(tmp.path); }, "is a directory", io_error{""});

  std::ofstream(tmp / "empty.wav").close();
  fails_with([&] { read_audio(tmp / "empty.wav"); }, "is empty (0 bytes)", format_error{""});

  {
    std::ofstream junk(tmp / "junk.wav", std::ios::binary);
    for (int i = 0; i < 3000; ++i) junk.put(char((i * 7919 + 13) & 0xff));
  }
  fails_with([&] { read_audio(tmp / "junk.wav"); }, "cannot be decoded", format_error{""});

  // WAV cut in its data chunk, right after its header, and inside its header.
  copy_prefix(fixtures / "speech_a.wav", tmp / "cut.wav", 20000);
  fails_with([&] { read_audio(tmp / "cut.wav"); }, "truncated", format_error{""});
  copy_prefix(fixtures / "speech_a.wav", tmp / "header_only.wav", 44);
  fails_with([&] { read_audio(tmp / "header_only.wav"); }, "truncated", format_error{""});
  copy_prefix(fixtures / "speech_a.wav", tmp / "half_header.wav", 30);
  fails_with([&] { read_audio(tmp / "half_header.wav"); }, "cannot be decoded", format_error{""});
  // FLAC and OGG cut in the middle.
  copy_prefix(fixtures / "speech_a.flac", tmp / "cut.flac", 20000);
  fails_with([&] { read_audio(tmp / "cut.flac"); }, "cut.flac", format_error{""});
  copy_prefix(fixtures / "speech_a.ogg", tmp / "cut.ogg", 8000);
  fails_with([&] { read_audio(tmp / "cut.ogg"); }, "truncated", format_error{""});
  // Every prefix of a WAV header fails cleanly too.
  for (std::size_t n = 1; n < 44; ++n) {
    copy_prefix(fixtures / "speech_a.wav", tmp / "prefix.wav", n);
    CHECK_THROWS_AS(read_audio(tmp / "prefix.wav"), format_error);
  }
  CHECK_THROWS_AS(read_audio(fixtures / "speech_a.wav", ReadOptions{-5}), value_error);
}

TEST_CASE("read_audio_memory decodes the bytes of a file as read_audio decodes the file, with the same checks") {
  auto bytes_of = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  };
  for (const char* name : {"speech_a.wav", "speech_a.flac", "speech_a.ogg", "speech_a_stereo44k_float.wav"}) {
    INFO(name);
    const Audio from_file = read_audio(fixtures / name);
    const Audio from_memory = read_audio_memory(bytes_of(fixtures / name), name);
    CHECK(from_memory.source.path == name);
    CHECK(from_memory.source.container == from_file.source.container);
    CHECK(from_memory.source.frames == from_file.source.frames);
    CHECK(from_memory.sample_rate == from_file.sample_rate);
    CHECK(from_memory.samples == from_file.samples);
  }
  const std::string wav = bytes_of(fixtures / "speech_a.wav");
  CHECK_THROWS_WITH_AS(read_audio_memory("", "clip"), "audio file 'clip' is empty (0 bytes)", format_error);
  CHECK_THROWS_AS(read_audio_memory(wav.substr(0, 20000), "clip"), format_error);  // cut in its data chunk
  CHECK_THROWS_AS(read_audio_memory(std::string(3000, 'x'), "clip"), format_error);
  CHECK_THROWS_AS(read_audio_memory(wav, "clip", ReadOptions{.max_frames = 1000}), format_error);
  CHECK_THROWS_AS(read_audio_memory(wav, "clip", ReadOptions{-5}), value_error);
}

TEST_CASE("a file too short for one feature frame: clear error when features are asked for") {
  TempDir tmp;
  write_sound(tmp / "short.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_16, 16000, 1, std::vector<float>(200, 0.1f));
  const Audio a = read_audio(tmp / "short.wav");
  CHECK(a.samples.size() == 200);
  CHECK_THROWS_WITH_AS(Mfcc<float>(MfccOptions::psf_paper()).compute(a.samples),
                       doctest::Contains("the input of 200 samples is shorter than one frame"), value_error);
}

}  // namespace test_audio_file
