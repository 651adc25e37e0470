// The checks every extension program runs on the model it composes, with the kit's own tools:
//   gradients   model::check_objective_gradient on the whole objective, both modes, in double precision
//   training    model::Trainer on a small dataset: the loss on fixed training windows falls
//   generation  model::Generator over the dataset's speech: finite motion of the right shape, in both modes
// Each prints one line; `Checks::finish` prints "extension <name>: all checks passed" (what the CTest test looks for)
// and returns the program's exit status.
#pragma once

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "freemo/model/generate.hpp"
#include "freemo/model/gradcheck.hpp"
#include "freemo/model/train.hpp"
#include "freemo/motion/dataset.hpp"

namespace extension {

namespace fm = freemo::model;

struct Checks {
  std::string name;
  int failed = 0;

  void expect(bool ok, const std::string& what) {
    std::printf("%s %s\n", ok ? "ok:  " : "FAIL:", what.c_str());
    if (!ok) ++failed;
  }
  int finish() const {
    if (failed) {
      std::printf("extension %s: %d check(s) failed\n", name.c_str(), failed);
      return 1;
    }
    std::printf("extension %s: all checks passed\n", name.c_str());
    return 0;
  }
};

/// A batch of random windows for a model of pose_dim P, audio_dim A: chunks of `steps` frames, `audio_rows`
/// feature rows, reparameterisation noise of `latent` dims.
template <class T>
fm::Window<T> random_window(std::size_t batch, std::size_t P, std::size_t A, std::size_t steps, std::size_t audio_rows,
                            std::size_t latent, freemo::Rng& rng) {
  auto randn = [&](const freemo::Shape& s) {
    freemo::Tensor<T> t = freemo::Tensor<T>::from_shape(s);
    for (auto& v : t) v = static_cast<T>(rng.normal());
    return t;
  };
  fm::Window<T> w;
  w.history = randn({batch, P, steps});
  w.future = randn({batch, P, steps});
  w.audio = randn({batch, A, audio_rows});
  w.noise = randn({batch, latent});
  return w;
}

/// The whole objective's gradient in both modes, for the model composed in double precision.
template <class NetD>
void check_gradients(Checks& checks, std::size_t steps, std::size_t audio_rows,
                     const fm::LossOptions& loss = fm::paper_loss_options()) {
  fm::Parameters<NetD> model(NetD{}, 3);
  freemo::Rng rng(11);
  for (auto& p : model.parameters()) p += 0.1 * rng.normal();
  const fm::Window<double> in =
      random_window<double>(3, NetD::pose_dim, NetD::audio_dim, steps, audio_rows, NetD::latent_dim, rng);
  fm::LossOptions opt = loss;
  opt.kl_tolerance = 0.0;  // the KL gate open, so the divergence's gradient is checked too
  for (const fm::Mode mode : {fm::Mode::trans, fm::Mode::zero}) {
    freemo::nn::GradcheckOptions go;
    go.rtol = 1e-5;
    go.atol = 1e-7;  // central-difference noise: about 1e-16 |L| / h with |L| near 100
    const auto r = fm::check_objective_gradient(model, mode, in, opt, 20000, freemo::nn::Context{true, 99}, 6, go);
    std::ostringstream detail;
    detail << r;
    std::printf("      %s\n", detail.str().c_str());
    checks.expect(r.passed && r.checked > 0, std::string("objective gradient, ") +
                                                 (mode == fm::Mode::trans ? "c = 1" : "c = 0") + " (" +
                                                 std::to_string(r.checked) + " parameters, central differences)");
  }
}

/// The dataset the extensions train on (the kit's fixture by default; the first program argument names another).
inline freemo::motion::Dataset<float> load_dataset(int argc, char** argv) {
  if (argc < 2) throw freemo::value_error("usage: <program> MANIFEST (a dataset manifest to train on)");
  freemo::motion::DatasetOptions o;
  o.features = freemo::audio::MfccOptions::psf_paper();
  return freemo::motion::Dataset<float>::load(freemo::motion::load_manifest(argv[1]), o);
}

/// Small-run training options: batch 4 of each mode, seed 5, one thread.
inline fm::TrainOptions small_run() {
  fm::TrainOptions o;
  o.batch = 4;
  o.seed = 5;
  o.lr = 1e-3;
  o.lr_step = 0;
  return o;
}

/// The weighted total objective of both modes on fixed training windows (the first 8 of each label), evaluation
/// mode, fixed noise and fixed loss weights: a measure of the fit that neither the batch order nor the annealed
/// weights move.
template <class Net>
double fixed_batch_loss(const fm::Parameters<Net>& model, const freemo::motion::Dataset<float>& data) {
  double total = 0;
  for (const int label : {1, 0}) {
    const auto refs = data.windows(freemo::motion::Split::train, label);
    freemo::motion::Batch<float> batch;
    data.fill(refs.subspan(0, std::min<std::size_t>(8, refs.size())), batch);
    fm::Window<float> in{batch.pre_poses, batch.poses, batch.conf, batch.audio, {}};
    in.history_confidence = batch.pre_conf;
    freemo::Rng rng(3);
    in.noise = freemo::nn::standard_normal<float>({batch.size(), Net::latent_dim}, rng);
    fm::Outputs<float> out;
    typename Net::Workspace ws;
    total += model.net()
                 .objective(freemo::nn::Context{}, model.weights(), label ? fm::Mode::trans : fm::Mode::zero, in,
                            fm::paper_loss_options(), 100000, nullptr, out, ws)
                 .total;
  }
  return total;
}

/// `steps` training steps with `trainer` over `model`; the fixed-batch loss must fall. Returns {before, after}.
template <class Trainer, class Net>
std::pair<double, double> check_training(Checks& checks, Trainer& trainer, const fm::Parameters<Net>& model,
                                         const freemo::motion::Dataset<float>& data, std::uint64_t steps) {
  const double before = fixed_batch_loss(model, data);
  bool finite = true;
  for (std::uint64_t i = 0; i < steps && finite; ++i) finite = std::isfinite(trainer.step().total);
  const double after = fixed_batch_loss(model, data);
  checks.expect(finite && after < before, "training: loss on fixed training windows " + std::to_string(before) +
                                              " -> " + std::to_string(after) + " after " + std::to_string(steps) +
                                              " steps");
  return {before, after};
}

/// Generation over the first clip's speech with alternating codes: finite motion, (samples, n T, D).
template <class Net>
void check_generation(Checks& checks, const fm::Parameters<Net>& model, const freemo::motion::Dataset<float>& data) {
  const auto& stats = data.stats();
  const freemo::Tensor<float> initial = [&] {
    const freemo::Tensor<float> m = freemo::motion::mean_frame(data);
    freemo::Tensor<float> c = freemo::Tensor<float>::from_shape({25, Net::pose_dim});
    for (std::size_t t = 0; t < 25; ++t)
      for (std::size_t d = 0; d < Net::pose_dim; ++d) c(t, d) = m(d);
    return c;
  }();
  const std::size_t chunks = 4;
  fm::GenerateOptions opt;
  opt.samples = 3;
  opt.seed = 7;
  const std::vector<int> codes{1, 0, 1, 0};
  const freemo::Tensor<float>& features = data.clips().front().features;
  const freemo::Tensor<float> motion =
      fm::generate(model.net(), model.weights(), stats, features, 4, codes, initial, opt);
  bool finite = true;
  for (float v : motion) finite = finite && std::isfinite(v);
  const bool shape = motion.shape() == freemo::Shape{3, chunks * 25, Net::pose_dim};
  checks.expect(finite && shape, "generation: " + freemo::shape_string(motion.shape()) + ", finite in both modes");
}

}  // namespace extension
