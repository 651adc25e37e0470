// `freemo inspect FILE`: what a checkpoint holds, after verifying every checksum.
#pragma once

#include <iostream>
#include <memory>
#include <string>

#include "cli/command.hpp"
#include "freemo/io/checkpoint.hpp"

namespace freemo::cli {

inline Command add_inspect(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("inspect", "Show the model type, metadata and tensors of a checkpoint");
  cmd->add_option("checkpoint", *path, "Checkpoint file")->required();
  return {cmd, [path] {
            const io::Checkpoint ckpt = io::load_checkpoint(*path);
            std::cout << "checkpoint " << *path << " (format version " << io::checkpoint_version
                      << ", checksums ok)\nmodel type: " << ckpt.model_type << "\n";
            for (const auto& [key, value] : ckpt.metadata) std::cout << "metadata " << key << " = " << value << "\n";
            std::size_t counts[3] = {0, 0, 0};
            for (const auto& t : ckpt.tensors) {
              std::cout << "  " << io::kind_name(t.kind) << "  " << io::scalar_type_name(t.scalar) << "  "
                        << shape_string(t.shape) << "  " << t.name << "\n";
              counts[static_cast<int>(t.kind)] += t.size();
            }
            std::cout << ckpt.tensors.size() << " tensors: " << counts[0] << " parameter values, " << counts[1]
                      << " buffer values, " << counts[2] << " other values\n";
            return 0;
          }};
}

}  // namespace freemo::cli
