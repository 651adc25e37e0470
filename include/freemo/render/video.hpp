// Video of a Layout: every frame drawn with Cairo (freemo/render/cairo_frame.hpp) and streamed as raw pixels
// through a pipe into ffmpeg (Debian package ffmpeg), which encodes it as H.264 MP4 (with the speech as AAC) or as
// an animated GIF (one shared palette: palettegen + paletteuse; no sound). No frame files touch the disk.
//
// Timing: the video has exactly layout.frames() frames at layout.fps(), so it lasts frames / fps seconds; the sound
// is cut or padded with silence to that length (ffmpeg `apad,atrim=end=D`), so motion frame k and the speech at
// k / fps play together. The output is written to a temporary name in the destination folder and renamed over the
// destination only when ffmpeg succeeded (an interrupted run leaves the old file, if any, untouched).
#pragma once

#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/render/cairo_frame.hpp"
#include "freemo/render/process.hpp"
#include "freemo/render/scene.hpp"

namespace freemo::render {

enum class VideoFormat { mp4, gif };

struct VideoOptions {
  VideoFormat format = VideoFormat::mp4;
  std::filesystem::path audio;  ///< speech to mux (any format ffmpeg reads); empty: silent video. Ignored for GIF.
  std::string ffmpeg = "ffmpeg";  ///< program name (searched on PATH) or path
  int crf = 20;                   ///< x264 quality (0-51, lower is better)
  std::string preset = "veryfast";
  FrameOptions frame;
};

/// What was written.
struct VideoReport {
  std::size_t frames = 0;
  double duration = 0;  ///< frames / fps, seconds
  int width = 0, height = 0;
  bool with_audio = false;
};

namespace detail {
inline std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}
}  // namespace detail

/// The ffmpeg command line that reads raw frames of `layout` from standard input and writes `out`.
inline std::vector<std::string> ffmpeg_arguments(const std::string& ffmpeg, const Layout& layout,
                                                 const VideoOptions& o, const std::filesystem::path& out) {
  const double duration = static_cast<double>(layout.frames()) / layout.fps();
  std::vector<std::string> a{ffmpeg, "-hide_banner", "-nostdin", "-loglevel", "error", "-y",
                             "-f", "rawvideo",
                             "-pix_fmt", std::endian::native == std::endian::little ? "bgra" : "argb",
                             "-video_size", std::to_string(layout.width()) + "x" + std::to_string(layout.height()),
                             "-framerate", detail::number(layout.fps()), "-i", "pipe:0"};
  if (o.format == VideoFormat::gif) {
    a.insert(a.end(), {"-filter_complex",
                       "[0:v]split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse=dither=none", "-loop", "0",
                       "-f", "gif", out.string()});
    return a;
  }
  const bool sound = !o.audio.empty();
  if (sound) a.insert(a.end(), {"-i", o.audio.string()});
  a.insert(a.end(), {"-map", "0:v:0", "-c:v", "libx264", "-preset", o.preset, "-crf", std::to_string(o.crf),
                     "-pix_fmt", "yuv420p"});
  if (sound)
    a.insert(a.end(), {"-map", "1:a:0", "-af", "apad,atrim=end=" + detail::number(duration), "-c:a", "aac", "-b:a",
                       "128k"});
  a.insert(a.end(), {"-movflags", "+faststart", "-f", "mp4", out.string()});
  return a;
}

/// Renders every frame of `layout` into the video file `out`. `progress(done, total)` is called after each frame.
/// Throws io_error when ffmpeg is missing or fails (with its last message), value_error for bad options.
inline VideoReport render_video(const Layout& layout, const std::filesystem::path& out, const VideoOptions& o = {},
                                const std::function<void(std::size_t, std::size_t)>& progress = {}) {
  if (o.crf < 0 || o.crf > 51) throw value_error("render: crf must be 0 to 51, not " + std::to_string(o.crf));
  const std::string ffmpeg = find_program(o.ffmpeg);
  if (ffmpeg.empty())
    throw io_error("'" + o.ffmpeg + "' was not found on PATH: video output needs ffmpeg (Debian package ffmpeg)");
  if (o.format == VideoFormat::mp4 && !o.audio.empty()) {
    std::error_code ec;
    const auto st = std::filesystem::status(o.audio, ec);
    if (!std::filesystem::exists(st))
      throw io_error("cannot read audio '" + o.audio.string() + "': no such file");
    if (!std::filesystem::is_regular_file(st))
      throw io_error("cannot read audio '" + o.audio.string() + "': it is not a regular file (a device, a FIFO or a "
                     "folder)");
  }
  if (!out.has_filename()) throw io_error("cannot write '" + out.string() + "': the path names no file");
  const std::filesystem::path dir = out.has_parent_path() ? out.parent_path() : std::filesystem::path(".");
  io::detail::remove_stale_temporaries(dir, out);
  const std::filesystem::path tmp = io::detail::temporary_path(dir, out, out.extension().string());
  const io::detail::RegisteredTemporary registered(tmp);  // removed on SIGINT / SIGTERM (remove_temporaries_on_signals)
  struct RemoveTmp {
    const std::filesystem::path& p;
    bool keep = false;
    ~RemoveTmp() {
      std::error_code ec;
      if (!keep) std::filesystem::remove(p, ec);
    }
  } guard{tmp};

  ChildProcess child(ffmpeg_arguments(ffmpeg, layout, o, tmp));
  const FrameRenderer renderer(layout, o.frame);
  FrameImage image;
  bool open = true;
  for (std::size_t f = 0; f < layout.frames() && open; ++f) {
    renderer.draw(f, image);
    open = child.write(image.pixels.data(), image.pixels.size() * sizeof(std::uint32_t));
    if (progress) progress(f + 1, layout.frames());
  }
  const int rc = child.finish();
  if (rc != 0 || !open) {
    const std::string why = child.last_line();
    throw io_error("ffmpeg failed writing '" + out.string() + "' (exit status " + std::to_string(rc) +
                   (why.empty() ? std::string(")") : "): " + why));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, out, ec);
  if (ec) throw io_error("cannot write '" + out.string() + "': renaming the finished video failed: " + ec.message());
  guard.keep = true;
  VideoReport r;
  r.frames = layout.frames();
  r.duration = static_cast<double>(layout.frames()) / layout.fps();
  r.width = layout.width();
  r.height = layout.height();
  r.with_audio = o.format == VideoFormat::mp4 && !o.audio.empty();
  return r;
}

}  // namespace freemo::render
