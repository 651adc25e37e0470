// `freemo export-torch MODEL.freemo -o CKPT.pt [--norm-stats norm_stats.npy]`: a trained model as an official PyTorch
// FreeMo checkpoint ({'generator': state_dict, 'epoch', 'global_steps'} in torch.save's ZIP format), which the
// official module loads with load_state_dict(strict=True). See docs/interop.md.
#pragma once

#include <iostream>
#include <memory>
#include <string>

#include "cli/command.hpp"
#include "freemo/model/official_checkpoint.hpp"

namespace freemo::cli {

struct ExportTorchSettings {
  std::string model, output, norm_stats;
};

inline int run_export_torch(const ExportTorchSettings& o) {
  model::TorchExportOptions options;
  options.norm_stats = o.norm_stats;
  const model::TorchExportReport r = model::export_torch(o.model, o.output, options);
  std::cout << "wrote " << o.output << " (preset " << r.preset << "): " << r.tensors << " tensors, " << r.parameters
            << " parameters under 'generator'\n";
  if (!o.norm_stats.empty()) std::cout << "wrote " << o.norm_stats << " (float64 (2, 1, 1, D): mean, std)\n";
  return 0;
}

inline Command add_export_torch(CLI::App& app) {
  auto o = std::make_shared<ExportTorchSettings>();
  CLI::App* cmd = app.add_subcommand("export-torch", "Write a trained model as an official PyTorch FreeMo checkpoint");
  cmd->add_option("model", o->model, "Trained-model file (.freemo)")->required();
  cmd->add_option("-o,--output", o->output, "Checkpoint to write (.pt)")->required();
  cmd->add_option("--norm-stats", o->norm_stats, "Also write the model's statistics as the official norm_stats.npy");
  return {cmd, [o] { return run_export_torch(*o); }};
}

}  // namespace freemo::cli
