// bin/freemo: the kit's command-line program. Each subcommand is a function below; errors print one line and exit 1.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "freemo/io/checkpoint.hpp"
#include "freemo/version.hpp"

namespace {

/// `freemo inspect FILE`: what a checkpoint holds, after verifying every checksum.
int inspect(const std::string& path) {
  const freemo::io::Checkpoint ckpt = freemo::io::load_checkpoint(path);
  std::cout << "checkpoint " << path << " (format version " << freemo::io::checkpoint_version << ", checksums ok)\n"
            << "model type: " << ckpt.model_type << "\n";
  for (const auto& [key, value] : ckpt.metadata) std::cout << "metadata " << key << " = " << value << "\n";
  std::size_t counts[3] = {0, 0, 0};
  for (const auto& t : ckpt.tensors) {
    std::cout << "  " << freemo::io::kind_name(t.kind) << "  " << freemo::io::scalar_type_name(t.scalar) << "  "
              << freemo::shape_string(t.shape) << "  " << t.name << "\n";
    counts[static_cast<int>(t.kind)] += t.size();
  }
  std::cout << ckpt.tensors.size() << " tensors: " << counts[0] << " parameter values, " << counts[1]
            << " buffer values, " << counts[2] << " other values\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"freemo: co-speech body motion generation from speech (FreeMo, CVPR 2022)", "freemo"};
  app.set_version_flag("-V,--version", std::string("freemo ") + freemo::version_string);
  app.require_subcommand(0, 1);
  app.footer("Run `freemo <subcommand> --help` for the options of a subcommand.");

  std::string inspect_path;
  CLI::App* inspect_cmd = app.add_subcommand("inspect", "Show the model type, metadata and tensors of a checkpoint");
  inspect_cmd->add_option("checkpoint", inspect_path, "Checkpoint file")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (*inspect_cmd) return inspect(inspect_path);
  } catch (const std::exception& e) {
    std::cerr << "freemo: " << e.what() << "\n";
    return 1;
  }
  std::cout << app.help();
  return 0;
}
