// A first network trained end to end with the kit: a small 1-D convolutional net learns to map a noisy "audio"
// envelope to a smooth "motion" curve — the shape of FreeMo's rhythmic branch, at toy size. It shows composing
// layers, a training step (forward, loss, backward, clipping, Adam, learning-rate decay), and a checkpoint that a
// fresh model loads to give bitwise the same output.
//
//   build/bin/fit_rhythm [steps] [checkpoint path]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "freemo/io/checkpoint.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/loss.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"
#include "freemo/optim/schedule.hpp"

using namespace freemo;
using nn::PadMode;

// (batch, 1 channel, 64 samples) -> (batch, 1 channel, 64 samples); reflect padding keeps the length.
using Net = nn::Sequential<nn::Conv1d<1, 16, 7, 1, 3, PadMode::reflect>, nn::LeakyReLU<>,
                           nn::Conv1d<16, 16, 7, 1, 3, PadMode::reflect>, nn::LeakyReLU<>,
                           nn::Conv1d<16, 1, 7, 1, 3, PadMode::reflect>>;

constexpr std::size_t batch = 32, length = 64;

/// Inputs are random-phase sine bursts plus noise; targets are the clean, delayed-by-two-samples bursts.
void make_batch(Rng& rng, Tensor<float>& x, Tensor<float>& target) {
  x = Tensor<float>::from_shape({batch, 1, length});
  target = Tensor<float>::from_shape({batch, 1, length});
  for (std::size_t b = 0; b < batch; ++b) {
    const double phase = rng.uniform(0, 6.283), freq = rng.uniform(0.15, 0.4);
    for (std::size_t t = 0; t < length; ++t) {
      const auto clean = [&](double u) { return std::sin(freq * u + phase); };
      x(b, 0, t) = static_cast<float>(clean(double(t)) + 0.3 * rng.normal());
      target(b, 0, t) = static_cast<float>(clean(double(t) - 2.0));
    }
  }
}

int main(int argc, char** argv) {
  const int steps = argc > 1 ? std::atoi(argv[1]) : 300;
  const std::filesystem::path checkpoint =
      argc > 2 ? std::filesystem::path(argv[2]) : std::filesystem::temp_directory_path() / "fit_rhythm.freemo";

  nn::Model<Net> model(Net{nn::Conv1d<1, 16, 7, 1, 3, PadMode::reflect>{}, nn::LeakyReLU<>{0.2f},
                           nn::Conv1d<16, 16, 7, 1, 3, PadMode::reflect>{}, nn::LeakyReLU<>{0.2f},
                           nn::Conv1d<16, 1, 7, 1, 3, PadMode::reflect>{}},
                       /*seed=*/1);
  optim::Adam<float> adam({.lr = 3e-3});
  optim::StepLR decay(adam, /*step_size=*/100, /*gamma=*/0.5);
  nn::workspace_t<Net> ws;
  Tensor<float> x, target, y, grad_y;
  Rng data(7);
  std::printf("%s: %zu parameters\n", nn::Model<Net>::type_name().c_str(), model.parameters().size());

  float first = 0, last = 0;
  for (int step = 1; step <= steps; ++step) {
    make_batch(data, x, target);
    model.train_forward({.training = true, .seed = static_cast<std::uint64_t>(step)}, x, y, ws);
    const float loss = nn::mse_loss(y, target, &grad_y);
    model.zero_grad();
    model.backward(x, y, grad_y, nullptr, ws);
    const double norm = optim::clip_grad_norm(model.gradients(), 5.0);
    adam.step(model);
    decay.step(adam);
    if (step == 1) first = loss;
    last = loss;
    if (step == 1 || step % 50 == 0)
      std::printf("step %4d  loss %.5f  grad norm %.3f  lr %.2e\n", step, loss, norm, adam.lr());
  }

  io::save(model, checkpoint);
  nn::Model<Net> restored(model.net(), /*seed=*/999);  // different initial weights...
  io::load(restored, checkpoint);                       // ...replaced by the checkpoint's
  Tensor<float> y_restored;
  nn::workspace_t<Net> ws2;
  model.forward({}, x, y, ws);
  restored.forward({}, x, y_restored, ws2);
  const bool same = y == y_restored;
  std::printf("checkpoint %s: restored model output %s\n", checkpoint.string().c_str(),
              same ? "identical" : "DIFFERENT");
  std::printf("loss %.5f -> %.5f\n", first, last);
  return same && last < 0.25f * first ? EXIT_SUCCESS : EXIT_FAILURE;
}
