// FGD, Fréchet Gesture Distance (Yoon et al. 2020, "Speech gesture generation from the trimodal context";
// ai4r/Gesture-Generation-from-Trimodal-Context): the Fréchet distance (frechet.hpp) between real and generated
// motion windows in the feature space of a motion autoencoder trained in the kit. FreeMo itself reports no FGD; FGD
// numbers are only comparable under one encoder checkpoint, window length and pose representation, so the kit fixes
// them (docs/evaluation.md "FGD protocol"):
//
//   input     windows of Frames = 25 frames (1 s at 25 fps) x Dims = 108 (FreeMo-54, all points), standardised per
//             coordinate with the real training windows' statistics (window_input.hpp)
//   encoder   Linear(Frames*Dims, Hidden = 64) - LeakyReLU(0.01) - Linear(Hidden, Features = 32): the features
//   decoder   Linear(Features, Hidden) - LeakyReLU(0.01) - Linear(Hidden, Frames*Dims)
//   training  mean-squared reconstruction error, Adam (lr 1e-3, PyTorch defaults otherwise), 400 steps of 32
//             windows drawn with replacement by freemo::Rng(seed), weights initialised from seed (encoder) and
//             seed + 1 (decoder); seed 1. Deterministic: the same real windows and seed give the same checkpoint.
//   checkpoint the encoder as the model (type name FgdEncoder::type_name()), the decoder's parameters as extra
//             tensors "decoder.<name>", the input statistics, and metadata protocol = "freemo-fgd-v1", seed, steps,
//             windows, final_loss.
//
// Other sizes are template arguments (tests use small ones); FgdAutoencoder<> is the protocol's. A trained encoder is
// const and may be used from several threads: each call has its own workspace.
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/frechet.hpp"
#include "freemo/eval/window_input.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/optim/adam.hpp"

namespace freemo::eval {

inline constexpr const char* fgd_protocol_name = "freemo-fgd-v1";

struct FgdTrainOptions {
  std::size_t steps = 400;  ///< Adam steps
  std::size_t batch = 32;   ///< windows per step, drawn with replacement
  double lr = 1e-3;
  std::uint64_t seed = 1;
  void validate() const {
    if (steps < 1 || batch < 1) throw value_error("freemo::eval::FgdTrainOptions: steps and batch must be >= 1");
    if (!(lr > 0)) throw value_error("freemo::eval::FgdTrainOptions: lr must be > 0");
  }
};

template <std::size_t Frames = 25, std::size_t Dims = 108, std::size_t Hidden = 64, std::size_t Features = 32,
          class T = float>
class FgdAutoencoder {
 public:
  static constexpr std::size_t frames = Frames, dims = Dims, features_dim = Features, input_size = Frames * Dims;
  using EncoderNet = nn::Sequential<nn::Linear<input_size, Hidden, T>, nn::LeakyReLU<T>, nn::Linear<Hidden, Features, T>>;
  using DecoderNet = nn::Sequential<nn::Linear<Features, Hidden, T>, nn::LeakyReLU<T>, nn::Linear<Hidden, input_size, T>>;

  /// Trains on real windows (N, Frames, Dims), N >= 2, by the protocol at the top of this file.
  static FgdAutoencoder train(const Tensor<T>& real, const FgdTrainOptions& o = {}) {
    o.validate();
    require_windows("freemo::eval::FgdAutoencoder::train", "real windows", real, Frames, Dims, 2);
    FgdAutoencoder ae(WindowStats::of(real), o.seed);
    optim::Adam<T> adam_enc({.lr = o.lr}), adam_dec({.lr = o.lr});
    typename nn::Model<EncoderNet>::workspace_type wse;
    typename nn::Model<DecoderNet>::workspace_type wsd;
    Tensor<T> h, y, gy, gh;
    Rng rng(o.seed);
    for (std::size_t step = 1; step <= o.steps; ++step) {
      const auto rows = draw_indices(rng, real.shape()[0], o.batch);
      const Tensor<T> x = standardized_batch(real, rows, ae.stats_);
      ae.enc_.train_forward({.training = true, .seed = step}, x, h, wse);
      ae.dec_.train_forward({.training = true, .seed = step}, h, y, wsd);
      ae.final_loss_ = double(nn::mse_loss(y, x, &gy));
      ae.enc_.zero_grad();
      ae.dec_.zero_grad();
      ae.dec_.backward(h, y, gy, &gh, wsd);
      ae.enc_.backward(x, h, gh, nullptr, wse);
      adam_dec.step(ae.dec_);
      adam_enc.step(ae.enc_);
    }
    ae.seed_ = o.seed;
    ae.steps_ = o.steps;
    ae.windows_ = real.shape()[0];
    return ae;
  }

  static std::string type_name() { return nn::Model<EncoderNet>::type_name(); }

  /// Encoder features of windows (N, Frames, Dims): (N, Features).
  Tensor<T> features(const Tensor<T>& windows) const {
    require_windows("freemo::eval::FgdAutoencoder::features", "windows", windows, Frames, Dims);
    std::vector<std::size_t> rows(windows.shape()[0]);
    for (std::size_t i = 0; i < rows.size(); ++i) rows[i] = i;
    typename nn::Model<EncoderNet>::workspace_type ws;
    Tensor<T> h;
    enc_.forward({}, standardized_batch(windows, rows, stats_), h, ws);
    return h;
  }

  /// Reconstruction of windows (N, Frames, Dims), in the windows' units (a check that the autoencoder learnt).
  Tensor<T> reconstruct(const Tensor<T>& windows) const {
    const Tensor<T> h = features(windows);
    typename nn::Model<DecoderNet>::workspace_type ws;
    Tensor<T> y;
    dec_.forward({}, h, y, ws);
    y.reshape({windows.shape()[0], Frames, Dims});
    for (std::size_t i = 0; i < y.size(); ++i)
      y.data()[i] = static_cast<T>(double(y.data()[i]) * stats_.std[i % Dims] + stats_.mean[i % Dims]);
    return y;
  }

  /// FGD between real and generated windows (each (N, Frames, Dims), N >= 2).
  double fgd(const Tensor<T>& real, const Tensor<T>& generated) const {
    require_windows("freemo::eval::fgd", "real windows", real, Frames, Dims, 2);
    require_windows("freemo::eval::fgd", "generated windows", generated, Frames, Dims, 2);
    return frechet_distance(features(real), features(generated));
  }

  double final_loss() const { return final_loss_; }  ///< the last training step's loss (standardised units)
  const WindowStats& input_stats() const { return stats_; }
  const nn::Model<EncoderNet>& encoder() const { return enc_; }

  void save(const std::filesystem::path& path) const {
    std::vector<io::StoredTensor> extra;
    stats_.to_checkpoint(extra);
    for (const auto& info : dec_.table().parameters)
      extra.push_back(io::StoredTensor::from("decoder." + info.name, io::TensorKind::extra, info.shape,
                                             dec_.parameters().subspan(info.offset, info.size())));
    extra.push_back(io::StoredTensor::scalar_value("train.final_loss", final_loss_));
    io::save(enc_, path,
             {{"protocol", fgd_protocol_name}, {"seed", std::to_string(seed_)}, {"steps", std::to_string(steps_)},
              {"windows", std::to_string(windows_)}, {"final_loss", std::to_string(final_loss_)}},
             std::move(extra));
  }

  /// Loads a checkpoint saved by save(): the model type must match (format_error otherwise, naming the file).
  static FgdAutoencoder load(const std::filesystem::path& path) {
    const io::Checkpoint ckpt = io::load_checkpoint(path);
    FgdAutoencoder ae(WindowStats::from_checkpoint(ckpt, Dims, path.string()), 0);
    io::load_into(ae.enc_, ckpt, path.string());
    for (const auto& info : ae.dec_.table().parameters) {
      const io::StoredTensor* t = ckpt.find("decoder." + info.name);
      if (!t || t->shape != info.shape || t->scalar != io::scalar_type_of<T>())
        throw format_error("checkpoint '" + path.string() + "': decoder tensor 'decoder." + info.name +
                           "' is missing or has the wrong shape or type");
      t->copy_to(ae.dec_.parameters().subspan(info.offset, info.size()));
    }
    auto meta = [&](const char* k) {
      const auto it = ckpt.metadata.find(k);
      return it == ckpt.metadata.end() ? std::string() : it->second;
    };
    auto count = [&](const char* k) -> std::uint64_t {
      const std::string s = meta(k);
      if (s.empty()) return 0;
      std::size_t used = 0;
      unsigned long long v = 0;
      try {
        v = std::stoull(s, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != s.size())
        throw format_error("checkpoint '" + path.string() + "': metadata " + k + " = '" + s + "' is not a count");
      return v;
    };
    ae.seed_ = count("seed");
    ae.steps_ = count("steps");
    ae.windows_ = count("windows");
    if (const io::StoredTensor* t = ckpt.find("train.final_loss"); t && t->scalar == io::ScalarType::float64 && t->size() == 1)
      ae.final_loss_ = t->values<double>()[0];
    return ae;
  }

  std::uint64_t seed() const { return seed_; }
  std::size_t steps() const { return steps_; }

 private:
  FgdAutoencoder(WindowStats stats, std::uint64_t seed)
      : enc_(EncoderNet{}, seed), dec_(DecoderNet{}, seed + 1), stats_(std::move(stats)) {}

  nn::Model<EncoderNet> enc_;
  nn::Model<DecoderNet> dec_;
  WindowStats stats_;
  double final_loss_ = 0;
  std::uint64_t seed_ = 0;
  std::size_t steps_ = 0, windows_ = 0;
};

}  // namespace freemo::eval
