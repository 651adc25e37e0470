// What every subcommand of bin/freemo provides: a function that adds it (its options bound to its own settings) to
// the application and returns the action to run when it was chosen. Errors inside an action are exceptions; main()
// prints them as one line and exits 1.
#pragma once

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdint>
#include <exception>
#include <functional>
#include <optional>
#include <string>

#include "freemo/motion/motion.hpp"

namespace freemo::cli {

struct Command {
  CLI::App* app = nullptr;      ///< the subcommand, to know whether it was chosen
  std::function<int()> run;     ///< its action; returns the exit status
};

/// The whole of `text` as a number, or nullopt (for option values checked by hand, such as a frame rate).
inline std::optional<double> parse_number(const std::string& text) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

/// The frame rates a motion may have: from one frame in 100 s to 1000 per second (a rate outside it is a typo, and
/// resampling to one would ask for absurd amounts of memory).
inline constexpr double min_frame_rate = motion::min_motion_fps, max_frame_rate = motion::max_motion_fps;

/// CLI11 check of a frame-rate option: a number in [min_frame_rate, max_frame_rate].
inline CLI::Validator frame_rate() {
  return CLI::Validator(
      [](std::string& v) -> std::string {
        const std::optional<double> d = parse_number(v);
        if (!d) return "'" + v + "' is not a number";
        return *d >= min_frame_rate && *d <= max_frame_rate
                   ? std::string()
                   : "the frame rate must be between 0.01 and 1000 fps, not " + v;
      },
      "FPS");
}

/// CLI11 check of a count, size or seed option: a whole decimal number >= `min`. CLI11 alone reads "-3" into an
/// unsigned option as 2^64 - 3 and "010" as octal 8; this refuses a sign, a fraction, hex and a number over 2^64 - 1,
/// and drops leading zeros. Its message follows the option's name: "--samples: must be at least 1, got 0".
inline CLI::Validator whole_number(std::uint64_t min = 0) {
  return CLI::Validator(
      [min](std::string& v) -> std::string {
        const std::string at_least = min ? " >= " + std::to_string(min) : std::string(" >= 0");
        if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos)
          return "expected a whole number" + at_least + ", got '" + v + "'";
        v.erase(0, std::min(v.find_first_not_of('0'), v.size() - 1));
        std::uint64_t n = 0;
        for (const char c : v) {
          const auto d = static_cast<std::uint64_t>(c - '0');
          if (n > (UINT64_MAX - d) / 10) return "'" + v + "' is too large";
          n = n * 10 + d;
        }
        return n >= min ? std::string() : "must be at least " + std::to_string(min) + ", got " + v;
      },
      min == 0 ? std::string() : min == 1 ? std::string("POSITIVE") : ">=" + std::to_string(min));
}

}  // namespace freemo::cli
