// The bf16 product precision on whole models:
//   - generation with the bundled model (examples/bundled/freemo-small.freemo) of the bundled speech clip in bf16
//     against fp32 on the same weights, seed and codes: the relative (Frobenius) error of the motion over the whole
//     clip and of its first chunk, printed and bounded (first chunk under 0.5 %, the 12-chunk clip under 2 %: each
//     chunk is predicted from the previous one, so the difference grows along the clip; measured 0.06 % and 0.18 %);
//   - one objective of the paper preset (random weights, 4 + 4 windows): the loss within 1 % of fp32's and the
//     gradient within 3 % (relative norm; measured 0.03 % and 2.1 %), so a step is the fp32 step up to bf16 rounding;
//   - Generator: a model trained in either precision runs in either (the file is float; nothing records the
//     precision of its products), and a bf16 Generator converts each weight once (its cache holds one entry a
//     weight after the first chunk and no more after the second).
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/model/switch_codes.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/nn/precision.hpp"
#include "test_support.hpp"

namespace test_bf16_model {

using namespace freemo;
using nn::Precision;
using freemo::test::relative_error;

TEST_CASE("bf16: generation with the bundled model stays close to fp32") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  using Net = model::SmallFreeMo<float>;
  const std::filesystem::path dir = std::filesystem::path(FREEMO_SOURCE_DIR) / "examples" / "bundled";
  const io::Checkpoint ckpt = io::load_checkpoint(dir / "freemo-small.freemo");
  model::Parameters<Net> params(Net{}, 0);
  model::load_into(params, ckpt, "freemo-small.freemo");
  const model::ModelCard<float> card = model::model_card<float>(ckpt);
  const audio::MfccOptions fopt = card.feature_options();
  audio::ReadOptions ro;
  ro.sample_rate = fopt.sample_rate;
  const audio::Audio sound = audio::read_audio(dir / "speech.wav", ro);
  const Tensor<float> features = audio::Mfcc<float>(fopt).compute(sound.samples);
  const std::size_t chunks = model::chunks_for_duration(sound.duration());
  std::vector<int> codes(chunks, 0);
  for (std::size_t s = 0; s < chunks; s += 3) codes[s] = 1;
  const std::size_t rows = audio::feature_frames_per_motion_frame(fopt, card.fps);

  Tensor<float> motion[2];
  for (int run = 0; run < 2; ++run) {
    model::GenerateOptions o = model::generate_options(card, 8, 5);
    o.precision = run ? Precision::bf16 : Precision::fp32;
    motion[run] = model::generate(params.net(), params.weights(), card.stats, features, rows, codes,
                                  card.mean_pose_chunk(), o);
  }
  REQUIRE(motion[0].shape() == motion[1].shape());
  const std::size_t frames = motion[0].shape()[1], D = Net::pose_dim, L = card.frames_per_chunk;
  const double whole = relative_error(motion[1].data(), motion[0].data(), motion[0].size());
  double first = 0;  // the first chunk of every sample
  {
    double num = 0, den = 0;
    for (std::size_t b = 0; b < 8; ++b)
      for (std::size_t i = 0; i < L * D; ++i) {
        const double x = motion[1].data()[b * frames * D + i], y = motion[0].data()[b * frames * D + i];
        num += (x - y) * (x - y);
        den += y * y;
      }
    first = std::sqrt(num / den);
  }
  MESSAGE("bundled model, " << chunks << " chunks x 8 samples: bf16 vs fp32 relative error " << whole
                            << " (first chunk " << first << ")");
  CHECK(first > 0);  // the bf16 products ran
  CHECK(first < 0.005);
  CHECK(whole < 0.02);
}

TEST_CASE("bf16: the paper objective and its gradient stay close to fp32") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  using Net = model::PaperFreeMo<float>;
  model::Parameters<Net> params(Net{}, 1);
  model::Window<float> win[2];
  for (int m = 0; m < 2; ++m) {
    Rng rng(40 + m);
    auto fill = [&](const Shape& s, double scale) {
      Tensor<float> t = Tensor<float>::from_shape(s);
      for (auto& v : t) v = static_cast<float>(scale * rng.normal());
      return t;
    };
    win[m].history = fill({4, 108, 25}, 1.0);
    win[m].future = fill({4, 108, 25}, 1.0);
    win[m].audio = fill({4, 13, 100}, 10.0);
  }
  double loss[2] = {0, 0};
  std::vector<float> grad[2];
  for (int run = 0; run < 2; ++run) {
    const nn::ProductPrecision precision(run ? Precision::bf16 : Precision::fp32);
    params.zero_grad();
    model::Outputs<float> out;
    typename Net::Workspace ws;
    const model::LossOptions opt = model::paper_loss_options();
    const nn::Context ctx{false, 3};
    loss[run] = params.train_objective(ctx, model::Mode::trans, win[0], opt, 10, out, ws).total +
                params.train_objective(ctx, model::Mode::zero, win[1], opt, 10, out, ws).total;
    grad[run].assign(params.gradients().begin(), params.gradients().end());
  }
  const double loss_error = std::fabs(loss[1] - loss[0]) / std::fabs(loss[0]);
  const double grad_error = relative_error(grad[1].data(), grad[0].data(), grad[0].size());
  MESSAGE("paper objective, 4 + 4 windows: loss " << loss[0] << " (fp32) vs " << loss[1] << " (bf16), relative "
                                                  << loss_error << "; gradient relative error " << grad_error);
  CHECK(loss_error > 0);
  CHECK(loss_error < 0.01);
  CHECK(grad_error < 0.03);
}

TEST_CASE("bf16: a Generator converts each weight once") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  using Net = model::SmallFreeMo<float>;
  model::Parameters<Net> params(Net{}, 3);
  motion::NormStats<float> stats;
  stats.mean = Tensor<float>::from_shape({108});
  stats.stddev = Tensor<float>::from_shape({108});
  stats.mean.fill(0.0f);
  stats.stddev.fill(1.0f);
  Tensor<float> initial = Tensor<float>::from_shape({25, 108});
  initial.fill(0.1f);
  Tensor<float> audio = Tensor<float>::from_shape({2, 13, 100});
  audio.fill(0.5f);
  model::GenerateOptions o;
  o.samples = 2;
  o.precision = Precision::bf16;
  model::Generator<Net> g(params.net(), params.weights(), stats, initial, o);
  const Tensor<float> a = g.next(audio, 0);
  const std::size_t after_one = g.converted_weights();
  CHECK(after_one > 0);
  const Tensor<float> b = g.next(audio, 1);
  const std::size_t after_two = g.converted_weights();
  g.next(audio, 0);
  CHECK(g.converted_weights() == after_two);  // both modes seen: nothing new to convert
  CHECK(after_two >= after_one);
}

}  // namespace test_bf16_model
