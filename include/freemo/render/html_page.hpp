// One self-contained web page that plays a Layout offline: a canvas, the speech (embedded as a data: URI), play,
// pause, a scrub bar, and a selector of views (each view: a set of panels shown side by side, e.g. one generated
// sample and its ground truth). No network access and no external file: everything is in the one .html file.
//
// The motion is stored in canvas pixels already mapped by the Layout (the same fit-to-frame mapping as the video),
// as little-endian int16 of 1/8 pixel, base64-encoded ( -32768 marks a missing point), so the page's drawing is the
// video's: same bones, parts, colours, head circle. Timing: frame = floor(t * fps); while the audio plays and its
// clock advances the page follows audio.currentTime, otherwise the wall clock (performance.now()).
// For programs that drive the page (tests, scripts), `window.freemoViewer` has play(), pause(), seek(seconds),
// setView(i) and state() = {frame, time, playing, view, views, frames, fps, drawn}.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/render/scene.hpp"

namespace freemo::render {

/// A view of the page: a caption and the panels (indices into the layout's panels) shown side by side.
struct PageView {
  std::string label;
  std::vector<int> panels;
};

struct PageOptions {
  std::string title = "freemo motion";
  std::filesystem::path audio;  ///< speech to embed (.wav, .flac, .ogg, .mp3); empty: a silent page
  std::vector<PageView> views;  ///< empty: one view with every panel
  Palette palette;
};

/// Standard base64 (RFC 4648, with padding).
inline std::string base64(std::string_view bytes) {
  static constexpr char table[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const std::uint32_t v = (static_cast<unsigned char>(bytes[i]) << 16) |
                            (static_cast<unsigned char>(bytes[i + 1]) << 8) | static_cast<unsigned char>(bytes[i + 2]);
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += table[(v >> 6) & 63];
    out += table[v & 63];
  }
  if (i < bytes.size()) {
    std::uint32_t v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += table[(v >> 18) & 63];
    out += table[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

namespace detail {
inline std::string audio_mime(const std::filesystem::path& p) {
  const std::string e = motion::detail::lower_extension(p);
  if (e == ".wav") return "audio/wav";
  if (e == ".flac") return "audio/flac";
  if (e == ".ogg" || e == ".oga") return "audio/ogg";
  if (e == ".mp3") return "audio/mpeg";
  if (e == ".m4a" || e == ".aac") return "audio/mp4";
  throw value_error("audio '" + p.string() + "': a web page can embed .wav, .flac, .ogg, .mp3 or .m4a, not '" + e +
                    "'");
}
inline std::string rgb_css(const double (&c)[3]) {
  auto b = [](double v) { return std::to_string(static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255))); };
  return "rgb(" + b(c[0]) + "," + b(c[1]) + "," + b(c[2]) + ")";
}
/// JSON text safe inside a <script> element.
inline std::string script_safe(std::string s) {
  for (std::size_t k = 0; (k = s.find("</", k)) != std::string::npos; k += 3) s.replace(k, 2, "<\\/");
  return s;
}
inline std::string html_escape(std::string_view s) {
  std::string o;
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

inline constexpr std::string_view page_script = R"JS(
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("freemo-data").textContent);
  const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
  const audio = document.getElementById("speech");
  const playBtn = document.getElementById("play"), scrub = document.getElementById("scrub");
  const clock = document.getElementById("clock"), select = document.getElementById("sample");
  const P = D.points, F = D.frames, W = D.panelWidth, H = D.panelHeight, duration = F / D.fps;
  const tracks = D.panels.map(function (p) {
    const bin = atob(p.data), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    return new Int16Array(bytes.buffer);  // little-endian int16 (all machines browsers run on)
  });
  let view = 0, t = 0, playing = false, wallBase = 0, tBase = 0, lastAudio = -1, drawn = 0, shown = -1;

  D.views.forEach(function (v, i) {
    const o = document.createElement("option");
    o.value = String(i); o.textContent = v.label; select.appendChild(o);
  });
  select.disabled = D.views.length < 2;
  scrub.max = String(Math.max(0, F - 1));

  function frameAt(time) { return Math.min(F - 1, Math.max(0, Math.floor(time * D.fps + 1e-9))); }
  function fmt(s) { const m = Math.floor(s / 60); return m + ":" + (s - 60 * m).toFixed(2).padStart(5, "0"); }

  function draw(f) {
    const ids = D.views[view].panels, n = ids.length;
    if (canvas.width !== n * W) canvas.width = n * W;
    if (canvas.height !== H) canvas.height = H;
    ctx.fillStyle = D.palette.background; ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.lineCap = "round"; ctx.lineJoin = "round";
    ids.forEach(function (id, k) {
      const a = tracks[id], base = f * P * 2, ox = k * W;
      const present = function (j) { return a[base + 2 * j] !== -32768; };
      const X = function (j) { return ox + a[base + 2 * j] / 8; }, Y = function (j) { return a[base + 2 * j + 1] / 8; };
      if (D.head && present(D.head[0]) && present(D.head[1])) {
        const r = D.head[2] * Math.hypot(X(D.head[0]) - X(D.head[1]), Y(D.head[0]) - Y(D.head[1]));
        if (r > 0) {
          ctx.beginPath(); ctx.arc(X(D.head[0]), Y(D.head[0]), r, 0, 2 * Math.PI);
          ctx.fillStyle = D.palette.headFill; ctx.fill();
          ctx.strokeStyle = D.palette.head; ctx.lineWidth = D.lineWidth * 0.75; ctx.stroke();
        }
      }
      D.bones.forEach(function (b) {
        if (!present(b[0]) || !present(b[1])) return;
        ctx.beginPath(); ctx.moveTo(X(b[0]), Y(b[0])); ctx.lineTo(X(b[1]), Y(b[1]));
        ctx.strokeStyle = D.palette.parts[b[2]]; ctx.lineWidth = b[2] === 0 ? D.lineWidth : D.lineWidth * 2 / 3;
        ctx.stroke();
      });
      if (k > 0) { ctx.fillStyle = "rgb(217,217,217)"; ctx.fillRect(ox, 0, 1, H); }
      ctx.fillStyle = D.palette.text; ctx.font = Math.max(10, H / 36) + "px sans-serif";
      ctx.fillText(D.panels[id].label, ox + 8, 8 + H / 36);
    });
    if (F > 1) {
      ctx.fillStyle = "rgb(204,204,204)"; ctx.fillRect(0, H - 3, canvas.width, 3);
      ctx.fillStyle = D.palette.parts[0]; ctx.fillRect(0, H - 3, canvas.width * f / (F - 1), 3);
    }
    shown = f; drawn += 1;
    scrub.value = String(f);
    clock.textContent = fmt(Math.min(t, duration)) + " / " + fmt(duration) + "  frame " + (f + 1) + "/" + F;
  }

  function now() { return performance.now() / 1000; }
  function tick() {
    if (!playing) return;
    if (audio && !audio.paused && audio.currentTime !== lastAudio && audio.currentTime > 0) {
      lastAudio = audio.currentTime; t = audio.currentTime; wallBase = now(); tBase = t;  // follow the sound
    } else {
      t = tBase + (now() - wallBase);
    }
    if (t >= duration) { t = duration; pause(); draw(F - 1); return; }
    const f = frameAt(t);
    if (f !== shown) draw(f);
    requestAnimationFrame(tick);
  }
  function play() {
    if (playing) return;
    if (t >= duration) t = 0;
    playing = true; playBtn.textContent = "Pause"; wallBase = now(); tBase = t; lastAudio = -1;
    if (audio) {
      try { audio.currentTime = t; } catch (e) { /* not seekable yet: starts from 0 */ }
      const p = audio.play();
      if (p && p.catch) p.catch(function () { /* sound refused (autoplay policy): the wall clock plays on */ });
    }
    requestAnimationFrame(tick);
  }
  function pause() {
    if (!playing) return;
    playing = false; playBtn.textContent = "Play";
    if (audio) audio.pause();
  }
  function seek(seconds) {
    t = Math.min(duration, Math.max(0, seconds)); tBase = t; wallBase = now();
    if (audio) { try { audio.currentTime = t; } catch (e) { /* ignored */ } lastAudio = -1; }
    draw(frameAt(t));
  }
  function setView(i) { view = Math.min(D.views.length - 1, Math.max(0, i | 0)); select.value = String(view); draw(frameAt(t)); }

  playBtn.addEventListener("click", function () { if (playing) pause(); else play(); });
  scrub.addEventListener("input", function () { seek((Number(scrub.value) + 0.5) / D.fps); });
  select.addEventListener("change", function () { setView(Number(select.value)); });
  document.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target.tagName !== "SELECT") { e.preventDefault(); playBtn.click(); }
  });

  window.freemoViewer = {
    play: play, pause: pause, seek: seek, setView: setView,
    state: function () {
      return { frame: shown, time: t, playing: playing, view: view, views: D.views.length, frames: F, fps: D.fps,
               drawn: drawn, audio: !!audio };
    }
  };
  draw(0);
})();
)JS";
}  // namespace detail

/// The page's HTML text.
inline std::string html_page(const Layout& layout, const PageOptions& o = {}) {
  using nlohmann::json;
  const std::size_t F = layout.frames(), P = layout.panels()[0].motion.points();
  json d;
  d["fps"] = layout.fps();
  d["frames"] = F;
  d["points"] = P;
  d["panelWidth"] = layout.options().panel_width;
  d["panelHeight"] = layout.options().panel_height;
  d["lineWidth"] = layout.options().line_width;
  json bones = json::array();
  for (std::size_t b = 0; b < layout.bones().size(); ++b)
    bones.push_back({layout.bones()[b].first, layout.bones()[b].second, static_cast<int>(layout.parts()[b])});
  d["bones"] = bones;
  d["head"] = layout.nose() >= 0 ? json{layout.nose(), layout.neck(), layout.options().head_radius} : json(nullptr);
  const Palette& pal = o.palette;
  d["palette"] = {{"background", detail::rgb_css(pal.background)},
                  {"parts", {detail::rgb_css(pal.part[0]), detail::rgb_css(pal.part[1]), detail::rgb_css(pal.part[2])}},
                  {"head", detail::rgb_css(pal.head)},
                  {"headFill", "rgba(" + std::to_string(std::lround(pal.head[0] * 255)) + "," +
                                   std::to_string(std::lround(pal.head[1] * 255)) + "," +
                                   std::to_string(std::lround(pal.head[2] * 255)) + ",0.18)"},
                  {"text", detail::rgb_css(pal.text)}};
  json panels = json::array();
  for (int k = 0; k < static_cast<int>(layout.panels().size()); ++k) {
    std::string bytes(F * P * 4, '\0');
    std::size_t at = 0;
    auto put = [&](double v) {
      const long q = std::isfinite(v) ? std::lround(std::clamp(v * 8.0, -32767.0, 32767.0)) : -32768;
      const auto u = static_cast<std::uint16_t>(static_cast<std::int16_t>(q));
      bytes[at++] = static_cast<char>(u & 0xFF);
      bytes[at++] = static_cast<char>(u >> 8);
    };
    for (std::size_t f = 0; f < F; ++f)
      for (std::size_t p = 0; p < P; ++p) {
        if (layout.present(k, f, p)) {
          put(layout.px(k, f, p) - k * layout.options().panel_width);  // panel-local x
          put(layout.py(k, f, p));
        } else {
          put(NAN);
          put(NAN);
        }
      }
    panels.push_back({{"label", layout.panels()[static_cast<std::size_t>(k)].label}, {"data", base64(bytes)}});
  }
  d["panels"] = panels;
  json views = json::array();
  const int n = static_cast<int>(layout.panels().size());
  if (o.views.empty()) {
    std::vector<int> all;
    for (int k = 0; k < n; ++k) all.push_back(k);
    views.push_back({{"label", "all"}, {"panels", all}});
  }
  for (const auto& v : o.views) {
    if (v.panels.empty()) throw value_error("render: page view '" + v.label + "' shows no panel");
    for (int k : v.panels)
      if (k < 0 || k >= n) throw value_error("render: page view '" + v.label + "' names panel " + std::to_string(k));
    views.push_back({{"label", v.label}, {"panels", v.panels}});
  }
  d["views"] = views;

  std::string audio_tag;
  if (!o.audio.empty()) {
    const std::string mime = detail::audio_mime(o.audio);
    audio_tag = "<audio id=\"speech\" preload=\"auto\" src=\"data:" + mime + ";base64," +
                base64(io::read_file(o.audio)) + "\"></audio>\n";
  }
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + detail::html_escape(o.title) +
       "</title>\n<style>\nbody{font-family:sans-serif;margin:16px;background:#f4f4f4;color:#333}\n"
       "#view{display:block;max-width:100%;height:auto;background:#fff;border:1px solid #ccc}\n"
       "#controls{display:flex;gap:10px;align-items:center;margin-top:8px;flex-wrap:wrap}\n"
       "#scrub{flex:1;min-width:200px}\n#clock{font-variant-numeric:tabular-nums;white-space:pre}\n</style>\n"
       "</head>\n<body>\n<canvas id=\"view\" width=\"" +
       std::to_string(layout.options().panel_width) + "\" height=\"" + std::to_string(layout.options().panel_height) +
       "\"></canvas>\n<div id=\"controls\">\n<button id=\"play\" type=\"button\">Play</button>\n"
       "<input id=\"scrub\" type=\"range\" min=\"0\" max=\"0\" step=\"1\" value=\"0\" aria-label=\"frame\">\n"
       "<span id=\"clock\"></span>\n<label>view <select id=\"sample\"></select></label>\n</div>\n";
  h += audio_tag;
  h += "<script type=\"application/json\" id=\"freemo-data\">" + detail::script_safe(d.dump()) + "</script>\n<script>";
  h += detail::page_script;
  h += "</script>\n</body>\n</html>\n";
  return h;
}

/// Writes the page to `out` atomically; returns its size in bytes.
inline std::size_t write_html_page(const Layout& layout, const std::filesystem::path& out, const PageOptions& o = {}) {
  const std::string h = html_page(layout, o);
  io::write_file_atomically(out, h);
  return h.size();
}

}  // namespace freemo::render
