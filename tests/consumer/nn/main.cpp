// Uses only freemo::nn: composes a network and checks its gradients, then takes the paper model's structure at toy
// sizes (the model policies), trains it a few steps on its training objective in both switch modes and round-trips
// it through a checkpoint. Nothing here needs an audio, motion-file or drawing library.
#include <freemo/freemo.hpp>
#include <freemo/model/checkpoint.hpp>
#include <freemo/model/presets.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <iostream>

namespace {

using namespace freemo;

// The paper structure at toy sizes: pose 4, hidden 6, content 3, style 4, latent 3, fc 6, audio 3 x 100, G_r
// channels 4, 5 frames a window.
using Tiny = model::PaperLikeFreeMo<4, 6, 3, 4, 3, 6, 3, 4, 4, 4, 4, 4, 5, float>;

Tensor<float> randn(const Shape& shape, Rng& rng) {
  Tensor<float> t = Tensor<float>::from_shape(shape);
  for (auto& v : t) v = static_cast<float>(rng.normal());
  return t;
}

model::Window<float> window(std::size_t batch, Rng& rng) {
  model::Window<float> w;
  w.history = randn({batch, 4, 5}, rng);
  w.future = randn({batch, 4, 5}, rng);
  w.confidence = Tensor<float>::from_shape({batch, 4, 5});
  std::fill(w.confidence.begin(), w.confidence.end(), 1.0f);
  w.audio = randn({batch, 3, 100}, rng);
  w.noise = randn({batch, 3}, rng);
  return w;
}

}  // namespace

int main() {
  using Net = nn::Sequential<nn::Conv1d<2, 4, 3, 1, 1, nn::PadMode::reflect, double>, nn::Tanh<double>,
                             nn::LayerNorm<6, double>>;
  const auto grads = nn::gradcheck(Net{}, {2, 2, 6});
  std::cout << "freemo " << freemo::version_string << ": " << grads << "\n";

  model::Parameters<Tiny> net(Tiny{}, 1);
  Rng rng(7);
  const model::Window<float> in = window(2, rng);
  const model::LossOptions opt = model::paper_loss_options();
  optim::Adam<float> adam({.lr = 1e-2});
  Tiny::Workspace ws;
  model::Outputs<float> out;
  auto total = [&](model::Mode mode) {
    return net.net().objective(nn::Context{}, net.weights(), mode, in, opt, 0, nullptr, out, ws).total;
  };
  const double before = total(model::Mode::trans) + total(model::Mode::zero);
  for (std::uint64_t step = 1; step <= 30; ++step) {
    net.zero_grad();
    const nn::Context ctx{true, step};
    net.train_objective(ctx, model::Mode::trans, in, opt, 0, out, ws);
    net.train_objective(ctx, model::Mode::zero, in, opt, 0, out, ws);
    adam.step(net);
  }
  const double after = total(model::Mode::trans) + total(model::Mode::zero);
  std::cout << "paper-structured model, " << Tiny::parameter_count << " parameters: objective " << before << " -> "
            << after << " in 30 Adam steps\n";

  model::Parameters<Tiny> copy(Tiny{}, 2);
  const auto path = std::filesystem::temp_directory_path() / "freemo-consumer-nn.freemo";
  model::save(net, path);
  model::load(copy, path);
  std::filesystem::remove(path);
  const bool same = std::ranges::equal(net.parameters(), copy.parameters());
  std::cout << "checkpoint round trip: " << (same ? "identical" : "DIFFERENT") << "\n";
  return grads && std::isfinite(after) && after < before && same ? 0 : 1;
}
