// The evaluation networks (freemo/eval/fgd.hpp, quality.hpp) on small synthetic cases, at small sizes so they train in
// well under a second: the autoencoder learns (reconstruction error far below the data's unit variance); FGD of a
// set with itself is ~0, small between two draws of one distribution and grows with a shift; the classifier
// separates clearly different distributions (score near 0, held-out accuracy near 1) and cannot separate a
// distribution from itself (score near 0.5); training is deterministic; checkpoints round-trip exactly and a wrong
// checkpoint is refused. On the real TED poses (FREEMO_DATA, skipped without them) the protocol's own networks
// (25 x 108 windows) tell speakers apart.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <xtensor/xview.hpp>

#include "test_support.hpp"
#include "freemo/eval/fgd.hpp"
#include "freemo/eval/quality.hpp"
#include "freemo/io/npy.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_metrics_nets {

using namespace freemo;
using namespace freemo::eval;
namespace fs = std::filesystem;

namespace {
constexpr std::size_t F = 4, D = 6;
using SmallAE = FgdAutoencoder<F, D, 16, 4>;
using SmallQ = QualityClassifier<F, D, 8>;

/// n windows of smooth motion: each coordinate a sine of random phase and amplitude, plus `shift` and noise.
Tensor<float> windows(std::size_t n, std::uint64_t seed, double shift = 0, double amplitude = 1) {
  Rng rng(seed);
  Tensor<float> w = Tensor<float>::from_shape({n, F, D});
  for (std::size_t i = 0; i < n; ++i) {
    const double phase = rng.uniform(0, 6.283), a = amplitude * rng.uniform(0.5, 1.5);
    for (std::size_t t = 0; t < F; ++t)
      for (std::size_t k = 0; k < D; ++k)
        w(i, t, k) = float(shift + a * std::sin(phase + 0.4 * double(t) + 0.9 * double(k)) + 0.05 * rng.normal());
  }
  return w;
}
fs::path temp(const char* name) { return fs::temp_directory_path() / (std::string("freemo_test_metrics_nets_") + name); }
}  // namespace

TEST_CASE("FGD autoencoder: learns, FGD ~0 with itself and grows with a shift") {
  const auto real = windows(256, 1);
  const auto ae = SmallAE::train(real, {.steps = 300});
  MESSAGE("final reconstruction loss " << ae.final_loss());
  CHECK(ae.final_loss() < 0.2);  // inputs are standardised: predicting the mean gives 1
  CHECK(ae.fgd(real, real) == doctest::Approx(0.0).epsilon(1e-6));
  const double same = ae.fgd(real, windows(256, 2));
  const double s1 = ae.fgd(real, windows(256, 3, 0.3)), s2 = ae.fgd(real, windows(256, 3, 0.6)),
               s3 = ae.fgd(real, windows(256, 3, 1.2)), amp = ae.fgd(real, windows(256, 3, 0, 2.0));
  MESSAGE("FGD same distribution " << same << ", shift 0.3/0.6/1.2: " << s1 << " " << s2 << " " << s3
                                   << ", amplitude x2: " << amp);
  CHECK(same < s1);
  CHECK(s1 < s2);
  CHECK(s2 < s3);
  CHECK(amp > 5 * same);
  // deterministic: the same data and seed give the same encoder
  const auto again = SmallAE::train(real, {.steps = 300});
  CHECK(again.features(real) == ae.features(real));
  const auto other = SmallAE::train(real, {.steps = 300, .seed = 2});
  CHECK(other.features(real) != ae.features(real));
  // checkpoint round trip
  const auto path = temp("ae.freemo");
  ae.save(path);
  const auto loaded = SmallAE::load(path);
  CHECK(loaded.features(real) == ae.features(real));
  CHECK(loaded.reconstruct(real) == ae.reconstruct(real));
  CHECK(loaded.seed() == 1);
  CHECK(loaded.steps() == 300);
  // a checkpoint of another network type is refused with the file named
  const auto qpath = temp("q_as_ae.freemo");
  SmallQ::train(real, windows(16, 4, 2.0), {.steps = 2}).save(qpath);
  CHECK_THROWS_WITH_AS(SmallAE::load(qpath), doctest::Contains(qpath.string().c_str()), format_error);
  fs::remove(path);
  fs::remove(qpath);
  // bad input
  CHECK_THROWS_AS(SmallAE::train(windows(1, 1)), shape_error);
  Tensor<float> wrong = Tensor<float>::from_shape({8, F + 1, D});
  wrong.fill(0);
  CHECK_THROWS_AS(ae.features(wrong), shape_error);
  Tensor<float> nan = real;
  nan(3, 1, 2) = std::nanf("");
  CHECK_THROWS_AS(ae.fgd(real, nan), value_error);
  CHECK_THROWS_AS(SmallAE::train(real, {.steps = 0}), value_error);
}

TEST_CASE("quality classifier: separates different distributions, not one from itself") {
  const auto real = windows(200, 11);
  const auto far = QualityClassifier<F, D, 8>::evaluate(real, windows(200, 12, 1.0));
  MESSAGE("shifted: score " << far.score << ", held-out accuracy " << far.heldout_accuracy);
  CHECK(far.score < 0.1);
  CHECK(far.heldout_accuracy > 0.95);
  CHECK(far.train_real == 100);
  CHECK(far.heldout_generated == 100);
  const auto same = SmallQ::evaluate(real, windows(200, 13));
  MESSAGE("same distribution: score " << same.score << ", held-out accuracy " << same.heldout_accuracy);
  CHECK(same.score > 0.3);
  CHECK(same.score < 0.7);
  CHECK(same.heldout_accuracy < 0.7);
  // deterministic, and a saved classifier scores the same after loading
  SmallQ trained;
  const auto again = SmallQ::evaluate(real, windows(200, 12, 1.0), {}, &trained);
  CHECK(again.score == far.score);
  const auto path = temp("q.freemo");
  trained.save(path);
  const auto loaded = SmallQ::load(path);
  const auto gen = windows(50, 14, 1.0);
  CHECK(loaded.probability_real(gen) == trained.probability_real(gen));
  CHECK(loaded.score(gen) < 0.1);
  fs::remove(path);
  CHECK_THROWS_AS(SmallQ::evaluate(real, windows(3, 1)), shape_error);  // 2 train + 1 held out: too few
}

TEST_CASE("quality at a fixed window count (v2): the score no longer follows how many windows a row has") {
  const auto real = windows(200, 11);
  const auto many = windows(200, 21, 0.2), few = windows(10, 22, 0.2);  // one shifted distribution, two sizes
  const auto v1_many = SmallQ::evaluate(real, many), v1_few = SmallQ::evaluate(real, few);
  const auto v2_many = SmallQ::evaluate_at_count(real, many, 10), v2_few = SmallQ::evaluate_at_count(real, few, 10);
  MESSAGE("v1: 200 windows " << v1_many.score << ", 10 windows " << v1_few.score << "; v2 at 10: " << v2_many.score
                             << " and " << v2_few.score);
  CHECK(v1_few.score - v1_many.score > 0.1);  // the confound v2 removes: the same motion, fewer windows, a higher v1 score
  CHECK(std::abs(v2_many.score - v2_few.score) < 0.5 * (v1_few.score - v1_many.score));
  CHECK(v2_many.score_min <= v2_many.score);
  CHECK(v2_many.score <= v2_many.score_max);
  CHECK(v2_many.repeats == 16);
  CHECK(v2_many.count == 10);
  // The standard error of the mean, from the 16 repeat scores it keeps.
  REQUIRE(v2_many.scores.size() == 16);
  double mean = 0, ss = 0;
  for (double v : v2_many.scores) mean += v / 16;
  for (double v : v2_many.scores) ss += (v - mean) * (v - mean);
  CHECK(mean == doctest::Approx(v2_many.score).epsilon(1e-12));
  CHECK(v2_many.score_se == doctest::Approx(std::sqrt(ss / 15 / 16)).epsilon(1e-12));
  CHECK(v2_many.score_se > 0);
  // One repeat is the v1 protocol on the windows Rng(seed + 7919) draws, with the classifier seed.
  const auto one = SmallQ::evaluate_at_count(real, many, 10, 1);
  Rng draw(1 + 7919);
  const auto order = permutation(draw, 200);
  Tensor<float> drawn = Tensor<float>::from_shape({10, F, D});
  for (std::size_t i = 0; i < 10; ++i) std::copy_n(many.data() + order[i] * F * D, F * D, drawn.data() + i * F * D);
  CHECK(one.score == SmallQ::evaluate(real, drawn).score);
  CHECK(one.score_se == 0);  // one repeat: no spread to measure
  CHECK_THROWS_AS(SmallQ::evaluate_at_count(real, many, 3), value_error);
  CHECK_THROWS_AS(SmallQ::evaluate_at_count(real, few, 11), value_error);
  CHECK_THROWS_AS(SmallQ::evaluate_at_count(real, many, 10, 0), value_error);
}

TEST_CASE("protocol networks on the real TED poses tell speakers apart") {
  const fs::path dir = test::data_dir() / "ted" / "poses";
  if (!fs::exists(dir / "bill_initial.npy") || !fs::exists(dir / "keller_initial.npy")) {
    MESSAGE("skipped: the real TED poses are not at " << dir.string() << " (set FREEMO_DATA)");
    return;
  }
  auto load = [&](const char* who) {
    Tensor<float> w = xt::cast<float>(io::load_npy<double>(dir / (std::string(who) + "_initial.npy")));
    REQUIRE(w.shape() == (Shape{64, 25, 108}));
    return w;
  };
  const auto bill = load("bill"), keller = load("keller");
  const Tensor<float> bill_a = xt::view(bill, xt::range(0, 32));
  const Tensor<float> bill_b = xt::view(bill, xt::range(32, 64));
  const auto ae = FgdAutoencoder<>::train(bill_a, {.steps = 150});
  const double within = ae.fgd(bill_a, bill_b);
  const double across = ae.fgd(bill_a, keller);
  MESSAGE("FGD bill/bill " << within << ", bill/keller " << across);
  CHECK(across > 2 * within);
  const auto q = QualityClassifier<>::evaluate(bill, keller, {.steps = 150});
  MESSAGE("quality of keller as bill: " << q.score << " (held-out accuracy " << q.heldout_accuracy << ")");
  CHECK(q.score < 0.2);
}

}  // namespace test_metrics_nets
