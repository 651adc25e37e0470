// bin/freemo: the kit's command-line program. Each subcommand lives in its own cli/cmd_<name>.hpp, which defines
// `freemo::cli::add_<name>(CLI::App&)`; the build finds them all and compiles each in a translation unit of its own
// (examples/CMakeLists.txt), so a new subcommand is one new header. Errors print one line and exit 1.
#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "cli_commands.gen.hpp"
#include "freemo/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"freemo: co-speech body motion generation from speech (FreeMo, CVPR 2022)", "freemo"};
  app.set_version_flag("-V,--version", std::string("freemo ") + freemo::version_string);
  app.require_subcommand(0, 1);
  app.footer("Run `freemo <subcommand> --help` for the options of a subcommand.");

  const std::vector<freemo::cli::Command> commands = freemo::cli::add_all_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    for (const auto& c : commands)
      if (*c.app) return c.run();
  } catch (const std::exception& e) {
    std::cerr << "freemo: " << e.what() << "\n";
    return 1;
  }
  std::cout << app.help();
  return 0;
}
