// The FreeMo model built from the paper policies: composition (flat, non-polymorphic, one parameter buffer with unique
// contiguous names, the paper's parameter count), the gradient of the WHOLE training objective in both modes against
// central differences in double on a tiny configuration (every parameter tensor sampled, training mode so Dropout
// masks are exercised), the loss terms against hand computations, const use from several threads, and shape errors.
#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <span>
#include <thread>
#include <type_traits>
#include <vector>

#include "freemo/model/gradcheck.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/gradcheck.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_model_gradients {

using namespace freemo;
using namespace freemo::model;

namespace {

// The paper structure at tiny sizes: P 4, H 6, content 3, style 4, latent 3, fc 6, audio 3 x 100, G_r channels 4.
template <class T>
using Tiny = PaperLikeFreeMo<4, 6, 3, 4, 3, 6, 3, 4, 4, 4, 4, 4, 5, T>;

template <class T>
Tensor<T> randn(const Shape& s, Rng& rng, double scale = 1.0) {
  Tensor<T> t = Tensor<T>::from_shape(s);
  for (auto& v : t) v = static_cast<T>(scale * rng.normal());
  return t;
}

template <class T>
Window<T> tiny_window(std::size_t B, Rng& rng) {
  Window<T> w;
  w.history = randn<T>({B, 4, 5}, rng);
  w.future = randn<T>({B, 4, 5}, rng);
  w.confidence = Tensor<T>::from_shape({B, 4, 5});
  for (auto& v : w.confidence) v = static_cast<T>(rng.uniform01() < 0.2 ? 0.0 : 0.5);
  w.audio = randn<T>({B, 3, 100}, rng);
  w.noise = randn<T>({B, 3}, rng);
  return w;
}

void check_objective_gradient(Mode mode, ZeroLatentLoss form, bool latent = true) {
  using Net = Tiny<double>;
  Parameters<Net> model(Net{}, 3);
  Rng rng(11);
  for (auto& p : model.parameters()) p += 0.2 * rng.normal();
  Window<double> in = tiny_window<double>(3, rng);
  in.latent = latent;
  LossOptions opt;
  opt.zero_latent_form = form;
  opt.kl_tolerance = 0.0;
  const std::uint64_t step = 20000;  // annealed weights well away from their start values
  const nn::Context ctx{true, 99};   // training mode: Dropout(0.2) in G_r with the same masks every call
  Outputs<double> out;
  Net::Workspace ws;
  model.zero_grad();
  const LossTerms L = model.train_objective(ctx, mode, in, opt, step, out, ws);
  REQUIRE(std::isfinite(L.total));
  CHECK(L.rec > 0);
  CHECK(L.reg > 0);
  CHECK(L.velocity > 0);
  CHECK(L.vae > 0);
  if (!latent) {
    // The model without its VAE: z = 0, no L_vae, so the posterior encoder gets no gradient at all.
    CHECK(L.w_vae == 0);
    for (double v : out.z) CHECK(v == 0);
    std::size_t posterior = 0;
    for (const auto& info : model.table().parameters)
      if (info.name.find("posterior.") != std::string::npos)
        for (std::size_t i = 0; i < info.size(); ++i, ++posterior) REQUIRE(model.gradients()[info.offset + i] == 0);
    CHECK(posterior > 0);
  }
  if (mode == Mode::zero) {
    CHECK(L.rhythm > 0);
  } else {
    CHECK(L.rhythm == 0);
  }

  // Up to 6 elements of every parameter tensor, by central differences of the whole objective.
  nn::GradcheckOptions go;
  go.step = 1e-6;
  go.rtol = 1e-5;
  go.atol = 1e-8;
  go.seed = 5;
  const auto res = freemo::model::check_objective_gradient(model, mode, in, opt, step, ctx, 6, go);
  INFO(res);
  CHECK(res.passed);
  CHECK(res.checked >= 6 * 20);
}

}  // namespace

TEST_CASE("model: composition is flat, non-polymorphic, with one named contiguous buffer") {
  using Net = PaperFreeMo<float>;
  static_assert(!std::is_polymorphic_v<Net>);
  static_assert(!std::is_polymorphic_v<decltype(Net::pose)>);
  static_assert(!std::is_polymorphic_v<decltype(Net::rhythm)>);
  static_assert(MotionEncoder<Net::Enc> && PosteriorEncoder<Net::Post> && LatentDecoder<Net::LatDec> &&
                MotionDecoder<Net::Dec> && RhythmGenerator<Net::Gr>);
  static_assert(Prior<StandardNormalPrior<512, float>>);
  // The official paper module (Oct-2021 release 5641b54, nets/Core.py) has 21,790,424 parameters; by hand: f_enc
  // 5,695,488, h_enc 2,628,608, h_dec 5,977,600, f_dec 6,410,348, G_r 1,078,380.
  static_assert(Net::parameter_count == 21790424);
  Parameters<SmallFreeMo<float>> small(SmallFreeMo<float>{}, 1);
  std::set<std::string> names;
  std::size_t next = 0;
  for (const auto& i : small.table().parameters) {
    CHECK(names.insert(i.name).second);
    CHECK(i.offset == next);
    next += i.size();
  }
  CHECK(next == SmallFreeMo<float>::parameter_count);
  CHECK(names.count("pose.encoder.rnn.weight_ih_l0") == 1);
  CHECK(names.count("pose.latent_decoder.code.0.body.0.weight") == 1);
  CHECK(names.count("rhythm.generator.net.24.bias") == 1);
  CHECK(small.info("pose.decoder.rnn.weight_ih_l0").shape == Shape{4 * 256, 128});
  CHECK_THROWS_AS((void)small.info("nope"), value_error);
}

TEST_CASE("model: whole-objective gradient, trans mode (KL, masked L_rec, reparameterisation)") {
  check_objective_gradient(Mode::trans, ZeroLatentLoss::code_squares);
}
TEST_CASE("model: whole-objective gradient, zero mode with the code's L0") {
  check_objective_gradient(Mode::zero, ZeroLatentLoss::code_squares);
}
TEST_CASE("model: whole-objective gradient, zero mode with the paper's L0") {
  check_objective_gradient(Mode::zero, ZeroLatentLoss::paper_norms);
}

TEST_CASE("model: whole-objective gradient without the VAE (deterministic regression baseline), both modes") {
  check_objective_gradient(Mode::trans, ZeroLatentLoss::code_squares, false);
  check_objective_gradient(Mode::zero, ZeroLatentLoss::code_squares, false);
}

TEST_CASE("model: loss terms against hand computations") {
  // KL of one row mu = (1, 0), logvar = (0, log 2): 0.5 * (1 + 0 + 0) + 0.5 * (2 - 1 - log 2) = 0.5 + 0.5(1 - ln 2).
  Tensor<double> mu = {{1.0, 0.0}}, lv = {{0.0, std::log(2.0)}};
  const double kl = 0.5 * 1.0 + 0.5 * (2.0 - 1.0 - std::log(2.0));
  CHECK(gated_kl(mu, lv, 0.01, nullptr, nullptr) == doctest::Approx(kl).epsilon(1e-12));
  CHECK(gated_kl(mu, lv, kl + 1e-6, nullptr, nullptr) == 0.0);  // gate closed
  CHECK(zero_latent_loss(mu, lv, ZeroLatentLoss::code_squares, nullptr, nullptr) ==
        doctest::Approx(1.0 + std::log(2.0) * std::log(2.0)));
  CHECK(zero_latent_loss(mu, lv, ZeroLatentLoss::paper_norms, nullptr, nullptr) ==
        doctest::Approx(1.0 + std::log(2.0)));
  // Velocity: one row, previous last frame 1, pred (2, 2, 5), target (1, 1, 1), length 2:
  // v_pred = (1, 0), v_gt = (0, 0) -> mean((1, 0)^2) = 0.5.
  Tensor<double> pred = Tensor<double>::from_shape({1, 1, 3}), tgt = pred, prev = Tensor<double>::from_shape({1, 1, 2});
  pred.data()[0] = 2, pred.data()[1] = 2, pred.data()[2] = 5;
  tgt.fill(1.0);
  prev.data()[0] = 7, prev.data()[1] = 1;
  Tensor<double> g;
  CHECK(velocity_loss(pred, tgt, prev, 2, &g) == doctest::Approx(0.5));
  CHECK(g.data()[0] == doctest::Approx(1.0));   // d/dp0 of 0.5 * (p0 - 1)^2 ... = (p0 - 1) - (p1 - p0) = 1
  CHECK(g.data()[1] == doctest::Approx(0.0));   // d/dp1 = (p1 - p0) = 0
  CHECK(g.data()[2] == doctest::Approx(0.0));   // beyond velocity_length
  // L_r target: temporal mean removed.
  const Tensor<double> c = temporally_centred(pred);
  CHECK(c.data()[0] == doctest::Approx(-1.0));
  CHECK(c.data()[2] == doctest::Approx(2.0));
  // Annealing: w(step) = w - (w - start) decay^step.
  const LossWeight kw{1.0, true, 1e-5, 0.99995};
  CHECK(kw.at(1) == doctest::Approx(1.0 - (1.0 - 1e-5) * 0.99995));
  CHECK(LossWeight{0.5}.at(1000) == 0.5);
  LossOptions bad;
  bad.velocity_length = 0;
  CHECK_THROWS_AS(bad.validate(), value_error);
}

TEST_CASE("model: a const model gives the same objective from several threads") {
  using Net = Tiny<float>;
  const Parameters<Net> model(Net{}, 7);
  Rng rng(3);
  const Window<float> in = tiny_window<float>(2, rng);
  auto run = [&](Mode m) {
    Outputs<float> o;
    Net::Workspace ws;
    return model.net().objective(nn::Context{}, model.weights(), m, in, paper_loss_options(), 10, nullptr, o, ws).total;
  };
  const double ref_t = run(Mode::trans), ref_z = run(Mode::zero);
  std::vector<double> got(8);
  std::vector<std::thread> ts;
  for (std::size_t i = 0; i < got.size(); ++i)
    ts.emplace_back([&, i] { got[i] = run(i % 2 ? Mode::zero : Mode::trans); });
  for (auto& t : ts) t.join();
  for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i] == (i % 2 ? ref_z : ref_t));
}

TEST_CASE("model: predict in both modes and shape errors") {
  using Net = Tiny<float>;
  const Parameters<Net> model(Net{}, 7);
  Rng rng(3);
  const Window<float> in = tiny_window<float>(2, rng);
  Net::Workspace ws;
  Tensor<float> m1, m2, m3;
  Rng a(1), b(1), c(2);
  model.net().predict(model.weights(), Mode::trans, in.history, in.audio, 5, a, m1, ws);
  model.net().predict(model.weights(), Mode::trans, in.history, in.audio, 5, b, m2, ws);
  model.net().predict(model.weights(), Mode::trans, in.history, in.audio, 5, c, m3, ws);
  CHECK(shape_of(m1) == Shape{2, 4, 5});
  CHECK(m1 == m2);  // same seed, same sample
  CHECK(m1 != m3);  // another seed, another z
  model.net().predict(model.weights(), Mode::zero, in.history, in.audio, 5, a, m1, ws);
  CHECK(shape_of(m1) == Shape{2, 4, 5});
  // Without the VAE (latent = false) a trans step is deterministic: z = 0 whatever the draws.
  model.net().predict(model.weights(), Mode::trans, in.history, in.audio, 5, a, m1, ws, false);
  model.net().predict(model.weights(), Mode::trans, in.history, in.audio, 5, c, m2, ws, false);
  CHECK(m1 == m2);
  CHECK(m1 != m3);

  Outputs<float> o;
  Window<float> bad = in;
  bad.history = Tensor<float>::from_shape({2, 5, 5});
  CHECK_THROWS_AS(model.net().objective({}, model.weights(), Mode::trans, bad, {}, 1, nullptr, o, ws), shape_error);
  bad = in;
  bad.audio = Tensor<float>::from_shape({2, 2, 100});
  CHECK_THROWS_AS(model.net().objective({}, model.weights(), Mode::zero, bad, {}, 1, nullptr, o, ws), shape_error);
  bad = in;
  bad.noise = Tensor<float>::from_shape({2, 4});
  CHECK_THROWS_AS(model.net().objective({}, model.weights(), Mode::trans, bad, {}, 1, nullptr, o, ws), shape_error);
}

}  // namespace test_model_gradients
