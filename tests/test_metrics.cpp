// Evaluation metrics and model-free baselines (freemo/eval): each against a case worked out by hand below and against
// the numpy reference tests/reference/metrics_reference.py (goldens in tests/golden/metrics; relative tolerance 1e-12
// in double: the two compute the same sums in a different order), plus the errors bad input must raise.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include <xtensor/xview.hpp>

#include "golden_util.hpp"
#include "freemo/eval/baselines.hpp"
#include "freemo/eval/beat_align.hpp"
#include "freemo/eval/diversity.hpp"
#include "freemo/eval/frechet.hpp"
#include "freemo/eval/lvd.hpp"
#include "freemo/eval/motion_energy.hpp"
#include "freemo/eval/pck.hpp"
#include "freemo/eval/window_views.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_metrics {

using namespace freemo;
using namespace freemo::eval;

namespace {
constexpr double tol = 1e-12;
double g(const char* c, const char* n) { return golden::load_scalar(std::string("metrics/") + c, n); }
Tensor<double> G(const char* c, const char* n) { return golden::load_double(std::string("metrics/") + c, n); }
void check_close(double actual, double expected) { CHECK(actual == doctest::Approx(expected).epsilon(tol)); }
Tensor<double> ramp(std::size_t frames, double slope) {
  Tensor<double> x = Tensor<double>::from_shape({frames, 1});
  for (std::size_t t = 0; t < frames; ++t) x(t, 0) = slope * double(t);
  return x;
}
}  // namespace

TEST_CASE("arm-and-hand points: the official 49 points, 98 dims") {
  const auto p = arm_hand_points();
  REQUIRE(p.size() == 49);
  CHECK(p.front() == 1);
  CHECK(p[6] == 7);
  CHECK(p[7] == 12);
  CHECK(p.back() == 53);
  Tensor<float> x = Tensor<float>::from_shape({2, 108});
  for (std::size_t i = 0; i < x.size(); ++i) x.data()[i] = float(i % 108);
  const auto y = select_points(x, p);
  REQUIRE(y.shape()[1] == 98);
  CHECK(y(1, 0) == 2.f);   // neck x = dim 2
  CHECK(y(1, 13) == 15.f); // left wrist y = dim 15
  CHECK(y(1, 14) == 24.f); // first left-hand point x = dim 24
  CHECK(y(1, 97) == 107.f);
}

TEST_CASE("LVD by hand: velocities 1 against 2 in the one kept step") {
  // 37 frames: kept [25, 27) = frames 25, 26: one velocity
  CHECK(lvd(ramp(37, 2), ramp(37, 1)) == doctest::Approx(1.0));
  CHECK(lvd(ramp(37, -2), ramp(37, 1)) == doctest::Approx(1.0));  // absolute speeds: the sign does not count
  CHECK(lvd(ramp(37, -2), ramp(37, 1), {.signed_velocity = true}) == doctest::Approx(3.0));
  // frames outside the kept range do not count: a jump at frame 0 and at frame 30 changes nothing
  Tensor<double> p = ramp(40, 2);
  p(0, 0) = 100;
  p(31, 0) = -50;
  CHECK(lvd(p, ramp(40, 1)) == doctest::Approx(1.0));
  // two samples (velocity 1: LVD 0; velocity 3: LVD 2) -> mean 1
  Tensor<double> s = Tensor<double>::from_shape({2, 37, 1});
  for (std::size_t t = 0; t < 37; ++t) s(0, t, 0) = double(t), s(1, t, 0) = 3.0 * double(t);
  CHECK(lvd(s, ramp(37, 1)) == doctest::Approx(1.0));
  CHECK(lvd_min_frames({}) == 37);
}

TEST_CASE("LVD against the numpy reference") {
  const auto pred = G("lvd", "pred"), gt = G("lvd", "gt"), shortp = G("lvd", "short");
  check_close(lvd(pred, gt), g("lvd", "lvd"));
  check_close(lvd(pred, gt, {.signed_velocity = true}), g("lvd", "lvd_signed"));
  check_close(lvd(shortp, gt), g("lvd", "lvd_short"));
  check_close(lvd(pred, gt, {.begin = 5, .end_trim = 3}), g("lvd", "lvd_trim_5_3"));
  // float gives the same to float accuracy
  Tensor<float> pf = xt::cast<float>(pred), gf = xt::cast<float>(gt);
  CHECK(lvd(pf, gf) == doctest::Approx(g("lvd", "lvd")).epsilon(1e-5));
}

TEST_CASE("LVD: bad input is a clear error") {
  CHECK_THROWS_AS(lvd(ramp(36, 2), ramp(36, 1)), shape_error);  // [25, 26): one frame, no velocity
  CHECK_THROWS_WITH_AS(lvd(ramp(36, 2), ramp(40, 1)), doctest::Contains("at least 37 frames"), shape_error);
  Tensor<double> wide = Tensor<double>::from_shape({40, 2});
  wide.fill(0);
  CHECK_THROWS_AS(lvd(wide, ramp(40, 1)), shape_error);
  Tensor<double> nan = ramp(40, 1);
  nan(3, 0) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH_AS(lvd(nan, ramp(40, 1)), doctest::Contains("non-finite"), value_error);
  CHECK_THROWS_AS(lvd(ramp(40, 1), nan), value_error);
  Tensor<double> rank1 = Tensor<double>::from_shape({40});
  CHECK_THROWS_AS(lvd(rank1, ramp(40, 1)), shape_error);
}

TEST_CASE("diversity and L1div by hand and against numpy") {
  Tensor<double> x = Tensor<double>::from_shape({3, 1, 1});
  x(0, 0, 0) = 0, x(1, 0, 0) = 1, x(2, 0, 0) = 3;  // pairs 1, 3, 2
  CHECK(diversity(x) == doctest::Approx(2.0));
  Tensor<double> m = {{0.0, 0.0}, {2.0, 4.0}};  // mean (1, 2): deviations 1+2 per frame, 2 frames
  CHECK(l1div(m) == doctest::Approx(3.0));
  check_close(diversity(G("diversity", "samples")), g("diversity", "diversity"));
  check_close(l1div(G("diversity", "motion")), g("diversity", "l1div"));
  Tensor<double> one = Tensor<double>::from_shape({1, 3, 2});
  CHECK_THROWS_AS(diversity(one), shape_error);
  CHECK_THROWS_AS(diversity(m), shape_error);  // rank 2: not a set of samples
}

TEST_CASE("PCK and L1 by hand and against numpy") {
  // GT points (0,0), (10,0): box 10 x 0, radius 0.2 * 10 = 2; prediction (1,1) inside (sqrt 2), (10,3) outside (3)
  Tensor<double> gt = {{0.0, 0.0, 10.0, 0.0}};
  Tensor<double> pr = {{1.0, 1.0, 10.0, 3.0}};
  CHECK(pck(pr, gt) == doctest::Approx(0.5));
  CHECK(pck(pr, gt, {.alpha = 0.35}) == doctest::Approx(1.0));
  CHECK(l1_distance(pr, gt) == doctest::Approx(5.0 / 4));
  check_close(pck(G("pck", "pred"), G("pck", "gt")), g("pck", "pck"));
  check_close(pck(G("pck", "pred"), G("pck", "gt"), {.alpha = 0.1}), g("pck", "pck_alpha_0_1"));
  check_close(l1_distance(G("pck", "pred"), G("pck", "gt")), g("pck", "l1"));
  Tensor<double> longer = {{0.0, 0.0, 10.0, 0.0}, {0.0, 0.0, 10.0, 0.0}};
  CHECK_THROWS_WITH_AS(pck(longer, gt), doctest::Contains("frame by frame"), shape_error);
  CHECK_THROWS_AS(pck(pr, gt, {.alpha = 0}), value_error);
}

TEST_CASE("BeatAlign by hand") {
  const std::vector<double> a{1.0}, m{1.1};
  CHECK(beat_align(a, m) == doctest::Approx(std::exp(-0.5)));  // (0.1 s)^2 / (2 * 0.1^2)
  CHECK(beat_align(a, m, {.sigma = 0.3}) == doctest::Approx(std::exp(-0.01 / 0.18)));
  CHECK(beat_align(a, std::vector<double>{}) == 0.0);  // no motion beat
  CHECK_THROWS_AS(beat_align(std::vector<double>{}, m), value_error);
  CHECK_THROWS_AS(beat_align(std::vector<double>{5.0}, m, {}, 2.0), value_error);  // outside the motion's span
  // a point moving with speed |t - 5| per frame pattern: a single speed minimum at frame 5
  Tensor<double> x = Tensor<double>::from_shape({11, 2});
  double pos = 0;
  for (std::size_t t = 0; t < 11; ++t) {
    x(t, 0) = pos, x(t, 1) = 0;
    pos += std::abs(double(t) - 4.5);
  }
  const auto beats = motion_beats(x);
  REQUIRE(beats.size() == 1);
  CHECK(beats[0] == doctest::Approx(5 / 25.0));
}

TEST_CASE("BeatAlign against numpy") {
  const auto motion = G("beat_align", "motion"), audio = G("beat_align", "audio");
  const auto speed = motion_speed(motion);
  const auto gs = G("beat_align", "speed");
  REQUIRE(speed.size() == gs.size());
  for (std::size_t i = 0; i < speed.size(); ++i) CHECK(speed[i] == doctest::Approx(gs(i)).epsilon(tol));
  for (auto [order, name] : {std::pair{std::size_t{3}, "motion_beats"}, std::pair{std::size_t{1}, "motion_beats_order_1"}}) {
    const auto mb = motion_beats(motion, {.order = order});
    const auto gm = G("beat_align", name);
    REQUIRE(mb.size() == gm.size());
    for (std::size_t i = 0; i < mb.size(); ++i) CHECK(mb[i] == doctest::Approx(gm(i)).epsilon(tol));
  }
  const std::vector<double> a(audio.begin(), audio.end());
  check_close(beat_align(motion, a), g("beat_align", "ba"));
  check_close(beat_align(motion, a, {.sigma = 0.3}), g("beat_align", "ba_sigma_0_3"));
  check_close(beat_align(motion, a, {.direction = BeatDirection::motion_to_audio}), g("beat_align", "ba_motion_to_audio"));
}

TEST_CASE("Fréchet distance by hand and against numpy") {
  GaussianStats a{Eigen::VectorXd::Constant(1, 0.0), Eigen::MatrixXd::Constant(1, 1, 1.0)};
  GaussianStats b{Eigen::VectorXd::Constant(1, 1.0), Eigen::MatrixXd::Constant(1, 1, 4.0)};
  CHECK(frechet_distance(a, b) == doctest::Approx(2.0));  // 1 + 1 + 4 - 2 * 2
  CHECK(frechet_distance(a, a) == doctest::Approx(0.0));
  auto load = [](const char* mu, const char* s) {
    const auto m = G("frechet", mu), c = G("frechet", s);
    GaussianStats st{Eigen::VectorXd(m.size()), Eigen::MatrixXd(c.shape()[0], c.shape()[1])};
    for (std::size_t i = 0; i < m.size(); ++i) st.mean(i) = m(i);
    for (std::size_t i = 0; i < c.shape()[0]; ++i)
      for (std::size_t j = 0; j < c.shape()[1]; ++j) st.cov(i, j) = c(i, j);
    return st;
  };
  // numpy took the square root of the non-symmetric product; the kit the symmetric route: tolerance 1e-9
  CHECK(frechet_distance(load("mu1", "s1"), load("mu2", "s2")) == doctest::Approx(g("frechet", "fd")).epsilon(1e-9));
  const auto f1 = G("frechet", "f1"), f2 = G("frechet", "f2");
  const auto st = gaussian_stats(f1);
  const auto cov = G("frechet", "cov_f1");
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j) CHECK(st.cov(i, j) == doctest::Approx(cov(i, j)).epsilon(tol));
  CHECK(frechet_distance(f1, f2) == doctest::Approx(g("frechet", "fd_sets")).epsilon(1e-9));
  CHECK(frechet_distance(f1, f1) == doctest::Approx(0.0).epsilon(1e-9));
  CHECK_THROWS_AS(frechet_distance(f1, Tensor<double>(xt::view(f2, xt::all(), xt::range(0, 3)))), shape_error);
  CHECK_THROWS_AS(gaussian_stats(Tensor<double>(xt::view(f1, xt::range(0, 1), xt::all()))), shape_error);
}

TEST_CASE("baselines by hand and against numpy") {
  Tensor<double> gt = Tensor<double>::from_shape({4, 1});
  gt(0, 0) = 0, gt(1, 0) = 1, gt(2, 0) = 3, gt(3, 0) = 10;
  const auto last = last_step_velocity(gt, 3);  // seed 0, 1, 3; v = 2 -> 5
  CHECK(last(2, 0) == 3.0);
  CHECK(last(3, 0) == 5.0);
  const auto mean = mean_velocity(gt, 3);  // v = 10 / 3
  CHECK(mean(3, 0) == doctest::Approx(3.0 + 10.0 / 3));
  Tensor<double> wiggle = Tensor<double>::from_shape({4, 1});
  wiggle(0, 0) = 0, wiggle(1, 0) = 2, wiggle(2, 0) = 0, wiggle(3, 0) = 2;
  CHECK(mean_velocity(wiggle, 3, true)(3, 0) == doctest::Approx(2.0));  // mean |v| = 2
  const auto b = G("baselines", "gt");
  for (auto [x, name] : {std::pair{last_step_velocity(b), "last_step"}, std::pair{mean_velocity(b), "mean_velocity"},
                         std::pair{mean_velocity(b, 25, true), "mean_abs_velocity"},
                         std::pair{last_step_velocity(b, 5), "last_step_seed5"}}) {
    const auto c = golden::compare(name, x.data(), shape_of(x), G("baselines", name), 1e-12);
    CHECK_MESSAGE(c.ok, c.message);
  }
  CHECK_THROWS_AS(last_step_velocity(gt, 1), value_error);
  CHECK_THROWS_AS(mean_velocity(gt, 5), value_error);
}

TEST_CASE("motion energy by hand and against numpy") {
  // x_t = t^2 / 2 in one coordinate, -x_t in another, 0 in a third: |v_t| = t + 1/2, |a_t| = 1 (0 for the zero one).
  Tensor<double> x = Tensor<double>::from_shape({5, 3});
  for (std::size_t t = 0; t < 5; ++t) x(t, 0) = 0.5 * double(t * t), x(t, 1) = -x(t, 0), x(t, 2) = 0;
  const MotionEnergy e = motion_energy(x);
  check_close(e.velocity, 2 * (0.5 + 1.5 + 2.5 + 3.5) / 12);  // two moving coordinates of three, 4 steps
  check_close(e.acceleration, 2.0 / 3);
  // samples average: a second sample standing still halves both
  Tensor<double> two = Tensor<double>::from_shape({2, 5, 3});
  std::fill(two.begin(), two.end(), 7.0);
  std::copy(x.begin(), x.end(), two.begin());
  check_close(motion_energy(two).velocity, e.velocity / 2);
  check_close(motion_energy(two).acceleration, e.acceleration / 2);
  const Tensor<double> m = G("motion_energy", "motion");
  check_close(motion_energy(m).velocity, g("motion_energy", "velocity"));
  check_close(motion_energy(m).acceleration, g("motion_energy", "acceleration"));
  CHECK_THROWS_AS(motion_energy(Tensor<double>::from_shape({2, 3})), shape_error);
  CHECK_THROWS_AS(motion_energy(Tensor<double>::from_shape({0, 5, 3})), shape_error);
  Tensor<double> bad = x;
  bad(2, 1) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(motion_energy(bad), value_error);
}

TEST_CASE("window views: mean pose and motion by hand, and they add up to the window") {
  Tensor<double> w = Tensor<double>::from_shape({2, 3, 2});
  const double v[] = {1, 10, 2, 20, 6, 30, /* second window */ -1, 0, -1, 0, -1, 3};
  std::copy(std::begin(v), std::end(v), w.begin());
  const Tensor<double> pose = mean_pose_windows(w), motion = motion_windows(w);
  REQUIRE(pose.shape() == w.shape());
  for (std::size_t t = 0; t < 3; ++t) {
    check_close(pose(0, t, 0), 3.0);
    check_close(pose(0, t, 1), 20.0);
    check_close(pose(1, t, 0), -1.0);
    check_close(pose(1, t, 1), 1.0);
  }
  check_close(motion(0, 0, 0), -2.0);
  check_close(motion(0, 2, 1), 10.0);
  check_close(motion(1, 1, 0), 0.0);
  check_close(motion(1, 2, 1), 2.0);
  for (std::size_t i = 0; i < w.size(); ++i) check_close(pose.data()[i] + motion.data()[i], w.data()[i]);
  CHECK_THROWS_AS(motion_windows(Tensor<double>::from_shape({3, 2})), shape_error);
}

TEST_CASE("random real window: crops, and seamless concatenation of short windows") {
  Tensor<double> w = Tensor<double>::from_shape({2, 4, 1});
  for (std::size_t t = 0; t < 4; ++t) w(0, t, 0) = double(t), w(1, t, 0) = 100.0 - 2.0 * double(t);
  Rng rng(3);
  const auto crop = random_real_window(w, 3, 20, rng);
  for (std::size_t s = 0; s < 20; ++s) {  // a contiguous slice of one window: velocity +1 or -2 throughout
    const double v = crop(s, 1, 0) - crop(s, 0, 0);
    CHECK((v == 1.0 || v == -2.0));
    CHECK(crop(s, 2, 0) - crop(s, 1, 0) == v);
  }
  const auto longer = random_real_window(w, 11, 8, rng);
  bool mixed = false;
  for (std::size_t s = 0; s < 8; ++s)
    for (std::size_t t = 1; t < 11; ++t) {
      const double v = longer(s, t, 0) - longer(s, t - 1, 0);
      CHECK((v == 1.0 || v == -2.0));  // no jump at the seams
      mixed = mixed || v != longer(s, 1, 0) - longer(s, 0, 0);
    }
  CHECK(mixed);  // both windows were drawn somewhere
  Rng a(9), b(9);
  CHECK(random_real_window(w, 11, 4, a) == random_real_window(w, 11, 4, b));
}

}  // namespace test_metrics
