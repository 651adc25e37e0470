// A trained FreeMo as one checkpoint file: the parameters, everything generation needs to use them (the
// normalisation statistics, the training mean pose, the audio feature preset, the frame rate, the preset's name) and,
// for a checkpoint written during training, the state that resumes it (Trainer::state_tensors). The official code
// keeps the statistics in a separate norm_stats.npy next to ckpt-*.pth; one file cannot be separated from them.
//
// Metadata keys: "freemo.preset" (small | paper | a user's name), "freemo.features" (an audio::MfccOptions preset
// name), "freemo.fps", "freemo.frames_per_chunk", "freemo.latent" = "off" for a model trained without its VAE
// (TrainOptions::latent; absent: on), "freemo.absent_points" = the comma-separated indices of the points missing in
// every training frame (motion::absent_points; absent: none), plus whatever the caller adds (the training command,
// say).
// Extra tensors: "norm_stats.*" (motion::NormStats), "freemo.mean_pose" (D,) in localised units.
#pragma once

#include <algorithm>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/freemo.hpp"
#include "freemo/motion/normalize.hpp"

namespace freemo::model {

/// What generation needs besides the parameters.
template <class T = float>
struct ModelCard {
  std::string preset;                ///< the model's preset name
  std::string features = "psf_paper";  ///< the audio feature preset the model was trained on
  double fps = 25;                   ///< motion frame rate
  std::size_t frames_per_chunk = 25;
  motion::NormStats<T> stats;        ///< z-score statistics of the training data
  Tensor<T> mean_pose;               ///< (D,) mean training frame in localised units (the default initial pose)
  bool latent = true;                ///< false: trained without its VAE, so generation keeps z = 0 (GenerateOptions)
  /// Points (indices into the D / 2 points, ascending) missing in every training frame, such as the eyes and ears of
  /// a capture skeleton: generation writes them as missing (GenerateOptions::absent_points).
  std::vector<std::size_t> absent_points;
  std::map<std::string, std::string> metadata;  ///< everything in the file's metadata

  [[nodiscard]] audio::MfccOptions feature_options() const { return audio::MfccOptions::preset(features); }
  /// The mean pose held for `frames` frames: (frames, D).
  [[nodiscard]] Tensor<T> mean_pose_chunk() const {
    const std::size_t D = mean_pose.size();
    Tensor<T> out = Tensor<T>::from_shape({frames_per_chunk, D});
    for (std::size_t t = 0; t < frames_per_chunk; ++t) std::copy(mean_pose.begin(), mean_pose.end(), out.data() + t * D);
    return out;
  }
};

/// The checkpoint of a trained model (and, with `state`, of a training run).
template <class Net>
io::Checkpoint make_trained_checkpoint(const Parameters<Net>& model, const ModelCard<typename Net::scalar_type>& card,
                                       std::vector<io::StoredTensor> state = {}) {
  using T = typename Net::scalar_type;
  if (card.mean_pose.size() != Net::pose_dim)
    throw shape_error("trained checkpoint: the mean pose has " + std::to_string(card.mean_pose.size()) +
                      " values, the model's poses " + std::to_string(Net::pose_dim));
  std::map<std::string, std::string> meta = card.metadata;
  meta["freemo.preset"] = card.preset;
  meta["freemo.features"] = card.features;
  meta["freemo.fps"] = motion::norm_detail::num(card.fps);
  meta["freemo.frames_per_chunk"] = std::to_string(card.frames_per_chunk);
  if (card.latent)
    meta.erase("freemo.latent");
  else
    meta["freemo.latent"] = "off";
  if (card.absent_points.empty()) {
    meta.erase("freemo.absent_points");
  } else {
    std::string list;
    for (std::size_t p : card.absent_points) {
      if (2 * p + 1 >= Net::pose_dim)
        throw value_error("trained checkpoint: absent point " + std::to_string(p) + " is outside the model's " +
                          std::to_string(Net::pose_dim / 2) + " points");
      list += (list.empty() ? "" : ",") + std::to_string(p);
    }
    meta["freemo.absent_points"] = list;
  }
  std::vector<io::StoredTensor> extra = card.stats.to_stored_tensors();
  extra.push_back(io::StoredTensor::from("freemo.mean_pose", io::TensorKind::extra, Shape{Net::pose_dim},
                                         std::span<const T>(card.mean_pose.data(), card.mean_pose.size())));
  for (auto& t : state) extra.push_back(std::move(t));
  return make_checkpoint(model, std::move(meta), std::move(extra));
}

/// Writes it atomically.
template <class Net>
void save_trained(const std::filesystem::path& path, const Parameters<Net>& model,
                  const ModelCard<typename Net::scalar_type>& card, std::vector<io::StoredTensor> state = {}) {
  io::save_checkpoint(path, make_trained_checkpoint(model, card, std::move(state)));
}

/// The card of a loaded checkpoint; format_error naming `source` when something generation needs is missing.
template <class T = float>
ModelCard<T> model_card(const io::Checkpoint& ckpt, std::string_view source = "checkpoint") {
  const std::string where(source);
  auto get = [&](const char* key) -> const std::string& {
    auto it = ckpt.metadata.find(key);
    if (it == ckpt.metadata.end())
      throw format_error(where + ": not a trained FreeMo model (no '" + std::string(key) + "' in its metadata)");
    return it->second;
  };
  ModelCard<T> c;
  c.metadata = ckpt.metadata;
  c.preset = get("freemo.preset");
  c.features = get("freemo.features");
  try {
    (void)audio::MfccOptions::preset(c.features);
    c.fps = std::stod(get("freemo.fps"));
    c.frames_per_chunk = static_cast<std::size_t>(std::stoul(get("freemo.frames_per_chunk")));
  } catch (const format_error&) {
    throw;
  } catch (const std::exception& e) {
    throw format_error(where + ": bad model metadata (" + e.what() + ")");
  }
  if (!(c.fps > 0) || c.frames_per_chunk == 0) throw format_error(where + ": bad fps or frames_per_chunk in metadata");
  if (auto it = ckpt.metadata.find("freemo.latent"); it != ckpt.metadata.end()) {
    if (it->second != "off" && it->second != "on")
      throw format_error(where + ": bad 'freemo.latent' in metadata ('" + it->second + "'; on or off)");
    c.latent = it->second == "on";
  }
  if (auto it = ckpt.metadata.find("freemo.absent_points"); it != ckpt.metadata.end()) {
    const std::string& list = it->second;
    std::size_t pos = 0;
    while (pos <= list.size()) {
      const std::size_t comma = std::min(list.find(',', pos), list.size());
      const std::string item = list.substr(pos, comma - pos);
      const bool digits = !item.empty() && item.size() < 10 &&
                          std::all_of(item.begin(), item.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
      if (!digits || (!c.absent_points.empty() && std::stoul(item) <= c.absent_points.back()))
        throw format_error(where + ": bad 'freemo.absent_points' in metadata ('" + list +
                           "'; ascending point indices separated by commas)");
      c.absent_points.push_back(std::stoul(item));
      pos = comma + 1;
    }
  }
  c.stats = motion::norm_stats_from_checkpoint<T>(ckpt, "norm_stats.", where);
  const io::StoredTensor* mp = nullptr;
  for (const auto& t : ckpt.tensors)
    if (t.name == "freemo.mean_pose") mp = &t;
  if (!mp) throw format_error(where + ": not a trained FreeMo model (no 'freemo.mean_pose')");
  if (mp->size() != c.stats.dims() || mp->scalar != io::scalar_type_of<T>())
    throw format_error(where + ": the mean pose does not match the statistics (size or scalar type)");
  c.mean_pose = Tensor<T>::from_shape({mp->size()});
  mp->copy_to(std::span<T>(c.mean_pose.data(), c.mean_pose.size()));
  if (c.mean_pose.size() != c.stats.dims())
    throw format_error(where + ": the mean pose and the statistics have different sizes");
  if (!c.absent_points.empty() && 2 * c.absent_points.back() + 1 >= c.stats.dims())
    throw format_error(where + ": 'freemo.absent_points' names point " + std::to_string(c.absent_points.back()) +
                       ", the model has " + std::to_string(c.stats.dims() / 2));
  return c;
}

}  // namespace freemo::model
