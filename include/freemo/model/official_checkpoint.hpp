// Checkpoints of the official PyTorch FreeMo (TheTempAccount/Co-Speech-Motion-Generation, the paper model of the
// Oct-2021 release: nets/Core.py with seq_encoder.py, latent_encoder.py, latent_decoder.py, seq_decoder.py and
// audio2pose.py) in and out of the kit, without Python:
//
//   import_official<Net>(torch_file, stats)     a torch.save file's state dict (under 'generator', as the official
//                                                trainer saves it, src/trainer/Trainer.py, or bare) -> Parameters<Net>
//   export_official<Net>(model)                 the reverse: the official state dict, in the official order
//   import_torch(ckpt, out, options)             file to file over the kit's presets (small, paper): the first
//                                                preset whose shapes all match, with the official norm_stats.npy
//   export_torch(model, out, options)            a trained .freemo file to a .pt that the official module loads with
//                                                load_state_dict(strict=True), and optionally its norm_stats.npy
//
// The names map module by module (official_names): the kit's paper policies keep PyTorch's layouts (LSTM gates
// i, f, g, o; Linear (out, in); Conv1d (out, in, k)), so a tensor moves as it is. Any width of the paper model's
// structure maps (PaperLikeFreeMo); a composition with other parts reports the tensors that do not fit.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/io/torch_file.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/normalize.hpp"

namespace freemo::model {

/// (official name, kit name) of every tensor of the paper model, in the order of the official state_dict().
inline const std::vector<std::pair<std::string, std::string>>& official_names() {
  static const std::vector<std::pair<std::string, std::string>> names = [] {
    std::vector<std::pair<std::string, std::string>> out;
    auto affine = [&](const std::string& official, const std::string& kit) {
      out.emplace_back(official + ".weight", kit + ".weight");
      out.emplace_back(official + ".bias", kit + ".bias");
    };
    auto lstm = [&](const std::string& official, const std::string& kit) {
      for (const char* leaf : {"weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"})
        out.emplace_back(official + "." + leaf, kit + "." + leaf);
    };
    // ResNet_Block (official nets/layers.py): layers.0/2/4 and shortcut_layer.0; the kit's ResBlock body/shortcut.
    auto resblock = [&](const std::string& official, const std::string& kit) {
      for (const char* i : {"0", "2", "4"}) affine(official + ".layers." + i, kit + ".body." + i);
      affine(official + ".shortcut_layer.0", kit + ".shortcut.0");
    };
    lstm("seq_encoder.lstm", "pose.encoder.rnn");  // f_enc: LSTM, fc, LayerNorm of the style half
    affine("seq_encoder.fc", "pose.encoder.fc");
    affine("seq_encoder.layer_norm", "pose.encoder.style_norm");
    lstm("seq_decoder.lstm", "pose.decoder.rnn");  // f_dec: LSTM and its output Linear
    affine("seq_decoder.fc", "pose.decoder.out");
    affine("latent_encoder.layer_norm_1", "pose.posterior.input_norm");  // h_enc
    resblock("latent_encoder.latent_fc_layers.0.0", "pose.posterior.body.0");
    affine("latent_encoder.latent_fc_layers.0.1", "pose.posterior.body.1");
    affine("latent_encoder.mu_fc", "pose.posterior.mu");
    affine("latent_encoder.var_fc", "pose.posterior.logvar");
    affine("latent_decoder.map_noise.0", "pose.latent_decoder.map_noise.0");  // h_dec ('add' interaction)
    affine("latent_decoder.map_noise.1", "pose.latent_decoder.map_noise.1");
    resblock("latent_decoder.interaction_fc.0.0", "pose.latent_decoder.transition.0");
    affine("latent_decoder.interaction_fc.0.1", "pose.latent_decoder.transition.1");
    affine("latent_decoder.interaction_fc.1", "pose.latent_decoder.transition.2");
    affine("latent_decoder.style_norm_prev", "pose.latent_decoder.transition.3");
    affine("latent_decoder.style_norm_post", "pose.latent_decoder.post_norm");
    resblock("latent_decoder.dec_fc_layers.0.0", "pose.latent_decoder.code.0");
    affine("latent_decoder.dec_fc_layers.0.1", "pose.latent_decoder.code.1");
    affine("latent_decoder.h_fc", "pose.latent_decoder.h_fc");
    affine("latent_decoder.c_hc", "pose.latent_decoder.c_fc");
    // G_r (audio2pose.py): aud_enc.model is the kit's net.0-11, aud_dec.model its net.12-24.
    for (const char* i : {"1", "5", "9"})
      affine(std::string("aud2pose.aud_enc.model.") + i, std::string("rhythm.generator.net.") + i);
    for (int i : {2, 7, 12})
      affine("aud2pose.aud_dec.model." + std::to_string(i), "rhythm.generator.net." + std::to_string(12 + i));
    return out;
  }();
  return names;
}

namespace official_detail {

/// The checkpoint of `model` with the tensors of `file` in place of its own, and every misfit found on the way (after
/// the first, no more values are converted).
template <class Net>
io::Checkpoint fill_from(const Parameters<Net>& model, const io::TorchFile& file,
                         const std::vector<std::pair<std::string, std::string>>& names,
                         std::vector<std::string>& problems) {
  using T = typename Net::scalar_type;
  io::Checkpoint ckpt = io::make_checkpoint(model);
  std::map<std::string, io::StoredTensor*> by_kit;
  for (auto& t : ckpt.tensors) by_kit.emplace(t.name, &t);
  std::map<std::string, const io::TorchTensor*> unused;
  for (const auto& [name, t] : file.state_dict) unused.emplace(name, &t);
  const std::string type = Parameters<Net>::type_name();
  for (const auto& [official, kit] : names) {
    const auto k = by_kit.find(kit);
    const auto f = unused.find(official);
    if (k == by_kit.end()) {
      if (f != unused.end())
        problems.push_back("'" + official + "' " + shape_string(f->second->shape) + " has no place in " + type);
      continue;
    }
    io::StoredTensor& dst = *k->second;
    by_kit.erase(k);
    if (f == unused.end()) {
      problems.push_back("'" + official + "' " + shape_string(dst.shape) + " is missing");
      continue;
    }
    const io::TorchTensor& src = *f->second;
    unused.erase(f);
    if (src.shape != dst.shape) {
      problems.push_back("'" + official + "' has shape " + shape_string(src.shape) + " in the file, " +
                         shape_string(dst.shape) + " in the model");
      continue;
    }
    if (src.dtype != io::TorchDtype::float32 && src.dtype != io::TorchDtype::float64 &&
        src.dtype != io::TorchDtype::float16 && src.dtype != io::TorchDtype::bfloat16) {
      problems.push_back("'" + official + "' holds " + io::torch_dtype_name(src.dtype) + " values");
      continue;
    }
    if (!problems.empty()) continue;  // a misfit already: only look for more
    const std::vector<T> v = src.values<T>();
    dst = io::StoredTensor::from(dst.name, dst.kind, dst.shape, std::span<const T>(v));
  }
  for (const auto& [kit, t] : by_kit)
    problems.push_back("the model's '" + kit + "' " + shape_string(t->shape) + " has no official name");
  for (const auto& [official, t] : unused)
    problems.push_back("unexpected '" + official + "' " + shape_string(t->shape));
  return ckpt;
}

inline std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? "; " : "") + items[i];
  return out;
}

}  // namespace official_detail

/// Copies the state dict of `file` into `model` through `names` (official, kit). Throws format_error listing every
/// missing, unexpected and mis-shaped tensor when the file does not fit Net, and leaves `model` unchanged then.
template <class Net>
void import_official(Parameters<Net>& model, const io::TorchFile& file, std::string_view source,
                     const std::vector<std::pair<std::string, std::string>>& names = official_names()) {
  std::vector<std::string> problems;
  const io::Checkpoint ckpt = official_detail::fill_from(model, file, names, problems);
  if (!problems.empty())
    throw format_error(std::string(source) + " does not fit " + Parameters<Net>::type_name() + ": " +
                       official_detail::join(problems));
  io::load_into(model, ckpt, source);  // checks every value is finite before anything is copied
}

namespace official_detail {

/// The official state dict of the parameters and buffers of `ckpt` (a model of type `type`), official order, float32.
inline std::vector<io::TorchTensorOut> export_checkpoint(const io::Checkpoint& ckpt, const std::string& type,
                                                         const std::vector<std::pair<std::string, std::string>>& names) {
  std::vector<io::TorchTensorOut> out;
  for (const auto& [official, kit] : names) {
    const io::StoredTensor* t = ckpt.find(kit);
    if (!t) throw value_error("export: " + type + " has no '" + kit + "' (for '" + official + "')");
    std::vector<float> values(t->size());
    if (t->scalar == io::ScalarType::float32) {
      t->copy_to(std::span<float>(values));
    } else {
      const auto d = t->values<double>();
      for (std::size_t i = 0; i < d.size(); ++i) values[i] = static_cast<float>(d[i]);
    }
    out.push_back({official, t->shape, std::move(values)});
  }
  std::size_t tensors = 0;
  for (const auto& t : ckpt.tensors) tensors += t.kind != io::TensorKind::extra;
  if (out.size() != tensors)
    throw value_error("export: " + std::to_string(tensors - out.size()) + " tensors of " + type +
                      " have no official name");
  return out;
}

}  // namespace official_detail

/// The official state dict of `model`, in the official order, float32.
template <class Net>
std::vector<io::TorchTensorOut> export_official(
    const Parameters<Net>& model, const std::vector<std::pair<std::string, std::string>>& names = official_names()) {
  return official_detail::export_checkpoint(io::make_checkpoint(model), Parameters<Net>::type_name(), names);
}

// ---- file to file over the presets ---------------------------------------------------------------------------------

struct TorchImportOptions {
  std::filesystem::path norm_stats;  ///< the official norm_stats.npy; empty: none (identity statistics)
  std::string preset;                ///< "small" or "paper"; empty: the first whose shapes all match
};

struct TorchImportReport {
  std::string preset;
  std::string format;  ///< "zip" or "legacy"
  std::string state_dict_key;  ///< "generator" for an official training checkpoint, "" for a bare state dict
  std::size_t tensors = 0;
  std::size_t parameters = 0;
  std::optional<std::int64_t> epoch, global_steps;
  bool norm_stats = false;
};

struct TorchExportOptions {
  std::filesystem::path norm_stats;  ///< where to write the official norm_stats.npy; empty: not written
};

struct TorchExportReport {
  std::string preset;
  std::size_t tensors = 0;
  std::size_t parameters = 0;
};

namespace official_detail {

/// Calls f.template operator()<Net>(name) for each preset in turn until it returns true.
template <class F>
bool each_preset(F&& f) {
  return f.template operator()<SmallFreeMo<float>>("small") || f.template operator()<PaperFreeMo<float>>("paper");
}

/// The extra tensor of an imported model that holds the official norm_stats array as read (float64).
inline constexpr const char* official_norm_stats_name = "freemo.torch.norm_stats";

/// Imports `file` as the preset Net and writes it to `out`; false (nothing written) with `problems` when it does not
/// fit.
template <class Net>
bool import_as(const io::TorchFile& file, const std::filesystem::path& ckpt, const std::filesystem::path& out,
               const std::string& preset, const motion::NormStats<float>* stats, const Tensor<double>* official_stats,
               TorchImportReport& report, std::vector<std::string>& problems) {
  auto model = std::make_unique<Parameters<Net>>();
  {
    const io::Checkpoint filled = fill_from(*model, file, official_names(), problems);
    if (!problems.empty()) return false;
    io::load_into(*model, filled, ckpt.string());  // checks every value is finite before anything is copied
  }
  ModelCard<float> card;
  card.preset = preset;
  card.features = "psf_paper";  // the paper model's MFCC: 13 coefficients at 100 Hz (generate_on_audio.py)
  card.fps = 25;
  card.frames_per_chunk = 25;
  if (stats) {
    card.stats = *stats;
  } else {  // no statistics: the identity, so outputs are in the model's normalised units
    card.stats.method = motion::NormMethod::per_dim;
    card.stats.mean = Tensor<float>::from_shape({Net::pose_dim});
    card.stats.stddev = Tensor<float>::from_shape({Net::pose_dim});
    card.stats.mean.fill(0.0f);
    card.stats.stddev.fill(1.0f);
    card.metadata["freemo.norm_stats"] = "identity (imported without norm_stats.npy)";
  }
  if (card.stats.dims() != Net::pose_dim)
    throw format_error("norm_stats: " + std::to_string(card.stats.dims()) + " dimensions, the model's poses " +
                       std::to_string(Net::pose_dim));
  card.mean_pose = card.stats.mean;  // the official default initial pose is normalised 0
  // The official array as it was (float64), so that export_torch gives it back exactly; generation uses card.stats.
  std::vector<io::StoredTensor> extra;
  if (official_stats)
    extra.push_back(io::StoredTensor::from(official_norm_stats_name, io::TensorKind::extra,
                                           Shape(official_stats->shape().begin(), official_stats->shape().end()),
                                           std::span<const double>(official_stats->data(), official_stats->size())));
  card.metadata["freemo.imported_from"] = ckpt.filename().string() + " (PyTorch, " + file.format + " format)";
  if (file.epoch) card.metadata["freemo.torch.epoch"] = std::to_string(*file.epoch);
  if (file.global_steps) card.metadata["freemo.torch.global_steps"] = std::to_string(*file.global_steps);
  save_trained(out, *model, card, std::move(extra));
  report.preset = preset;
  report.tensors = file.state_dict.size();
  report.parameters = Net::parameter_count;
  return true;
}

}  // namespace official_detail

/// Converts the official checkpoint at `ckpt` into the trained-model file `out` (written atomically). Throws
/// format_error naming every misfit when no preset (or not the one asked for) matches.
inline TorchImportReport import_torch(const std::filesystem::path& ckpt, const std::filesystem::path& out,
                                      const TorchImportOptions& options = {}) {
  const io::TorchFile file = io::read_torch_file(ckpt);
  std::optional<motion::NormStats<float>> stats;
  std::optional<Tensor<double>> official_stats;
  if (!options.norm_stats.empty()) {
    official_stats = io::load_npy<double>(options.norm_stats);
    stats = motion::norm_stats_from_official_array<float>(*official_stats, options.norm_stats.string());
  }
  if (!options.preset.empty() && options.preset != "small" && options.preset != "paper")
    throw value_error("import-torch: unknown preset '" + options.preset + "' (choose small or paper)");
  TorchImportReport report;
  report.format = file.format;
  report.state_dict_key = file.state_dict_key;
  report.epoch = file.epoch;
  report.global_steps = file.global_steps;
  report.norm_stats = stats.has_value();
  // Each preset's misfits; the one with the fewest is listed in full, the others by their count and first one.
  std::vector<std::pair<std::string, std::vector<std::string>>> misfits;
  const bool done = official_detail::each_preset([&]<class Net>(const char* name) {
    if (!options.preset.empty() && options.preset != name) return false;
    std::vector<std::string> problems;
    if (official_detail::import_as<Net>(file, ckpt, out, name, stats ? &*stats : nullptr,
                                        official_stats ? &*official_stats : nullptr, report, problems))
      return true;
    misfits.emplace_back(name, std::move(problems));
    return false;
  });
  if (!done) {
    std::string msg = ckpt.string() + ": the state dict" +
                      (file.state_dict_key.empty() ? "" : " under '" + file.state_dict_key + "'") + " (" +
                      std::to_string(file.state_dict.size()) + " tensors) fits no preset of the paper model";
    std::size_t best = 0;
    for (std::size_t i = 1; i < misfits.size(); ++i)
      if (misfits[i].second.size() < misfits[best].second.size()) best = i;
    for (std::size_t i = 0; i < misfits.size(); ++i) {
      const auto& [name, problems] = misfits[i];
      msg += "; preset " + name + ": ";
      if (i == best)
        msg += std::to_string(problems.size()) + (problems.size() == 1 ? " misfit: " : " misfits: ") +
               official_detail::join(problems);
      else
        msg += std::to_string(problems.size()) + " misfits (the first: " + problems.front() + ")";
    }
    throw format_error(msg);
  }
  return report;
}

/// Converts the trained model at `model` into an official checkpoint `out` ({'generator': state_dict, 'epoch',
/// 'global_steps'}, PyTorch's ZIP format, written atomically) and, when asked, its norm_stats.npy.
inline TorchExportReport export_torch(const std::filesystem::path& model, const std::filesystem::path& out,
                                      const TorchExportOptions& options = {}) {
  const io::Checkpoint ckpt = io::load_checkpoint(model);
  const ModelCard<float> card = model_card<float>(ckpt, model.string());
  TorchExportReport report;
  const bool done = official_detail::each_preset([&]<class Net>(const char* name) {
    if (ckpt.model_type != Parameters<Net>::type_name()) return false;
    {  // the checkpoint must fit the preset exactly (shapes, finite values) before it is exported as it is
      auto params = std::make_unique<Parameters<Net>>();
      io::load_into(*params, ckpt, model.string());
    }
    auto number = [&](const char* key) -> std::int64_t {
      const auto it = card.metadata.find(key);
      if (it == card.metadata.end()) return 0;
      try {
        return std::stoll(it->second);
      } catch (const std::exception&) {
        return 0;
      }
    };
    const auto tensors = official_detail::export_checkpoint(ckpt, ckpt.model_type, official_names());
    io::write_torch_file(out, tensors, "generator",
                         {{"epoch", number("freemo.torch.epoch")}, {"global_steps", number("freemo.torch.global_steps")}});
    report.preset = name;
    report.tensors = tensors.size();
    report.parameters = Net::parameter_count;
    return true;
  });
  if (!done)
    throw format_error(model.string() + ": a model of type '" + ckpt.model_type +
                       "', not one of the paper model's presets (small, paper), so it has no official counterpart");
  if (!options.norm_stats.empty()) {
    // The official array an import kept, when it still describes the model's statistics; else the statistics.
    const io::StoredTensor* kept = ckpt.find(official_detail::official_norm_stats_name);
    bool same = false;
    Tensor<double> array;
    if (kept && kept->scalar == io::ScalarType::float64) {
      array = Tensor<double>::from_shape(kept->shape);
      kept->copy_to(std::span<double>(array.data(), array.size()));
      const auto back = motion::norm_stats_from_official_array<float>(array, model.string());
      same = back.dims() == card.stats.dims();
      for (std::size_t i = 0; same && i < back.dims(); ++i)
        same = back.mean(i) == card.stats.mean(i) && back.stddev(i) == card.stats.stddev(i);
    }
    if (same)
      io::save_npy(options.norm_stats, array);
    else
      motion::save_norm_stats_npy(options.norm_stats, card.stats);
  }
  return report;
}

}  // namespace freemo::model
