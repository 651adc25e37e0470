// `freemo render MOTION -o OUT.mp4|OUT.gif|OUT.html [--audio IN.wav] [--compare OTHER] [--samples 0,1,2] [--fps 25]`:
// draws skeleton motion as a video with the speech muxed in (ffmpeg), an animated GIF, or one self-contained web
// page that plays offline (docs/rendering.md).
//
// Video output needs Cairo: the program is built with FREEMO_RENDER_WITH_CAIRO and linked to Cairo::cairo (see
// examples/cli/render.tests.cmake); without it, .html still works and .mp4/.gif give a one-line error.
#pragma once

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <unistd.h>

#include "cli/command.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/progress.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/render/html_page.hpp"
#include "freemo/render/panels.hpp"
#include "freemo/render/scene.hpp"
#ifdef FREEMO_RENDER_WITH_CAIRO
#include "freemo/render/video.hpp"
#endif

namespace freemo::cli {

struct RenderSettings {
  std::string input, output, audio, compare, samples, skeleton = "freemo54", size = "480x540";
  double fps = 25.0;
  bool progress = false;
};

namespace render_detail {
inline void parse_size(const std::string& s, render::LayoutOptions& lo) {
  const auto x = s.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("no x");
    std::size_t used = 0;
    lo.panel_width = std::stoi(s.substr(0, x), &used);
    if (used != x) throw std::invalid_argument("w");
    lo.panel_height = std::stoi(s.substr(x + 1), &used);
    if (used != s.size() - x - 1) throw std::invalid_argument("h");
  } catch (const std::logic_error&) {
    throw value_error("--size '" + s + "': expected WIDTHxHEIGHT in pixels, e.g. 480x540");
  }
}

/// The output's extension, once this build can write it: .html always, .mp4 and .gif with Cairo and ffmpeg.
inline std::string checked_output(const RenderSettings& s) {
  const std::string ext = motion::detail::lower_extension(std::filesystem::path(s.output));
  if (ext != ".mp4" && ext != ".gif" && ext != ".html")
    throw value_error("'" + s.output + "': unknown output format '" + ext + "' (use .mp4, .gif or .html)");
#ifndef FREEMO_RENDER_WITH_CAIRO
  if (ext != ".html")
    throw value_error("this freemo was built without Cairo: it can write .html but not " + ext +
                      " (build bin/freemo with Cairo, see docs/rendering.md)");
#else
  if (ext != ".html" && render::find_program("ffmpeg").empty())
    throw io_error("ffmpeg was not found on PATH: " + ext + " output needs it (Debian package ffmpeg)");
#endif
  return ext;
}

/// value_error naming `path` when one of its motions has no frames (nothing to draw).
inline void require_frames(const std::string& path, const motion::MotionSet<float>& set) {
  for (std::size_t k = 0; k < set.size(); ++k)
    if (set[k].frames() == 0)
      throw value_error("render: '" + path + "' holds no frames" +
                        (set.size() > 1 ? " in motion " + std::to_string(k) : std::string()) + ": nothing to draw");
}

/// The chosen samples of the motion (by default: a page all of them, a video the first up to 4), each beside the
/// matching motion of --compare.
inline render::Selection selected_panels(const RenderSettings& s, bool video) {
  motion::LoadOptions load;
  load.skeleton = s.skeleton;
  load.fps = s.fps;
  const auto motions = motion::load_motions<float>(s.input, load);
  motion::MotionSet<float> compare;
  if (!s.compare.empty()) compare = motion::load_motions<float>(s.compare, load);
  require_frames(s.input, motions);
  require_frames(s.compare, compare);
  std::vector<std::size_t> picked;
  if (s.samples.empty() && video)
    picked = render::parse_sample_list(std::string(), std::min<std::size_t>(motions.size(), 4));
  else
    picked = render::parse_sample_list(s.samples, motions.size());
  const std::string compare_name = s.compare.empty() ? "" : std::filesystem::path(s.compare).stem().string();
  return render::select_panels(motions, picked, compare, "sample", compare_name);
}

/// Writes the web page; returns what the summary line says of it.
inline std::string write_page(const RenderSettings& s, const render::Layout& layout,
                              const std::vector<render::PageView>& views) {
  render::PageOptions po;
  po.title = std::filesystem::path(s.input).filename().string();
  po.audio = s.audio;
  po.views = views;
  const std::size_t bytes = render::write_html_page(layout, s.output, po);
  return "(web page, " + std::to_string((bytes + 1023) / 1024) + " KiB): " + std::to_string(views.size()) + " view" +
         (views.size() == 1 ? "" : "s");
}

#ifdef FREEMO_RENDER_WITH_CAIRO
/// Writes the MP4 (with the speech) or the GIF; returns what the summary line says of it.
inline std::string write_video(const RenderSettings& s, const render::Layout& layout, const std::string& ext) {
  render::VideoOptions vo;
  vo.format = ext == ".gif" ? render::VideoFormat::gif : render::VideoFormat::mp4;
  vo.audio = s.audio;
  if (vo.format == render::VideoFormat::gif && !s.audio.empty())
    std::cerr << "freemo: note: a GIF holds no sound; --audio is not used\n";
  // On a terminal, or everywhere with --progress (CTest output stays clean without it).
  ProgressBar bar("rendering", layout.frames(), "frames/s", s.progress || isatty(2) == 1);
  const auto r = render::render_video(layout, s.output, vo, [&](std::size_t d, std::size_t) { bar.update(d); });
  return std::string("(") + (ext == ".gif" ? "GIF" : "MP4") + ", " + std::to_string(r.width) + "x" +
         std::to_string(r.height) + (r.with_audio ? ", with sound" : ", no sound") + ")";
}
#endif

inline int run_render(const RenderSettings& s) {
  const std::string ext = checked_output(s);
  const bool video = ext != ".html";
  render::LayoutOptions lo;
  parse_size(s.size, lo);
  lo.validate();
  // The speech goes through the kit's own reader first, for the page as for the video: a file it refuses (missing,
  // a device, undecodable, a NaN sample) is refused with its reason, never embedded as is or handed to ffmpeg.
  if (!s.audio.empty()) {
    audio::ReadOptions keep_rate;
    keep_rate.sample_rate = 0;
    (void)audio::read_audio(s.audio, keep_rate);
  }
  render::Selection sel = selected_panels(s, video);
  const render::Layout layout(std::move(sel.panels), lo);
#ifdef FREEMO_RENDER_WITH_CAIRO
  const std::string what = video ? write_video(s, layout, ext) : write_page(s, layout, sel.views);
#else
  const std::string what = write_page(s, layout, sel.views);  // checked_output refuses video without Cairo
#endif
  char dur[32];
  std::snprintf(dur, sizeof dur, "%.2f", static_cast<double>(layout.frames()) / layout.fps());
  std::cout << "wrote " << s.output << " " << what << ": " << layout.panels().size() << " panel"
            << (layout.panels().size() == 1 ? "" : "s") << ", " << layout.frames() << " frames at " << layout.fps()
            << " fps (" << dur << " s)\n";
  return 0;
}

}  // namespace render_detail

inline Command add_render(CLI::App& app) {
  auto s = std::make_shared<RenderSettings>();
  CLI::App* cmd = app.add_subcommand("render", "Draw motion as a video with sound (.mp4), a GIF, or an offline web page (.html)");
  cmd->add_option("motion", s->input, "Motion file: .npy (samples, frames, 108) or (frames, 108), official .json, ...")
      ->required();
  cmd->add_option("-o,--output", s->output, "Output: OUT.mp4, OUT.gif or OUT.html")->required();
  cmd->add_option("--audio", s->audio, "Speech to play along (muxed into .mp4, embedded in .html)");
  cmd->add_option("--compare", s->compare, "A second motion file drawn beside each sample (e.g. the ground truth)");
  cmd->add_option("--samples", s->samples,
                  "Samples to draw, e.g. 0,1,2 or 0-3 (default: .html all, video the first up to 4)");
  cmd->add_option("--fps", s->fps, "Frame rate of motion files that store none (FreeMo's 25)")
      ->check(frame_rate());
  cmd->add_option("--skeleton", s->skeleton, "Layout of .npy/.json input: freemo54 (default) or body25_hands");
  cmd->add_option("--size", s->size, "Size of one panel in pixels, WIDTHxHEIGHT, even numbers (default 480x540)");
  cmd->add_flag("--progress", s->progress, "Show the progress bar even when standard error is not a terminal");
  return {cmd, [s] { return render_detail::run_render(*s); }};
}

}  // namespace freemo::cli
