// The web page of freemo::render::html_page in headless Chromium (Debian package chromium, installed by
// install-deps.sh; a missing browser fails this test). The browser is driven through the DevTools protocol over
// --remote-debugging-pipe (JSON messages ended by NUL on file descriptors 3 and 4), so the test sees every console
// message, uncaught exception and log error of the page. Checked: the page loads with none of them, plays (frames
// advance in real time), pauses, seeks, switches views, and a screenshot shows the skeleton where the Layout puts
// its bones.
#include <cairo.h>
#include <doctest/doctest.h>
#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "freemo/io/atomic_file.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/render/html_page.hpp"
#include "freemo/render/panels.hpp"
#include "freemo/render/process.hpp"
#include "test_support.hpp"

extern char** environ;

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_render_page {

using namespace freemo;
using namespace freemo::render;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("freemo-render-page-" + io::detail::unique_suffix());
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string unbase64(const std::string& s) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::string out;
  int bits = 0, acc = 0;
  for (char c : s) {
    const int v = val(c);
    if (v < 0) continue;
    acc = (acc << 6) | v;
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((acc >> bits) & 0xFF);
    }
  }
  return out;
}

/// Headless Chromium driven through the DevTools protocol on a pipe.
class Browser {
 public:
  Browser(const std::string& chromium, const fs::path& profile, const fs::path& log) {
    int to[2], from[2];
    REQUIRE(::pipe2(to, O_CLOEXEC) == 0);
    REQUIRE(::pipe2(from, O_CLOEXEC) == 0);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    posix_spawn_file_actions_adddup2(&fa, to[0], 3);
    posix_spawn_file_actions_adddup2(&fa, from[1], 4);
    std::vector<std::string> args{chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                                  "--no-first-run", "--disable-background-networking", "--disable-component-update",
                                  "--disable-sync", "--user-data-dir=" + profile.string(), "--remote-debugging-pipe",
                                  "--autoplay-policy=no-user-gesture-required", "--window-size=1200,800",
                                  "--force-device-scale-factor=1", "--hide-scrollbars", "about:blank"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = ::posix_spawn(&pid_, chromium.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(to[0]);
    ::close(from[1]);
    out_ = to[1];
    in_ = from[0];
    REQUIRE_MESSAGE(rc == 0, "cannot start " << chromium << ": " << std::strerror(rc));
  }
  ~Browser() {
    if (pid_ > 0) {
      try {
        send("Browser.close", json::object());
      } catch (...) {
      }
      for (int i = 0; i < 50; ++i) {  // up to 5 s for a clean exit
        int st = 0;
        if (::waitpid(pid_, &st, WNOHANG) == pid_) {
          pid_ = -1;
          break;
        }
        ::usleep(100000);
      }
      if (pid_ > 0) {
        ::kill(pid_, SIGKILL);
        int st = 0;
        ::waitpid(pid_, &st, 0);
      }
    }
    ::close(out_);
    ::close(in_);
  }

  /// Sends a command and returns its result; anything else that arrives meanwhile is kept in events.
  json call(const std::string& method, const json& params = json::object(), const std::string& session = "",
            double timeout_s = 30) {
    const int id = send(method, params, session);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
    while (true) {
      json m = next(deadline, method);
      if (m.contains("id") && m["id"] == id) {
        REQUIRE_MESSAGE(!m.contains("error"), method << " failed: " << m["error"].dump());
        return m["result"];
      }
      events.push_back(std::move(m));
    }
  }
  /// Waits for an event named `method` (also looking at those already received).
  json wait_event(const std::string& method, double timeout_s = 30) {
    for (const auto& e : events)
      if (e.value("method", "") == method) return e;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
    while (true) {
      json m = next(deadline, method);
      events.push_back(m);
      if (m.value("method", "") == method) return m;
    }
  }

  std::vector<json> events;

 private:
  int send(const std::string& method, const json& params, const std::string& session = "") {
    json m{{"id", ++id_}, {"method", method}, {"params", params}};
    if (!session.empty()) m["sessionId"] = session;
    std::string text = m.dump();
    text.push_back('\0');
    const char* p = text.data();
    std::size_t left = text.size();
    while (left > 0) {
      const ssize_t n = ::write(out_, p, left);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw std::runtime_error("the browser closed its pipe");
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    return id_;
  }
  json next(std::chrono::steady_clock::time_point deadline, const std::string& waiting_for) {
    while (true) {
      const auto nul = buf_.find('\0');
      if (nul != std::string::npos) {
        json m = json::parse(buf_.substr(0, nul));
        buf_.erase(0, nul + 1);
        return m;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      REQUIRE_MESSAGE(left.count() > 0, "timed out waiting for " << waiting_for);
      pollfd pfd{in_, POLLIN, 0};
      const int r = ::poll(&pfd, 1, static_cast<int>(left.count()));
      if (r < 0 && errno == EINTR) continue;
      REQUIRE_MESSAGE(r > 0, "timed out waiting for " << waiting_for);
      char chunk[65536];
      const ssize_t n = ::read(in_, chunk, sizeof chunk);
      if (n < 0 && errno == EINTR) continue;
      REQUIRE_MESSAGE(n > 0, "the browser exited while waiting for " << waiting_for);
      buf_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  pid_t pid_ = -1;
  int out_ = -1, in_ = -1, id_ = 0;
  std::string buf_;
};

struct Png {
  int width = 0, height = 0, stride = 0;
  std::vector<unsigned char> data;
  int channel(int x, int y, int c) const {  // c: 0 red, 1 green, 2 blue
    std::uint32_t v;
    std::memcpy(&v, data.data() + static_cast<std::size_t>(y) * stride + x * 4, 4);
    return static_cast<int>((v >> (16 - 8 * c)) & 255u);
  }
};

Png decode_png(const std::string& bytes) {
  struct Reader {
    const std::string* s;
    std::size_t at;
  } r{&bytes, 0};
  cairo_surface_t* s = cairo_image_surface_create_from_png_stream(
      [](void* closure, unsigned char* data, unsigned int length) {
        auto* rd = static_cast<Reader*>(closure);
        if (rd->at + length > rd->s->size()) return CAIRO_STATUS_READ_ERROR;
        std::memcpy(data, rd->s->data() + rd->at, length);
        rd->at += length;
        return CAIRO_STATUS_SUCCESS;
      },
      &r);
  Png p;
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    cairo_surface_flush(s);
    p.width = cairo_image_surface_get_width(s);
    p.height = cairo_image_surface_get_height(s);
    p.stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    p.data.assign(d, d + static_cast<std::size_t>(p.stride) * p.height);
  }
  cairo_surface_destroy(s);
  return p;
}

}  // namespace

TEST_CASE("the page loads in headless Chromium without console messages, plays, pauses, seeks and shows the skeleton") {
  std::signal(SIGPIPE, SIG_IGN);  // a browser that dies makes write() fail instead of killing the test
  std::string chromium = find_program("chromium");
  REQUIRE_MESSAGE(!chromium.empty(), "chromium is not on PATH: install-deps.sh installs it (Debian package chromium)");
  TempDir tmp;

  const fs::path fx = test::source_dir() / "tests/fixtures/render";
  const auto main = motion::load_motions<float>(fx / "wave.npy");
  const auto truth = motion::load_motions<float>(fx / "truth.npy");
  Selection sel = select_panels(main, {0, 1}, truth, "sample", "truth");
  LayoutOptions lo;
  lo.panel_width = 400;
  lo.panel_height = 450;
  const Layout layout(sel.panels, lo);
  PageOptions po;
  po.audio = test::source_dir() / "tests/fixtures/audio/speech_a.wav";
  po.views = sel.views;  // 0 "all side by side" (4 panels), 1 "sample 0 + truth", 2 "sample 1 + truth"
  const fs::path page = tmp.path / "page.html";
  const std::size_t bytes = write_html_page(layout, page, po);
  CHECK(bytes < 400000);  // 88 KB of speech (base64: 118 KB) + 4 x 69 frames x 54 points x 4 bytes (base64)
  const std::string html = io::read_file(page);
  CHECK(html.find("http://") == std::string::npos);  // nothing to fetch: it works offline
  CHECK(html.find("https://") == std::string::npos);

  fs::create_directories(tmp.path / "profile");
  Browser b(chromium, tmp.path / "profile", tmp.path / "chromium.log");
  const json created = b.call("Target.createTarget", {{"url", "about:blank"}});
  const json attached = b.call("Target.attachToTarget", {{"targetId", created["targetId"]}, {"flatten", true}});
  const std::string s = attached["sessionId"];
  b.call("Runtime.enable", json::object(), s);
  b.call("Log.enable", json::object(), s);
  b.call("Page.enable", json::object(), s);
  b.call("Page.navigate", {{"url", "file://" + page.string()}}, s);
  b.wait_event("Page.loadEventFired");

  auto eval = [&](const std::string& js) {
    const json r = b.call("Runtime.evaluate", {{"expression", js}, {"awaitPromise", true}, {"returnByValue", true}}, s);
    REQUIRE_MESSAGE(!r.contains("exceptionDetails"), js << ": " << r["exceptionDetails"].dump());
    return r["result"].value("value", json());
  };
  const char* state = "window.freemoViewer.state()";
  const json s0 = eval(state);
  INFO("state after load: " << s0.dump());
  CHECK(s0["frame"] == 0);
  CHECK(s0["frames"] == 69);
  CHECK(s0["views"] == 3);
  CHECK(s0["audio"] == true);
  CHECK(s0["drawn"].get<int>() >= 1);

  // Play for 1.2 s of real time: at 25 fps the shown frame moves on by about 30 (at least 10 asked, for slow
  // machines), then pausing holds it.
  const json s1 = eval("window.freemoViewer.play(); new Promise(r => setTimeout(r, 1200)).then(() => " +
                       std::string(state) + ")");
  INFO("state after playing 1.2 s: " << s1.dump());
  CHECK(s1["playing"] == true);
  CHECK(s1["frame"].get<int>() >= 10);
  CHECK(s1["frame"].get<int>() <= 45);
  const json s2 = eval("window.freemoViewer.pause(); new Promise(r => setTimeout(r, 300)).then(() => " +
                       std::string(state) + ")");
  const json s3 = eval("new Promise(r => setTimeout(r, 300)).then(() => " + std::string(state) + ")");
  CHECK(s2["playing"] == false);
  CHECK(s3["frame"] == s2["frame"]);
  // Seek to 2.0 s = frame 50; view 1 = sample 0 beside the truth.
  const json s4 = eval("window.freemoViewer.setView(1); window.freemoViewer.seek(2.0); " + std::string(state));
  CHECK(s4["frame"] == 50);
  CHECK(s4["view"] == 1);
  const json rect = eval(
      "(() => { const r = document.getElementById('view').getBoundingClientRect(); const c = "
      "document.getElementById('view'); return {x: r.left, y: r.top, w: r.width, h: r.height, cw: c.width, ch: "
      "c.height}; })()");
  INFO("canvas: " << rect.dump());
  CHECK(rect["cw"] == 800);
  CHECK(rect["ch"] == 450);

  const json shot = b.call("Page.captureScreenshot", {{"format", "png"}}, s);
  const Png png = decode_png(unbase64(shot["data"]));
  REQUIRE(png.width > 0);
  // Bones of frame 50 of panels 0 (sample 0) and 1 (truth) of the layout, at the same pixels in view 1 (panels
  // 0 and 1 are its first and second panel): their midpoints have the bone colour on the screenshot.
  const double sx = rect["w"].get<double>() / 800.0, sy = rect["h"].get<double>() / 450.0;
  const Palette pal;
  int checked = 0, good = 0;
  for (const auto& l : layout.strokes(50).lines) {
    if (l.panel > 1 || l.part != Part::body || std::hypot(l.x1 - l.x0, l.y1 - l.y0) < 10) continue;
    const double cx = (l.x0 + l.x1) / 2, cy = (l.y0 + l.y1) / 2;
    const int x = static_cast<int>(rect["x"].get<double>() + cx * sx), y = static_cast<int>(rect["y"].get<double>() + cy * sy);
    REQUIRE(x < png.width);
    REQUIRE(y < png.height);
    int best = 1000;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        int d = 0;
        for (int c = 0; c < 3; ++c) d += std::abs(png.channel(x + dx, y + dy, c) - static_cast<int>(std::lround(pal.part[0][c] * 255)));
        best = std::min(best, d);
      }
    ++checked;
    good += best <= 40;
  }
  CHECK(checked >= 16);
  CHECK(good == checked);
  // A corner of the canvas far from the figure is the white background.
  const int bx = static_cast<int>(rect["x"].get<double>() + 390 * sx), by = static_cast<int>(rect["y"].get<double>() + 440 * sy);
  CHECK(png.channel(bx, by, 0) + png.channel(bx, by, 1) + png.channel(bx, by, 2) == 765);

  // Nothing on the console, no uncaught exception, no logged error.
  std::string problems;
  for (const auto& e : b.events) {
    const std::string m = e.value("method", "");
    if (m == "Runtime.consoleAPICalled" || m == "Runtime.exceptionThrown" ||
        (m == "Log.entryAdded" && e["params"]["entry"].value("level", "") == "error"))
      problems += e.dump() + "\n";
  }
  CHECK_MESSAGE(problems.empty(), problems);
}

}  // namespace test_render_page
