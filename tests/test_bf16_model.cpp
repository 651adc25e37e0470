// The bf16 product precision on whole models:
//   - generation with the bundled model (examples/bundled/freemo-small.freemo) of the bundled speech clip in bf16
//     against fp32 on the same weights, seed and codes: the relative (Frobenius) error of the motion over the whole
//     clip and of its first chunk, printed and bounded (first chunk under 0.5 %, the 12-chunk clip under 2 %: each
//     chunk is predicted from the previous one, so the difference grows along the clip; measured 0.06 % and 0.18 %);
//   - one objective of the paper preset (random weights, 4 + 4 windows): the loss within 1 % of fp32's and the
//     gradient within 3 % (relative norm), so a step is the fp32 step up to bf16 rounding, both with the default
//     forwards kept in fp32 (measured 2e-8 and 0.39 %) and with every product in bf16 (0.03 % and 2.1 %);
//   - Window::fp32_forward: the forwards it names run in fp32 bit for bit, the others in bf16;
//   - Generator: a model trained in either precision runs in either (the file is float; nothing records the
//     precision of its products), and a bf16 Generator converts each weight once (its cache holds one entry a
//     weight after the first chunk and no more after the second).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/fp32_parts.hpp"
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
  // Runs: fp32, bf16 with the default forwards kept in fp32, bf16 throughout.
  double loss[3] = {0, 0, 0};
  std::vector<float> grad[3];
  for (int run = 0; run < 3; ++run) {
    const nn::ProductPrecision precision(run ? Precision::bf16 : Precision::fp32);
    for (auto& w : win) w.fp32_forward = run == 2 ? model::Fp32Parts{} : model::default_fp32_forward;
    params.zero_grad();
    model::Outputs<float> out;
    typename Net::Workspace ws;
    const model::LossOptions opt = model::paper_loss_options();
    const nn::Context ctx{false, 3};
    loss[run] = params.train_objective(ctx, model::Mode::trans, win[0], opt, 10, out, ws).total +
                params.train_objective(ctx, model::Mode::zero, win[1], opt, 10, out, ws).total;
    grad[run].assign(params.gradients().begin(), params.gradients().end());
  }
  for (int run = 1; run < 3; ++run) {
    const double loss_error = std::fabs(loss[run] - loss[0]) / std::fabs(loss[0]);
    const double grad_error = relative_error(grad[run].data(), grad[0].data(), grad[0].size());
    const std::string kept = run == 1 ? "keeping encoder and posterior" : "throughout";
    MESSAGE("paper objective, 4 + 4 windows, bf16 " << kept
                                                    << ": loss " << loss[0] << " (fp32) vs " << loss[run]
                                                    << ", relative " << loss_error << "; gradient relative error "
                                                    << grad_error);
    CHECK(loss_error > 0);
    CHECK(loss_error < 0.01);
    CHECK(grad_error > 0);
    CHECK(grad_error < 0.03);
  }
}

TEST_CASE("Fp32Parts: names and parse agree on every set; unknown names are refused with the list") {
  using model::Fp32Parts;
  using model::ModelPart;
  CHECK(model::default_fp32_forward.names() == "encoder,posterior");
  CHECK(Fp32Parts{}.names() == "none");
  CHECK(Fp32Parts::parse("none").empty());
  for (unsigned bits = 0; bits < 32; ++bits) {
    std::string text;  // the names in reverse order: parse takes any order
    for (unsigned i = 5; i-- > 0;)
      if ((bits >> i) & 1u) text += (text.empty() ? "" : ",") + std::string(model::part_names[i]);
    const Fp32Parts set = Fp32Parts::parse(bits ? text : "none");
    CAPTURE(text);
    for (unsigned i = 0; i < 5; ++i) CHECK(set.contains(static_cast<ModelPart>(i)) == (((bits >> i) & 1u) != 0));
    CHECK(Fp32Parts::parse(set.names()) == set);
  }
  CHECK(Fp32Parts::parse("posterior,encoder") == model::default_fp32_forward);  // any order
  for (const char* bad : {"", "encoder,", ",encoder", "encoders", "Encoder", "encoder,,posterior", "all"}) {
    CAPTURE(bad);
    CHECK_THROWS_WITH_AS(Fp32Parts::parse(bad), doctest::Contains("is not a part (encoder, posterior"), value_error);
  }
}

TEST_CASE("bf16: the forwards Window::fp32_forward names run in fp32, bit for bit, and the others in bf16") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  using Net = model::SmallFreeMo<float>;
  using model::Fp32Parts;
  using model::ModelPart;
  model::Parameters<Net> params(Net{}, 5);
  model::Window<float> win;
  Rng rng(17);
  auto fill = [&](const Shape& s, double scale) {
    Tensor<float> t = Tensor<float>::from_shape(s);
    for (auto& v : t) v = static_cast<float>(scale * rng.normal());
    return t;
  };
  win.history = fill({3, 108, 25}, 1.0);
  win.future = fill({3, 108, 25}, 1.0);
  win.audio = fill({3, 13, 100}, 10.0);
  win.noise = fill({3, Net::latent_dim}, 1.0);
  const auto same = [](const Tensor<float>& a, const Tensor<float>& b) {
    return a.shape() == b.shape() && std::equal(a.begin(), a.end(), b.begin());
  };
  for (const model::Mode mode : {model::Mode::trans, model::Mode::zero}) {
    CAPTURE(static_cast<int>(mode));
    typename Net::Workspace ws;
    auto run = [&](Precision p, Fp32Parts keep) {
      const nn::ProductPrecision precision(p);
      model::Window<float> w = win;
      w.fp32_forward = keep;
      model::Outputs<float> out;
      params.net().forward_pass(nn::Context{}, params.weights(), mode, w, out, ws);
      return out;
    };
    const model::Outputs<float> fp32 = run(Precision::fp32, {});
    // fp32 threads: the selection changes nothing.
    CHECK(same(run(Precision::fp32, model::default_fp32_forward).prediction, fp32.prediction));
    // The default under bf16: tau's encodings and the posterior exactly as in fp32, the decoder in bf16.
    const model::Outputs<float> kept = run(Precision::bf16, model::default_fp32_forward);
    CHECK(same(kept.e_history, fp32.e_history));
    CHECK(same(kept.e_future, fp32.e_future));
    CHECK(same(kept.mu, fp32.mu));
    CHECK(same(kept.logvar, fp32.logvar));
    CHECK_FALSE(same(kept.pose_prediction, fp32.pose_prediction));
    CHECK_FALSE(same(kept.recon_history, fp32.recon_history));
    // None kept: everything in bf16, so the encodings and mu move too.
    const model::Outputs<float> none = run(Precision::bf16, {});
    CHECK_FALSE(same(none.e_history, fp32.e_history));
    CHECK_FALSE(same(none.mu, fp32.mu));
    // Every part kept: the whole forward is the fp32 one.
    const Fp32Parts all{ModelPart::encoder, ModelPart::posterior, ModelPart::latent_decoder, ModelPart::decoder,
                        ModelPart::rhythm};
    const model::Outputs<float> whole = run(Precision::bf16, all);
    CHECK(same(whole.prediction, fp32.prediction));
    CHECK(same(whole.recon_history, fp32.recon_history));
    CHECK(same(whole.recon_future, fp32.recon_future));
    // Only the rhythm branch kept (c = 0 windows): its output as in fp32, the pose branch's not.
    const model::Outputs<float> rhythm = run(Precision::bf16, {ModelPart::rhythm});
    if (mode == model::Mode::zero) CHECK(same(rhythm.rhythm, fp32.rhythm));
    CHECK_FALSE(same(rhythm.pose_prediction, fp32.pose_prediction));
  }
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
