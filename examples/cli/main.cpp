// bin/freemo: the kit's command-line program. Each subcommand lives in its own cli/cmd_<name>.hpp, which defines
// `freemo::cli::add_<name>(CLI::App&)`; the build finds them all and compiles each in a translation unit of its own
// (examples/CMakeLists.txt), so a new subcommand is one new header. Errors, a command line CLI11 refuses included,
// print one line "freemo: <message>" on standard error and exit 1; --help and --version print and exit 0.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "cli_commands.gen.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/version.hpp"

namespace {

/// An error: one line "freemo: <message>" on standard error (line breaks inside the message become spaces), status 1.
int fail(std::string message) {
  std::replace(message.begin(), message.end(), '\n', ' ');
  while (!message.empty() && message.back() == ' ') message.pop_back();
  std::cerr << "freemo: " << message << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  freemo::io::remove_temporaries_on_signals();  // Ctrl-C during a write leaves no temporary file behind
  CLI::App app{"freemo: co-speech body motion generation from speech (FreeMo, CVPR 2022)", "freemo"};
  app.set_version_flag("-V,--version", std::string("freemo ") + freemo::version_string);
  app.require_subcommand(0, 1);
  app.footer("Run `freemo <subcommand> --help` for the options of a subcommand.");
  app.option_defaults()->always_capture_default();  // --help shows every option's default (subcommands inherit it)

  const std::vector<freemo::cli::Command> commands = freemo::cli::add_all_commands(app);
  // Whatever was printed must reach standard output: a full disk or a closed pipe is an error, not status 0.
  auto flushed = [](int status) {
    std::cout.flush();
    return std::cout ? status : fail("cannot write to standard output (a full disk or a closed pipe?)");
  };

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --help-all, --version: printed as CLI11 does, status 0
    return flushed(app.exit(e));
  } catch (const CLI::ExtrasError& e) {
    if (app.get_subcommands().empty() && argc > 1 && argv[1][0] != '-')
      return fail("unknown subcommand '" + std::string(argv[1]) + "' (run `freemo --help` for the list)");
    return fail(e.what());
  } catch (const CLI::ParseError& e) {  // an unknown option, a missing argument, a value a check refused
    return fail(e.what());
  }
  try {
    for (const auto& c : commands)
      if (*c.app) return flushed(c.run());
  } catch (const std::exception& e) {
    return fail(e.what());
  }
  std::cout << app.help();
  return flushed(0);
}
