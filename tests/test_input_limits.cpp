// Bounded inputs: read_file reads regular files only and at most its limit (devices and FIFOs are refused at once,
// FREEMO_MAX_INPUT_MB overrides the limit), audio files likewise and at most ReadOptions::max_frames, frame rates lie
// in [min_motion_fps, max_motion_fps] (a BVH "Frame Time: 1e300" is refused), resampling is bounded; an atomic
// write through a symbolic link replaces the link's target and keeps the link, SIGTERM during a write removes its
// temporary file, and a write removes the stale temporaries a killed writer of the same file left.
#include <doctest/doctest.h>

#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <sndfile.h>

#include "freemo/audio/audio_file.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/bvh.hpp"
#include "freemo/motion/motion.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/resample.hpp"
#include "freemo/motion/skeleton.hpp"
#include "freemo/text/textgrid.hpp"
#include "test_support.hpp"

namespace test_input_limits {

using namespace freemo;
namespace fs = std::filesystem;

namespace {
fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("freemo_input_limits_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

/// Sets an environment variable for one scope.
struct ScopedEnv {
  std::string name;
  ScopedEnv(std::string n, const char* value) : name(std::move(n)) { ::setenv(name.c_str(), value, 1); }
  ~ScopedEnv() { ::unsetenv(name.c_str()); }
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

TEST_CASE("read_file: a device or a FIFO is refused at once, not read") {
  REQUIRE(fs::exists("/dev/zero"));
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_THROWS_WITH_AS(io::read_file("/dev/zero"), doctest::Contains("it is not a regular file"), io_error);
  CHECK_THROWS_WITH_AS(text::read_textgrid("/dev/zero"), doctest::Contains("'/dev/zero': it is not a regular file"),
                       io_error);
  const fs::path fifo = scratch("pipe");
  fs::remove(fifo);
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);  // no writer: a blocking open would wait for ever
  CHECK_THROWS_WITH_AS(io::read_file(fifo), doctest::Contains("not a regular file"), io_error);
  fs::remove(fifo);
  CHECK(seconds_since(t0) < 5.0);
}

TEST_CASE("read_file: at most its limit, which FREEMO_MAX_INPUT_MB replaces") {
  const fs::path f = scratch("big.txt");
  { std::ofstream(f) << std::string(3000, 'x'); }
  CHECK(io::read_file(f, 3000).size() == 3000);
  CHECK_THROWS_WITH_AS(io::read_file(f, 2999),
                       doctest::Contains("holds 3000 bytes, over the limit of 2999 bytes for this input"), io_error);
  {
    const ScopedEnv env("FREEMO_MAX_INPUT_MB", "1");
    CHECK(io::read_file(f, 10).size() == 3000);  // 1 MiB replaces the limit of 10 bytes
  }
  {
    const ScopedEnv env("FREEMO_MAX_INPUT_MB", "-5");
    CHECK_THROWS_WITH_AS(io::read_file(f), doctest::Contains("FREEMO_MAX_INPUT_MB must be a positive whole number"),
                         value_error);
  }
  {
    const ScopedEnv env("FREEMO_MAX_INPUT_MB", "lots");
    CHECK_THROWS_AS(io::read_file(f), value_error);
  }
  // The formats' own limits are what the readers pass.
  CHECK(text::textgrid_max_bytes == std::size_t{16} << 20);
  CHECK(motion::bvh_max_bytes == std::size_t{256} << 20);
  fs::remove(f);
}

TEST_CASE("read_audio: a device is refused, and a file longer than max_frames is refused before it is decoded") {
  CHECK_THROWS_WITH_AS(audio::read_audio("/dev/zero"), doctest::Contains("it is not a regular file"), io_error);
  const fs::path speech = test::source_dir() / "tests/fixtures/audio/speech_a.wav";
  audio::ReadOptions o;
  o.sample_rate = 0;
  const audio::Audio all = audio::read_audio(speech, o);
  REQUIRE(all.samples.size() > 1000);
  o.max_frames = 1000;
  CHECK_THROWS_WITH_AS(audio::read_audio(speech, o), doctest::Contains("over the limit of 1000"), format_error);
  o.max_frames = all.samples.size();
  CHECK(audio::read_audio(speech, o).samples.size() == all.samples.size());
}

TEST_CASE("read_audio: a header's absurd sample rate that leaves no sample at the target rate is refused") {
  // 16,000 frames declared at 2^31 - 1 Hz: 7.5 microseconds of sound, nothing at 16 kHz.
  const std::uint32_t rate = 2147483647u, bytes = 32000;
  std::string wav = "RIFF";
  auto u32 = [&](std::uint32_t v) { for (int i = 0; i < 4; ++i) wav += static_cast<char>((v >> (8 * i)) & 0xff); };
  auto u16 = [&](std::uint16_t v) { wav += static_cast<char>(v & 0xff); wav += static_cast<char>(v >> 8); };
  u32(36 + bytes);
  wav += "WAVEfmt ";
  u32(16);
  u16(1);  // PCM
  u16(1);  // mono
  u32(rate);
  u32(rate * 2u);  // bytes per second (wraps, as a damaged header's may)
  u16(2);
  u16(16);
  wav += "data";
  u32(bytes);
  wav += std::string(bytes, '\x01');
  const fs::path path = scratch("absurd_rate.wav");
  { std::ofstream(path, std::ios::binary) << wav; }
  CHECK_THROWS_WITH_AS(audio::read_audio(path), doctest::Contains("not one sample at 16000"), format_error);
  CHECK_THROWS_WITH_AS(audio::read_audio_memory(wav, "absurd_rate.wav"), doctest::Contains("2147483647 Hz"),
                       format_error);
  audio::ReadOptions keep;
  keep.sample_rate = 0;  // at the file's own rate it is what the file holds
  CHECK(audio::read_audio(path, keep).samples.size() == 16000);
  fs::remove(path);
}

TEST_CASE("non-finite values are refused, naming where: a float WAV holding NaN, BVH values that overflow") {
  const fs::path wav = scratch("nan.wav");
  {
    SF_INFO info{};
    info.samplerate = 16000;
    info.channels = 1;
    info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    SNDFILE* f = sf_open(wav.c_str(), SFM_WRITE, &info);
    REQUIRE(f != nullptr);
    std::vector<float> x(4000, 0.1f);
    x[2500] = std::numeric_limits<float>::quiet_NaN();
    REQUIRE(sf_writef_float(f, x.data(), static_cast<sf_count_t>(x.size())) == static_cast<sf_count_t>(x.size()));
    sf_close(f);
  }
  audio::ReadOptions o;
  o.sample_rate = 0;
  CHECK_THROWS_WITH_AS(audio::read_audio(wav, o), doctest::Contains("holds a non-finite sample (nan) at frame 2500"),
                       format_error);
  fs::remove(wav);

  const std::string bvh =
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n  End Site\n  {\n"
      "    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.04\n0 0 0\n0 1e308 0\n";
  const motion::Bvh parsed = motion::parse_bvh(bvh);  // each value is a finite double ...
  CHECK(motion::bvh_positions<double>(parsed).frames() == 2);
  // ... but not a finite float position
  CHECK_THROWS_WITH_AS(motion::bvh_positions<float>(parsed),
                       doctest::Contains("BVH frame 1, joint 'Hips': its position is not finite in float"),
                       format_error);
}

TEST_CASE("a present point with a non-finite position is refused; a missing one may hold NaN") {
  motion::Motion<float> m = motion::Motion<float>::zeros(motion::freemo54(), 3, 25.0);
  m.at(1, 4, 0) = std::numeric_limits<float>::quiet_NaN();
  m.conf(1, 4) = 0.0f;  // missing: its position means nothing
  m.validate();
  m.conf(1, 4) = 0.5f;
  const std::string expected =
      "frame 1, point '" + m.skeleton.joints[4] + "' has a non-finite position (nan) but confidence 0.5";
  CHECK_THROWS_WITH_AS(m.validate(), doctest::Contains(expected.c_str()), value_error);
  m.at(1, 4, 0) = std::numeric_limits<float>::infinity();
  CHECK_THROWS_AS(motion::save_motions(scratch("inf.json"), motion::MotionSet<float>{m}), value_error);
  CHECK_FALSE(fs::exists(scratch("inf.json")));
}

TEST_CASE("BVH and skeleton checks take linear time: 100,000 flat joints, a chain of 100,000") {
  // A flat hierarchy of 100,000 joints, each with an End Site (200,001 nodes, 6.6 MB): the name checks compared
  // every pair (1.2 s for 20,000 joints at -O1, so about 30 s for these); now each name is looked up once. The
  // bound is generous, for sanitizer builds.
  std::string text = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n";
  for (int i = 0; i < 100000; ++i)
    text += "JOINT j" + std::to_string(i) + "\n{\nOFFSET 1 0 0\nCHANNELS 0\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n";
  text += "}\nMOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n";
  const auto t0 = std::chrono::steady_clock::now();
  const motion::Bvh b = motion::parse_bvh(text);
  CHECK(b.nodes.size() == 200001);
  CHECK(b.nodes.back().name == "j99999_end");
  const motion::Motion<float> flat = motion::bvh_positions<float>(b);
  CHECK(flat.points() == 200001);  // the End Sites are points too (BvhOptions::end_sites)
  // A chain: every joint the parent of the next (the cycle check walked to the root from each joint).
  motion::Skeleton chain;
  chain.name = "chain";
  chain.dims = 3;
  for (int i = 0; i < 100000; ++i) {
    chain.joints.push_back("c" + std::to_string(i));
    chain.parents.push_back(i - 1);
  }
  chain.validate();
  chain.parents[0] = 99999;  // now a cycle
  CHECK_THROWS_WITH_AS(chain.validate(), doctest::Contains("form a cycle"), value_error);
  chain.parents[0] = -1;
  chain.joints[99999] = "c5";
  CHECK_THROWS_WITH_AS(chain.validate(), doctest::Contains("joint name 'c5' is used twice"), value_error);
  CHECK(seconds_since(t0) < 15.0);  // measured 1 s unoptimised; the pairwise checks: about 30 s at -O1
}

TEST_CASE("frame rates outside [0.01, 1000] fps are refused, in a motion, a BVH and a resampling") {
  motion::Motion<float> m = motion::Motion<float>::zeros(motion::freemo54(), 10, 25.0);
  m.validate();
  m.fps = 1e-300;
  CHECK_THROWS_WITH_AS(m.validate(), doctest::Contains("outside [0.01, 1000] frames per second"), value_error);
  m.fps = 1e9;
  CHECK_THROWS_AS(m.validate(), value_error);
  m.fps = 25.0;
  CHECK_THROWS_WITH_AS(motion::resample(m, 1e6), doctest::Contains("the target: the frame rate"), value_error);
  CHECK(motion::resample(m, 50.0).frames() == 19);
  // 4096 frames at 0.01 fps are 4e8 frames at 1000 fps, 6.6e10 values: refused before anything is allocated.
  const motion::Motion<float> slow = motion::Motion<float>::zeros(motion::freemo54(), std::size_t{1} << 12, 0.01);
  CHECK_THROWS_WITH_AS(motion::resample(slow, 1000.0), doctest::Contains("over the limit of 2^28 values"),
                       value_error);

  const std::string head =
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n  End Site\n  {\n"
      "    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 1\nFrame Time: ";
  CHECK(motion::parse_bvh(head + "0.04\n0 0 0\n").frame_time == doctest::Approx(0.04));
  CHECK_THROWS_WITH_AS(motion::parse_bvh(head + "1e300\n0 0 0\n"), doctest::Contains("is outside [0.001, 100] s"),
                       format_error);
  CHECK_THROWS_AS(motion::parse_bvh(head + "1e-9\n0 0 0\n"), format_error);
}

TEST_CASE("an atomic write through a symbolic link replaces the target and keeps the link") {
  const fs::path target = scratch("target.txt"), link = scratch("link.txt");
  fs::remove(link);
  io::write_file_atomically(target, "old");
  fs::create_symlink(target.filename(), link);  // relative, as `ln -s target.txt link.txt` makes it
  io::write_file_atomically(link, "new");
  CHECK(fs::is_symlink(fs::symlink_status(link)));
  CHECK(io::read_file(target) == "new");
  CHECK(io::read_file(link) == "new");
  // A loop of links is refused, and nothing is written.
  const fs::path a = scratch("loop_a"), b = scratch("loop_b");
  fs::remove(a);
  fs::remove(b);
  fs::create_symlink(b, a);
  fs::create_symlink(a, b);
  CHECK_THROWS_WITH_AS(io::write_file_atomically(a, "x"), doctest::Contains("too many levels of symbolic links"),
                       io_error);
  for (const auto& e : fs::directory_iterator(target.parent_path()))
    CHECK(e.path().filename().string().find(".tmp-") == std::string::npos);
  fs::remove_all(target.parent_path());
}

TEST_CASE("SIGTERM during a write removes its temporary file, and the process ends by the signal") {
  const fs::path tmp = scratch(".out.bin.tmp-1-0123456789abcdef");
  { std::ofstream(tmp) << "half of a file"; }
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {  // the writer: handlers as bin/freemo installs them, a registered temporary, then the signal
    io::remove_temporaries_on_signals();
    io::detail::register_temporary(tmp);
    ::raise(SIGTERM);
    ::_exit(0);  // not reached: the default action ends the process
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  CHECK(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGTERM);
  CHECK_FALSE(fs::exists(tmp));
}

TEST_CASE("a write removes the temporaries a killed writer of the same file left, and only those") {
  const pid_t gone = ::fork();  // a process that has ended: its pid names no process any more
  REQUIRE(gone >= 0);
  if (gone == 0) ::_exit(0);
  int status = 0;
  REQUIRE(::waitpid(gone, &status, 0) == gone);
  const std::string dead = std::to_string(gone);
  const fs::path stale = scratch(".stale.txt.tmp-" + dead + "-0123456789abcdef");
  const fs::path recent = scratch(".stale.txt.tmp-" + dead + "-fedcba9876543210");  // under a minute old: kept
  const fs::path ours = scratch(".stale.txt.tmp-" + std::to_string(::getpid()) + "-0000000000000000");
  const fs::path other = scratch(".other.txt.tmp-" + dead + "-0123456789abcdef");  // another target's
  for (const auto& f : {stale, recent, ours, other}) std::ofstream(f) << "left";
  const auto old = fs::file_time_type::clock::now() - std::chrono::minutes(5);
  for (const auto& f : {stale, ours, other}) fs::last_write_time(f, old);
  io::write_file_atomically(scratch("stale.txt"), "new");
  CHECK_FALSE(fs::exists(stale));
  CHECK(fs::exists(recent));
  CHECK(fs::exists(ours));
  CHECK(fs::exists(other));
  CHECK(io::read_file(scratch("stale.txt")) == "new");
  fs::remove_all(stale.parent_path());
}

}  // namespace test_input_limits
