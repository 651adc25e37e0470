// A one-line progress bar on standard error, redrawn in place with '\r', shown only when standard error is a
// terminal (so logs and CTest output stay clean) unless forced.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdio>
#include <string>
#include <utility>

namespace freemo::render {

class ProgressBar {
 public:
  /// `what`: the label before the bar. `enabled`: -1 = only on a terminal, 0 = never, 1 = always.
  explicit ProgressBar(std::string what, int enabled = -1)
      : what_(std::move(what)), on_(enabled < 0 ? ::isatty(2) == 1 : enabled == 1) {}

  /// Shows `done` of `total`; redraws only when the shown percentage changes.
  void update(std::size_t done, std::size_t total) {
    if (!on_ || total == 0) return;
    const int pct = static_cast<int>(100.0 * static_cast<double>(done) / static_cast<double>(total));
    if (pct == last_) return;
    last_ = pct;
    constexpr int width = 30;
    const int fill = pct * width / 100;
    std::string bar(static_cast<std::size_t>(fill), '#');
    bar.append(static_cast<std::size_t>(width - fill), '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% (%zu/%zu)", what_.c_str(), bar.c_str(), pct, done, total);
    std::fflush(stderr);
  }
  /// Ends the line (when anything was shown).
  void finish() {
    if (on_ && last_ >= 0) std::fputc('\n', stderr);
    last_ = -1;
  }

 private:
  std::string what_;
  bool on_;
  int last_ = -1;
};

}  // namespace freemo::render
