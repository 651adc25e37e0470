// What every subcommand of bin/freemo provides: a function that adds it (its options bound to its own settings) to
// the application and returns the action to run when it was chosen. Errors inside an action are exceptions; main()
// prints them as one line and exits 1.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

namespace freemo::cli {

struct Command {
  CLI::App* app = nullptr;      ///< the subcommand, to know whether it was chosen
  std::function<int()> run;     ///< its action; returns the exit status
};

}  // namespace freemo::cli
