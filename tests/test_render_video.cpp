// Videos made by freemo::render::render_video, checked with ffprobe and ffmpeg (Debian package ffmpeg, installed by
// install-deps.sh; missing programs fail these tests): the frame count and the duration match the motion, the sound
// is cut or padded to the motion's length, a decoded frame matches the Cairo frame it was made from, GIF output,
// atomic writing (no temporary file left, a failed run leaves no output) and clear errors.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/render/panels.hpp"
#include "freemo/render/process.hpp"
#include "freemo/render/video.hpp"
#include "test_support.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_render_video {

using namespace freemo;
using namespace freemo::render;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("freemo-render-video-" + io::detail::unique_suffix());
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string need(const char* program) {
  const std::string p = find_program(program);
  REQUIRE_MESSAGE(!p.empty(), program << " is not on PATH: install-deps.sh installs it (Debian package ffmpeg)");
  return p;
}

/// ffprobe's JSON for the streams and the format of `file`, frames counted by decoding.
nlohmann::json probe(const fs::path& file) {
  const auto [rc, out] = run_program({need("ffprobe"), "-v", "error", "-count_frames", "-show_entries",
                                      "stream=codec_type,codec_name,nb_read_frames,duration,width,height,sample_rate:"
                                      "format=duration",
                                      "-of", "json", file.string()});
  REQUIRE_MESSAGE(rc == 0, "ffprobe failed: " << out);
  return nlohmann::json::parse(out);
}

const nlohmann::json* stream(const nlohmann::json& j, const char* type) {
  for (const auto& s : j["streams"])
    if (s["codec_type"] == type) return &s;
  return nullptr;
}
double num(const nlohmann::json& v) { return std::stod(v.get<std::string>()); }

Layout fixture_layout(std::size_t frames = 0, int w = 240, int h = 270) {
  auto set = motion::load_motions<float>(test::source_dir() / "tests/fixtures/render/wave.npy");
  if (frames > 0)
    for (auto& m : set) {
      auto cut = motion::Motion<float>::zeros(m.skeleton, frames, m.fps);
      for (std::size_t f = 0; f < frames; ++f)
        for (std::size_t k = 0; k < m.points() * 2; ++k)
          cut.positions.data()[f * m.points() * 2 + k] = m.positions.data()[(f % m.frames()) * m.points() * 2 + k];
      m = cut;
    }
  LayoutOptions o;
  o.panel_width = w;
  o.panel_height = h;
  return Layout(select_panels(set, {0, 1}).panels, o);
}

/// Options without captions: Cairo's text goes through fontconfig, whose process-lifetime allocations the sanitizer
/// build would report (the CLI tests, which draw captions, suppress exactly those; see render.tests.cmake).
VideoOptions no_text() {
  VideoOptions o;
  o.frame.captions = false;
  return o;
}

const fs::path speech = test::source_dir() / "tests/fixtures/audio/speech_a.wav";  // 44225 samples at 16 kHz, 2.764 s

}  // namespace

TEST_CASE("MP4 with the speech: 69 frames, 2.76 s, the sound cut to the motion") {
  TempDir tmp;
  const Layout layout = fixture_layout();
  REQUIRE(layout.frames() == 69);
  VideoOptions o = no_text();
  o.audio = speech;
  std::size_t calls = 0;
  const VideoReport r = render_video(layout, tmp.path / "v.mp4", o, [&](std::size_t d, std::size_t t) {
    CHECK(t == 69);
    CHECK(d == ++calls);
  });
  CHECK(calls == 69);
  CHECK(r.frames == 69);
  CHECK(r.duration == doctest::Approx(2.76));
  CHECK(r.with_audio);
  // Atomic: only the finished file is in the folder.
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path)) files += e.path().filename() == "v.mp4" ? 1 : 100;
  CHECK(files == 1);

  const auto j = probe(tmp.path / "v.mp4");
  const auto* v = stream(j, "video");
  const auto* a = stream(j, "audio");
  REQUIRE(v);
  REQUIRE(a);
  CHECK((*v)["codec_name"] == "h264");
  CHECK((*v)["width"] == 480);
  CHECK((*v)["height"] == 270);
  CHECK((*v)["nb_read_frames"] == "69");
  CHECK(num((*v)["duration"]) == doctest::Approx(2.76).epsilon(1e-4));
  CHECK((*a)["codec_name"] == "aac");
  // The speech lasts 2.764 s and is cut to the video's 2.76 s (AAC frames are 1024 samples, 1/43 s at 44.1 kHz or
  // 0.064 s at 16 kHz: the stream may end up to one frame off).
  CHECK(std::abs(num((*a)["duration"]) - 2.76) <= 0.065);
  CHECK(std::abs(num(j["format"]["duration"]) - 2.76) <= 0.065);
}

TEST_CASE("the sound follows the motion's length: padded with silence when shorter, cut when longer") {
  TempDir tmp;
  VideoOptions o = no_text();
  o.audio = speech;
  for (std::size_t frames : {std::size_t(20), std::size_t(100)}) {  // 0.8 s and 4.0 s against 2.764 s of speech
    const Layout layout = fixture_layout(frames, 64, 64);
    const fs::path out = tmp.path / ("len" + std::to_string(frames) + ".mp4");
    render_video(layout, out, o);
    const auto j = probe(out);
    const double want = static_cast<double>(frames) / 25.0;
    CHECK((*stream(j, "video"))["nb_read_frames"] == std::to_string(frames));
    CHECK(num((*stream(j, "video"))["duration"]) == doctest::Approx(want).epsilon(1e-4));
    CHECK(std::abs(num((*stream(j, "audio"))["duration"]) - want) <= 0.065);
  }
}

TEST_CASE("pixel test on a decoded video frame: it is the Cairo frame, up to H.264's loss") {
  TempDir tmp;
  const Layout layout = fixture_layout();
  VideoOptions o = no_text();
  o.crf = 12;
  render_video(layout, tmp.path / "p.mp4", o);
  // Frame 40 back out of the file as raw RGB.
  const fs::path raw = tmp.path / "f40.rgb";
  const auto [rc, log] = run_program({need("ffmpeg"), "-v", "error", "-nostdin", "-i", (tmp.path / "p.mp4").string(),
                                      "-vf", "select=eq(n\\,40)", "-frames:v", "1", "-f", "rawvideo", "-pix_fmt",
                                      "rgb24", raw.string()});
  REQUIRE_MESSAGE(rc == 0, log);
  const std::string rgb = io::read_file(raw);
  REQUIRE(rgb.size() == 480u * 270u * 3u);
  FrameImage im;
  FrameRenderer(layout, o.frame).draw(40, im);
  // Mean absolute difference over all pixels and channels (measured ~0.5 levels at crf 12), and at every long
  // bone's midpoint the decoded pixel is dark like the bone, not white like the background.
  double sum = 0;
  for (int y = 0; y < 270; ++y)
    for (int x = 0; x < 480; ++x) {
      const auto* p = reinterpret_cast<const unsigned char*>(rgb.data()) + (static_cast<std::size_t>(y) * 480 + x) * 3;
      sum += std::abs(p[0] - im.red(x, y)) + std::abs(p[1] - im.green(x, y)) + std::abs(p[2] - im.blue(x, y));
    }
  const double mad = sum / (480.0 * 270.0 * 3.0);
  MESSAGE("mean absolute difference decoded vs drawn: " << mad << " levels");
  CHECK(mad < 3.0);
  int bones = 0;
  for (const auto& l : layout.strokes(40).lines) {
    if (l.part != Part::body || std::hypot(l.x1 - l.x0, l.y1 - l.y0) < 10) continue;
    const int x = static_cast<int>((l.x0 + l.x1) / 2), y = static_cast<int>((l.y0 + l.y1) / 2);
    const auto* p = reinterpret_cast<const unsigned char*>(rgb.data()) + (static_cast<std::size_t>(y) * 480 + x) * 3;
    CHECK_MESSAGE(p[0] + p[1] + p[2] < 500, "bone midpoint (" << x << ", " << y << ") is background in the video");
    ++bones;
  }
  CHECK(bones >= 16);
}

TEST_CASE("GIF: every frame, the motion's duration, no sound") {
  TempDir tmp;
  const Layout layout = fixture_layout(0, 120, 136);
  VideoOptions o = no_text();
  o.format = VideoFormat::gif;
  o.audio = speech;  // ignored: GIF holds no sound
  const VideoReport r = render_video(layout, tmp.path / "g.gif", o);
  CHECK_FALSE(r.with_audio);
  const auto j = probe(tmp.path / "g.gif");
  REQUIRE(stream(j, "video"));
  CHECK_FALSE(stream(j, "audio"));
  CHECK((*stream(j, "video"))["codec_name"] == "gif");
  CHECK((*stream(j, "video"))["nb_read_frames"] == "69");
  CHECK(num(j["format"]["duration"]) == doctest::Approx(2.76).epsilon(1e-3));  // 4 cs per frame
}

TEST_CASE("errors: missing ffmpeg, unreadable sound, ffmpeg failing; no output and no temporary file left") {
  TempDir tmp;
  const Layout layout = fixture_layout(5, 32, 32);
  VideoOptions o = no_text();
  o.ffmpeg = "freemo-no-such-ffmpeg";
  CHECK_THROWS_WITH_AS(render_video(layout, tmp.path / "x.mp4", o),
                       "'freemo-no-such-ffmpeg' was not found on PATH: video output needs ffmpeg (Debian package "
                       "ffmpeg)",
                       io_error);
  o = no_text();
  o.audio = tmp.path / "none.wav";
  CHECK_THROWS_WITH_AS(render_video(layout, tmp.path / "x.mp4", o), doctest::Contains("none.wav': no such file"),
                       io_error);
  o.audio = "/dev/zero";  // a device is not read (ffmpeg would read it for ever)
  CHECK_THROWS_WITH_AS(render_video(layout, tmp.path / "x.mp4", o),
                       doctest::Contains("'/dev/zero': it is not a regular file"), io_error);
  // A file that is not sound: ffmpeg fails, its message is in the error.
  const fs::path junk = tmp.path / "junk.wav";
  io::write_file_atomically(junk, "this is not a sound file");
  o.audio = junk;
  try {
    render_video(layout, tmp.path / "x.mp4", o);
    FAIL("no error");
  } catch (const io_error& e) {
    const std::string what = e.what();
    CHECK(what.find("ffmpeg failed writing") != std::string::npos);
    CHECK(what.find("junk.wav") != std::string::npos);
  }
  int left = 0;
  for (const auto& e : fs::directory_iterator(tmp.path)) left += e.path().filename() != "junk.wav";
  CHECK(left == 0);
  o = no_text();
  o.crf = 60;
  CHECK_THROWS_AS(render_video(layout, tmp.path / "x.mp4", o), value_error);
}

}  // namespace test_render_video
