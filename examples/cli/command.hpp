// What every subcommand of bin/freemo provides: a function that adds it (its options bound to its own settings) to
// the application and returns the action to run when it was chosen. Errors inside an action are exceptions; main()
// prints them as one line and exits 1.
#pragma once

#include <CLI/CLI.hpp>
#include <exception>
#include <functional>
#include <optional>
#include <string>

namespace freemo::cli {

struct Command {
  CLI::App* app = nullptr;      ///< the subcommand, to know whether it was chosen
  std::function<int()> run;     ///< its action; returns the exit status
};

/// The whole of `text` as a number, or nullopt (for option values with a prefix, such as --switch bernoulli:P).
inline std::optional<double> parse_number(const std::string& text) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace freemo::cli
