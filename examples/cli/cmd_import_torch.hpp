// `freemo import-torch CKPT [--norm-stats norm_stats.npy] -o MODEL.freemo`: an official PyTorch FreeMo checkpoint
// (torch.save, ZIP or legacy format; {'generator': state_dict, ...} as the official trainer writes it, or a bare state
// dict) into a trained-model file, without Python. See docs/interop.md.
#pragma once

#include <iostream>
#include <memory>
#include <string>

#include "cli/command.hpp"
#include "freemo/model/official_checkpoint.hpp"

namespace freemo::cli {

struct ImportTorchSettings {
  std::string checkpoint, output, norm_stats, preset;
};

inline int run_import_torch(const ImportTorchSettings& o) {
  model::TorchImportOptions options;
  options.norm_stats = o.norm_stats;
  options.preset = o.preset;
  const model::TorchImportReport r = model::import_torch(o.checkpoint, o.output, options);
  std::cout << "read " << o.checkpoint << " (PyTorch " << r.format << " format, "
            << (r.state_dict_key.empty() ? std::string("a bare state dict") : "state dict '" + r.state_dict_key + "'")
            << (r.epoch ? ", epoch " + std::to_string(*r.epoch) : "")
            << (r.global_steps ? ", step " + std::to_string(*r.global_steps) : "") << "): " << r.tensors
            << " tensors, " << r.parameters << " parameters\n";
  std::cout << "wrote " << o.output << " (preset " << r.preset << ", features psf_paper, 25 fps)\n";
  if (!r.norm_stats)
    std::cerr << "freemo: import-torch: no --norm-stats given: the model's statistics are the identity, so what it "
                 "generates is in the normalised units of its training data (give the official norm_stats.npy)\n";
  return 0;
}

inline Command add_import_torch(CLI::App& app) {
  auto o = std::make_shared<ImportTorchSettings>();
  CLI::App* cmd = app.add_subcommand("import-torch", "Convert an official PyTorch FreeMo checkpoint (.pt/.pth)");
  cmd->add_option("checkpoint", o->checkpoint, "torch.save file: {'generator': state_dict, ...} or a state dict")
      ->required();
  cmd->add_option("-o,--output", o->output, "Trained-model file to write (.freemo)")->required();
  cmd->add_option("--norm-stats", o->norm_stats, "The official norm_stats.npy of the checkpoint's training data");
  cmd->add_option("--preset", o->preset, "small or paper (default: the first whose shapes all match)")
      ->check(CLI::IsMember({"small", "paper"}));
  return {cmd, [o] { return run_import_torch(*o); }};
}

}  // namespace freemo::cli
