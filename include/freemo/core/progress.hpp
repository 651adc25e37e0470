// A one-line progress bar for long commands (training, evaluation, rendering): done/total, a bar, a free text (the
// loss terms, say), the rate and the time left. On a terminal the line is redrawn in place with '\r'; otherwise a
// full line is written at most every `quiet_interval` seconds (and at the end), so logs stay readable.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdio>
#include <string>
#include <unistd.h>

namespace freemo {

class ProgressBar {
 public:
  using clock = std::chrono::steady_clock;

  /// `label` heads the line, `total` is the number of units (steps, frames), `unit` names the rate ("steps/s").
  /// Writes to `out` (stderr by default); `enabled = false` makes every call a no-op.
  ProgressBar(std::string label, std::size_t total, std::string unit = "it/s", bool enabled = true,
              std::FILE* out = stderr)
      : label_(std::move(label)), unit_(std::move(unit)), total_(total), enabled_(enabled), out_(out),
        tty_(enabled && isatty(fileno(out)) == 1), start_(clock::now()), last_(start_) {}

  /// Seconds between lines when the output is not a terminal.
  double quiet_interval = 10.0;

  /// Reports that `done` units are complete (counted from this bar's start; `first` is where it started, for the
  /// rate of a resumed run), with `text` after the bar.
  void update(std::size_t done, const std::string& text = {}, std::size_t first = 0) {
    if (!enabled_) return;
    const auto now = clock::now();
    const bool finished = done >= total_;
    const double since_last = std::chrono::duration<double>(now - last_).count();
    if (!finished && since_last < (tty_ ? 0.1 : quiet_interval)) return;
    last_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0 && done > first ? static_cast<double>(done - first) / elapsed : 0.0;
    const double left = rate > 0 && total_ > done ? static_cast<double>(total_ - done) / rate : 0.0;
    std::string line = label_ + " " + std::to_string(done) + "/" + std::to_string(total_) + " " + bar(done) + " " +
                       text + "  " + fixed(rate, rate < 10 ? 2 : 1) + " " + unit_ + "  " +
                       (finished ? "took " + clock_time(elapsed) : "left " + clock_time(left));
    if (tty_) {
      std::fprintf(out_, "\r%s\033[K", line.c_str());
      if (finished) std::fputc('\n', out_);
    } else {
      std::fprintf(out_, "%s\n", line.c_str());
    }
    std::fflush(out_);
  }

  /// Ends the line on a terminal (after an error, say) so what follows starts on a new line.
  void close() {
    if (enabled_ && tty_) std::fputc('\n', out_);
    enabled_ = false;
  }

  /// "[=======>     ]" for done/total.
  [[nodiscard]] std::string bar(std::size_t done, std::size_t width = 20) const {
    const std::size_t filled = total_ ? std::min(width, done * width / total_) : width;
    std::string b = "[" + std::string(filled, '=');
    if (filled < width) b += ">" + std::string(width - filled - 1, ' ');
    return b + "]";
  }

  static std::string fixed(double v, int decimals) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
  }
  /// h:mm:ss or m:ss.
  static std::string clock_time(double seconds) {
    const long s = static_cast<long>(seconds + 0.5);
    char buf[64];
    if (s >= 3600)
      std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
    else
      std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
    return buf;
  }

 private:
  std::string label_, unit_;
  std::size_t total_;
  bool enabled_;
  std::FILE* out_;
  bool tty_;
  clock::time_point start_, last_;
};

}  // namespace freemo
