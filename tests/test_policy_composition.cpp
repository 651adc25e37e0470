// Composing a model from parts of one's own, beyond the role checks:
// - running statistics inside a policy: a FreeMo whose rhythm generator holds a BatchNorm1d gets its buffers from the
//   model's one owner (nn::ParameterStore), named in the table, initialised as torch does, read in evaluation
//   (predict), updated in training by the objective and by the trainer (each mode's first shard updates a copy of the
//   step's starting statistics, so any thread count gives the same ones), exact gradients through the batch
//   statistics, and saved and loaded with the parameters by the one checkpoint path;
// - an objective's extra term (PaperObjective<Term>) that reads every output: its gradient reaches each of them with
//   its own weight, and it is reported by name.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "freemo/model/checkpoint.hpp"
#include "freemo/model/gradcheck.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/model/train.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/norm.hpp"
#include "freemo/nn/pool.hpp"
#include "freemo/nn/sequential.hpp"
#include "tiny_freemo.hpp"

namespace test_policy_composition {

using namespace freemo;
using namespace freemo::model;

namespace {

/// G_r with a BatchNorm: Conv1d(A -> P, k 1), BatchNorm1d(P), AvgPool(Rows / Steps): (B, A, Rows) -> (B, P, Steps).
template <std::size_t A, std::size_t P, std::size_t Rows, std::size_t Steps, class T>
struct BatchNormRhythm : nn::Sequential<nn::Conv1d<A, P, 1, 1, 0, nn::PadMode::zeros, T>, nn::BatchNorm1d<P, T>,
                                        nn::AvgPool1d<Rows / Steps, Rows / Steps, 0, T>> {
  static constexpr std::size_t audio_dim = A, pose_dim = P;
  static std::string type_name() { return "BatchNormRhythm"; }
};

template <class T>
using TinyBn = FreeMo<PoseModeBranch<LstmMotionEncoder<4, 6, 3, 4, T>, ResPosteriorEncoder<4, 6, 3, T>,
                                     AddLatentDecoder<3, 3, 4, 6, 6, T>, LstmMotionDecoder<4, 6, 4, T>,
                                     StandardNormalPrior<3, T>>,
                      RhythmicBranch<BatchNormRhythm<3, 4, 100, 5, T>>>;

/// The same, over the fixture dataset's 108-dimensional poses and 13 x 100 MFCC chunks.
using DataBn = FreeMo<PoseModeBranch<LstmMotionEncoder<108, 16, 8, 8, float>, ResPosteriorEncoder<8, 16, 8, float>,
                                     AddLatentDecoder<8, 8, 8, 16, 16, float>, LstmMotionDecoder<8, 16, 108, float>,
                                     StandardNormalPrior<8, float>>,
                      RhythmicBranch<BatchNormRhythm<13, 108, 100, 25, float>>>;

template <class T>
Window<T> window(std::size_t B, Rng& rng) {
  auto randn = [&](const Shape& s) {
    Tensor<T> t = Tensor<T>::from_shape(s);
    for (auto& v : t) v = static_cast<T>(rng.normal());
    return t;
  };
  return Window<T>{randn({B, 4, 5}), randn({B, 4, 5}), {}, randn({B, 3, 100}), randn({B, 3})};
}

/// The whole objective's gradient in both modes, by central differences (model::check_objective_gradient).
template <class Net>
void check_both_modes(Parameters<Net>& model, const Window<double>& in, const LossOptions& opt = paper_loss_options()) {
  nn::GradcheckOptions go;
  go.rtol = 1e-5;
  go.atol = 1e-8;
  for (const Mode mode : {Mode::trans, Mode::zero}) {
    const auto r = check_objective_gradient(model, mode, in, opt, 20000, nn::Context{true, 99}, 6, go);
    INFO(r);
    CHECK(r.passed);
  }
}

}  // namespace

TEST_CASE("policy buffers: named, allocated and initialised as torch's BatchNorm1d") {
  Parameters<TinyBn<float>> model(TinyBn<float>{}, 1);
  REQUIRE(TinyBn<float>::buffer_count == 8);
  REQUIRE(model.buffers().size() == 8);
  REQUIRE(model.table().buffers.size() == 2);
  CHECK(model.table().buffers[0].name == "rhythm.generator.1.running_mean");
  CHECK(model.table().buffers[1].name == "rhythm.generator.1.running_var");
  for (float v : model.buffer("rhythm.generator.1.running_mean").values) CHECK(v == 0.0f);
  for (float v : model.buffer("rhythm.generator.1.running_var").values) CHECK(v == 1.0f);
}

TEST_CASE("policy buffers: predict reads them, a training objective updates them, evaluation leaves them") {
  Parameters<TinyBn<float>> model(TinyBn<float>{}, 1);
  Rng rng(4);
  const Window<float> in = window<float>(6, rng);
  TinyBn<float>::Workspace ws;
  Tensor<float> y;
  Rng draw(1);
  model.net().predict(model.weights(), Mode::zero, in.history, in.audio, 5, draw, y, ws);
  for (float v : y) REQUIRE(std::isfinite(v));
  Outputs<float> out;
  const std::vector<float> before(model.buffers().begin(), model.buffers().end());
  model.train_objective(nn::Context{false, 1}, Mode::zero, in, paper_loss_options(), 1, out, ws);
  CHECK(std::vector<float>(model.buffers().begin(), model.buffers().end()) == before);
  model.train_objective(nn::Context{true, 1}, Mode::zero, in, paper_loss_options(), 1, out, ws);
  const auto mean = model.buffer("rhythm.generator.1.running_mean").values;
  double moved = 0;
  for (float v : mean) moved = std::max(moved, std::abs(double(v)));
  CHECK(moved > 0);
  // running_mean = 0.9 * 0 + 0.1 * (batch mean of the conv output): check channel 0 against that batch mean.
  const auto w = model.parameter("rhythm.generator.0.weight");
  const auto b = model.parameter("rhythm.generator.0.bias");
  double sum = 0;
  for (std::size_t n = 0; n < 6; ++n)
    for (std::size_t t = 0; t < 100; ++t) {
      double c = b[0];
      for (std::size_t a = 0; a < 3; ++a) c += double(w[a]) * in.audio(n, a, t);
      sum += c;
    }
  CHECK(mean[0] == doctest::Approx(0.1 * sum / 600).epsilon(1e-5));
}

TEST_CASE("policy buffers: the objective's gradient through BatchNorm's batch statistics") {
  Parameters<TinyBn<double>> model(TinyBn<double>{}, 3);
  Rng rng(11);
  for (auto& p : model.parameters()) p += 0.2 * rng.normal();
  check_both_modes(model, window<double>(3, rng));
}

TEST_CASE("policy buffers: checkpoints carry them; the trainer's statistics do not depend on the thread count") {
  const motion::Dataset<float> data = test::fixture_dataset();
  TrainOptions o;
  o.batch = 4;
  o.seed = 5;
  o.lr = 1e-3;
  o.shards = 2;
  std::vector<float> stats[2];
  for (std::size_t threads : {std::size_t{1}, std::size_t{2}}) {
    Parameters<DataBn> model(DataBn{}, 1);
    o.threads = threads;
    Trainer<DataBn> trainer(model, data, o);
    for (int i = 0; i < 3; ++i) trainer.step();
    stats[threads - 1].assign(model.buffers().begin(), model.buffers().end());
  }
  CHECK(stats[0] == stats[1]);
  bool moved = false;
  for (std::size_t i = 0; i < 108; ++i) moved = moved || stats[0][i] != 0.0f;
  CHECK(moved);

  Parameters<DataBn> a(DataBn{}, 1), b(DataBn{}, 2);
  std::copy(stats[0].begin(), stats[0].end(), a.buffers().begin());
  const io::Checkpoint c = make_checkpoint(a);
  std::size_t buffers = 0;
  for (const auto& t : c.tensors) buffers += t.kind == io::TensorKind::buffer ? 1 : 0;
  CHECK(buffers == 2);
  load_into(b, c);
  CHECK(std::vector<float>(b.buffers().begin(), b.buffers().end()) == stats[0]);
  CHECK(std::vector<float>(b.parameters().begin(), b.parameters().end()) ==
        std::vector<float>(a.parameters().begin(), a.parameters().end()));
  io::Checkpoint without = c;
  std::erase_if(without.tensors, [](const io::StoredTensor& t) { return t.kind == io::TensorKind::buffer; });
  CHECK_THROWS_WITH_AS(load_into(b, without), doctest::Contains("buffer 'rhythm.generator.1.running_mean'"),
                       format_error);
}

namespace {
/// An extra term over every output the objective hands a term: 0.5 mean(x^2) of each, summed.
struct EveryOutputTerm {
  static std::string name() { return "every_output"; }
  [[nodiscard]] double weight_at(std::uint64_t) const { return 0.7; }
  [[nodiscard]] bool applies(Mode) const { return true; }
  template <class T>
  double value(Mode mode, const Window<T>&, const Outputs<T>& out, LossGradients<T>* g) const {
    double v = 0;
    auto term = [&](const Tensor<T>& x, Tensor<T>* gx) {
      const double n = static_cast<double>(x.size());
      for (auto e : x) v += 0.5 * static_cast<double>(e) * static_cast<double>(e) / n;
      if (gx) {
        *gx = x;
        as_vector(*gx) /= static_cast<T>(n);
      }
    };
    term(out.prediction, g ? &g->prediction : nullptr);
    if (mode == Mode::zero) term(out.rhythm, g ? &g->rhythm : nullptr);
    term(out.mu, g ? &g->mu : nullptr);
    term(out.logvar, g ? &g->logvar : nullptr);
    term(out.z, g ? &g->z : nullptr);
    term(out.recon_history, g ? &g->recon_history : nullptr);
    term(out.recon_future, g ? &g->recon_future : nullptr);
    return v;
  }
};

template <class T>
using TinyTerm = FreeMo<PoseModeBranch<LstmMotionEncoder<4, 6, 3, 4, T>, ResPosteriorEncoder<4, 6, 3, T>,
                                       AddLatentDecoder<3, 3, 4, 6, 6, T>, LstmMotionDecoder<4, 6, 4, T>,
                                       StandardNormalPrior<3, T>>,
                        RhythmicBranch<Audio2Pose<3, 4, 4, 4, 4, 4, 4, 5, T>>, PaperObjective<EveryOutputTerm>>;
}  // namespace

TEST_CASE("objective: an extra term's gradient reaches every output, with its own weight") {
  Parameters<TinyTerm<double>> model(TinyTerm<double>{}, 3);
  Rng rng(11);
  for (auto& p : model.parameters()) p += 0.2 * rng.normal();
  const Window<double> in = window<double>(3, rng);
  check_both_modes(model, in);
  for (const Mode mode : {Mode::trans, Mode::zero}) {
    Outputs<double> out;
    TinyTerm<double>::Workspace ws;
    const LossTerms L = model.net().objective({}, model.weights(), mode, in, paper_loss_options(), 20000, nullptr,
                                              out, ws);
    const auto list = L.list(mode);
    REQUIRE(list.back().name == "every_output");
    CHECK(list.back().weight == 0.7);
    double paper = 0;
    for (std::size_t i = 0; i + 1 < list.size(); ++i) paper += list[i].weight * list[i].value;
    CHECK(L.total == doctest::Approx(paper + 0.7 * list.back().value).epsilon(1e-12));
  }
  CHECK(TinyTerm<double>::type_name().ends_with(",+every_output>"));
}

namespace {
/// A posterior distribution of one's own: the diagonal Gaussian with half its spread, z = mu + exp(logvar / 2) eps / 2.
struct NarrowGaussian {
  static std::string type_name() { return "NarrowGaussian"; }
  template <class T>
  void sample(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, Tensor<T>& z) const {
    z = mu;
    for (std::size_t i = 0; i < z.size(); ++i)
      z.data()[i] += T(0.5) * std::exp(logvar.data()[i] / T(2)) * eps.data()[i];
  }
  template <class T>
  void sample_backward(const Tensor<T>& mu, const Tensor<T>& logvar, const Tensor<T>& eps, const Tensor<T>& g_z,
                       Tensor<T>* g_mu, Tensor<T>* g_logvar) const {
    if (g_mu) *g_mu = g_z;
    if (g_logvar) {
      ensure_shape_like(*g_logvar, mu);
      for (std::size_t i = 0; i < g_z.size(); ++i)
        g_logvar->data()[i] = g_z.data()[i] * T(0.25) * std::exp(logvar.data()[i] / T(2)) * eps.data()[i];
    }
  }
};

template <class T>
using TinyNarrow = FreeMo<PoseModeBranch<LstmMotionEncoder<4, 6, 3, 4, T>, ResPosteriorEncoder<4, 6, 3, T>,
                                         AddLatentDecoder<3, 3, 4, 6, 6, T>, LstmMotionDecoder<4, 6, 4, T>,
                                         StandardNormalPrior<3, T>, NarrowGaussian>,
                          RhythmicBranch<Audio2Pose<3, 4, 4, 4, 4, 4, 4, 5, T>>>;
}  // namespace

TEST_CASE("posterior distribution: one's own reparameterisation, its gradient through the whole objective") {
  Parameters<TinyNarrow<double>> model(TinyNarrow<double>{}, 3);
  Rng rng(11);
  for (auto& p : model.parameters()) p += 0.2 * rng.normal();
  const Window<double> in = window<double>(3, rng);
  LossOptions opt = paper_loss_options();
  opt.kl_tolerance = 0;
  check_both_modes(model, in, opt);
  Outputs<double> out;
  TinyNarrow<double>::Workspace ws;
  model.net().objective({}, model.weights(), Mode::trans, in, opt, 20000, nullptr, out, ws);
  for (std::size_t i = 0; i < out.z.size(); ++i)
    CHECK(out.z.data()[i] ==
          doctest::Approx(out.mu.data()[i] + 0.5 * std::exp(out.logvar.data()[i] / 2) * in.noise.data()[i]));
  CHECK(TinyNarrow<double>::type_name().find(",NarrowGaussian") != std::string::npos);
  // The default's log-density against the closed form.
  const Tensor<double> lq = DiagonalGaussian{}.log_density(out.z, out.mu, out.logvar);
  double ref = 0;
  for (std::size_t j = 0; j < 3; ++j) {
    const double d = out.z(0, j) - out.mu(0, j), lv = out.logvar(0, j);
    ref += -0.5 * (d * d / std::exp(lv) + lv + std::log(2 * std::numbers::pi));
  }
  CHECK(lq(0) == doctest::Approx(ref).epsilon(1e-12));
}

}  // namespace test_policy_composition
