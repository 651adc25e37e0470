// bin/freemo: the kit's command-line program. Each subcommand lives in its own function below.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "freemo/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"freemo: co-speech body motion generation from speech (FreeMo, CVPR 2022)", "freemo"};
  app.set_version_flag("-V,--version", std::string("freemo ") + freemo::version_string);
  app.require_subcommand(0, 1);
  app.footer("Run `freemo <subcommand> --help` for the options of a subcommand.");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (app.get_subcommands().empty()) {
    std::cout << app.help();
    return 0;
  }
  return 0;
}
