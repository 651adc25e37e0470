// Adam, SGD, gradient clipping and StepLR: first steps computed by hand from torch's update rules, state handling,
// and the errors.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"
#include "freemo/optim/schedule.hpp"
#include "freemo/optim/sgd.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_optim {

using namespace freemo;
using namespace freemo::optim;

namespace {
// Adam written out from the torch documentation's algorithm, plain double arithmetic.
struct AdamReference {
  double lr, b1, b2, eps, wd;
  bool amsgrad;
  std::vector<double> m, v, vmax;
  int t = 0;
  void step(std::vector<double>& p, const std::vector<double>& g) {
    if (m.empty()) m = v = vmax = std::vector<double>(p.size(), 0.0);
    ++t;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double gi = g[i] + wd * p[i];
      m[i] = b1 * m[i] + (1 - b1) * gi;
      v[i] = b2 * v[i] + (1 - b2) * gi * gi;
      vmax[i] = std::max(vmax[i], v[i]);
      const double vhat = (amsgrad ? vmax[i] : v[i]) / (1 - std::pow(b2, t));
      const double mhat = m[i] / (1 - std::pow(b1, t));
      p[i] -= lr * mhat / (std::sqrt(vhat) + eps);  // torch: sqrt(v) / sqrt(bc2) + eps is sqrt(vhat) + eps
    }
  }
};

void check_close(std::span<const double> a, const std::vector<double>& b, double rel = 1e-13) {
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) CHECK(a[i] == doctest::Approx(b[i]).epsilon(rel));
}
}  // namespace

TEST_CASE("Adam: the first step moves each parameter by about lr against its gradient sign") {
  std::vector<double> p{1.0, -2.0, 0.5, 3.0};
  const std::vector<double> g{0.1, -4.0, 1e-9, 0.0};
  Adam<double> adam({.lr = 0.01});
  adam.step(std::span<double>(p), std::span<const double>(g));
  CHECK(adam.step_count() == 1);
  // m = (1-b1) g, v = (1-b2) g^2 -> p -= lr * g / (|g| + eps)
  CHECK(p[0] == doctest::Approx(1.0 - 0.01 * 0.1 / (0.1 + 1e-8)).epsilon(1e-14));
  CHECK(p[1] == doctest::Approx(-2.0 + 0.01 * 4.0 / (4.0 + 1e-8)).epsilon(1e-14));
  CHECK(p[2] == doctest::Approx(0.5 - 0.01 * 1e-9 / (1e-9 + 1e-8)).epsilon(1e-14));  // eps matters here
  CHECK(p[3] == 3.0);
  CHECK(adam.exp_avg()[1] == doctest::Approx(0.1 * -4.0));
  CHECK(adam.exp_avg_sq()[1] == doctest::Approx(0.001 * 16.0));
  CHECK(adam.max_exp_avg_sq().empty());
}

TEST_CASE("Adam follows the reference algorithm over several steps, with weight decay, amsgrad, lr changes") {
  for (bool amsgrad : {false, true}) {
    for (double wd : {0.0, 0.05}) {
      AdamOptions o{.lr = 1e-2, .beta1 = 0.8, .beta2 = 0.99, .eps = 1e-6, .weight_decay = wd, .amsgrad = amsgrad};
      Adam<double> adam(o);
      AdamReference ref{o.lr, o.beta1, o.beta2, o.eps, o.weight_decay, amsgrad, {}, {}, {}};
      std::vector<double> p{0.3, -1.2, 2.0}, q = p;
      // Large then small gradients: v decreases, so amsgrad's maximum differs from v.
      const std::vector<std::vector<double>> gs{{1.0, -2.0, 0.5}, {0.01, 0.02, -0.01}, {0.05, -0.1, 0.2}};
      for (std::size_t s = 0; s < gs.size(); ++s) {
        if (s == 2) {
          adam.set_lr(5e-3);
          ref.lr = 5e-3;
        }
        adam.step(std::span<double>(p), std::span<const double>(gs[s]));
        ref.step(q, gs[s]);
        check_close(p, q);
      }
      check_close(adam.exp_avg(), ref.m);
      check_close(adam.exp_avg_sq(), ref.v);
      if (amsgrad) {
        check_close(adam.max_exp_avg_sq(), ref.vmax);
        CHECK(adam.max_exp_avg_sq()[0] > adam.exp_avg_sq()[0]);
      }
      CHECK(adam.step_count() == 3);
      CHECK(adam.lr() == 5e-3);
    }
  }
}

TEST_CASE("Adam: state restore continues identically; errors") {
  std::vector<float> a{1.f, 2.f, 3.f}, b = a;
  const std::vector<float> g1{0.5f, -0.25f, 1.f}, g2{-0.1f, 0.3f, 0.2f};
  Adam<float> one({.lr = 1e-3, .amsgrad = true}), two({.lr = 1e-3, .amsgrad = true});
  one.step(std::span<float>(a), std::span<const float>(g1));
  two.step(std::span<float>(b), std::span<const float>(g1));
  Adam<float> restored({.lr = 1e-3, .amsgrad = true});
  restored.set_state(one.step_count(), {one.exp_avg().begin(), one.exp_avg().end()},
                     {one.exp_avg_sq().begin(), one.exp_avg_sq().end()},
                     {one.max_exp_avg_sq().begin(), one.max_exp_avg_sq().end()});
  std::vector<float> c = a;
  one.step(std::span<float>(a), std::span<const float>(g2));
  restored.step(std::span<float>(c), std::span<const float>(g2));
  for (std::size_t i = 0; i < a.size(); ++i) CHECK(a[i] == c[i]);

  std::vector<float> shorter{1.f, 2.f};
  CHECK_THROWS_AS(two.step(std::span<float>(shorter), std::span<const float>(g1)), shape_error);
  CHECK_THROWS_AS(two.step(std::span<float>(shorter), std::span<const float>(g1.data(), 2)), shape_error);
  CHECK_THROWS_AS(restored.set_state(1, {1.f}, {1.f, 2.f}, {1.f}), shape_error);
  CHECK_THROWS_AS(Adam<float>({.lr = -1.0}), value_error);
  CHECK_THROWS_AS(Adam<float>({.beta1 = 1.0}), value_error);
  CHECK_THROWS_AS(Adam<float>({.beta2 = -0.1}), value_error);
  CHECK_THROWS_AS(Adam<float>({.eps = std::numeric_limits<double>::quiet_NaN()}), value_error);
  CHECK_THROWS_AS(Adam<float>({.weight_decay = -1e-4}), value_error);
  two.reset();
  CHECK(two.step_count() == 0);
  two.step(std::span<float>(shorter), std::span<const float>(g1.data(), 2));  // a reset state takes any size
}

TEST_CASE("Adam and SGD step a Model's parameter and gradient buffers") {
  using Net = nn::Linear<2, 1, double>;
  nn::Model<Net> model(Net{}, 1);
  const std::vector<double> before(model.parameters().begin(), model.parameters().end());
  for (auto& g : model.gradients()) g = 1.0;
  Adam<double> adam({.lr = 0.1});
  adam.step(model);
  for (std::size_t i = 0; i < before.size(); ++i)
    CHECK(model.parameters()[i] == doctest::Approx(before[i] - 0.1 / (1.0 + 1e-8)));
  SGD<double> sgd({.lr = 0.5});
  sgd.step(model);
  for (std::size_t i = 0; i < before.size(); ++i)
    CHECK(model.parameters()[i] == doctest::Approx(before[i] - 0.1 / (1.0 + 1e-8) - 0.5));
}

TEST_CASE("SGD: plain, momentum with dampening and weight decay, Nesterov") {
  {
    std::vector<double> p{1.0, -1.0};
    SGD<double> sgd({.lr = 0.1});
    sgd.step(std::span<double>(p), std::span<const double>(std::vector<double>{2.0, 0.5}));
    CHECK(p[0] == doctest::Approx(0.8));
    CHECK(p[1] == doctest::Approx(-1.05));
    CHECK_FALSE(sgd.has_momentum_buffer());
  }
  const std::vector<double> g1{2.0, 0.5}, g2{-1.0, 1.0};
  {
    const double lr = 0.1, mom = 0.9, damp = 0.1, wd = 0.01;
    std::vector<double> p{1.0, -1.0};
    SGD<double> sgd({.lr = lr, .momentum = mom, .dampening = damp, .weight_decay = wd});
    sgd.step(std::span<double>(p), std::span<const double>(g1));
    // first step: buf = d = g + wd p (no dampening on the first step)
    const double d10 = 2.0 + wd * 1.0, d11 = 0.5 + wd * -1.0;
    const double p10 = 1.0 - lr * d10, p11 = -1.0 - lr * d11;
    CHECK(p[0] == doctest::Approx(p10).epsilon(1e-14));
    CHECK(p[1] == doctest::Approx(p11).epsilon(1e-14));
    REQUIRE(sgd.has_momentum_buffer());
    CHECK(sgd.momentum_buffer()[0] == doctest::Approx(d10));
    sgd.step(std::span<double>(p), std::span<const double>(g2));
    const double b20 = mom * d10 + (1 - damp) * (-1.0 + wd * p10);
    const double b21 = mom * d11 + (1 - damp) * (1.0 + wd * p11);
    CHECK(p[0] == doctest::Approx(p10 - lr * b20).epsilon(1e-14));
    CHECK(p[1] == doctest::Approx(p11 - lr * b21).epsilon(1e-14));
  }
  {
    const double lr = 0.1, mom = 0.5;
    std::vector<double> p{1.0, -1.0};
    SGD<double> sgd({.lr = lr, .momentum = mom, .nesterov = true});
    sgd.step(std::span<double>(p), std::span<const double>(g1));
    // buf = g1; step direction g1 + mom * buf
    CHECK(p[0] == doctest::Approx(1.0 - lr * (2.0 + mom * 2.0)));
    sgd.step(std::span<double>(p), std::span<const double>(g2));
    const double buf = mom * 2.0 + -1.0;
    CHECK(p[0] == doctest::Approx(1.0 - lr * (2.0 + mom * 2.0) - lr * (-1.0 + mom * buf)));

    SGD<double> restored({.lr = lr, .momentum = mom, .nesterov = true});
    restored.set_momentum_buffer({sgd.momentum_buffer().begin(), sgd.momentum_buffer().end()});
    std::vector<double> q = p;
    sgd.step(std::span<double>(p), std::span<const double>(g1));
    restored.step(std::span<double>(q), std::span<const double>(g1));
    CHECK(p == q);
  }
  CHECK_THROWS_AS(SGD<float>({.lr = 0.1, .nesterov = true}), value_error);
  CHECK_THROWS_AS(SGD<float>({.lr = 0.1, .momentum = 0.9, .dampening = 0.1, .nesterov = true}), value_error);
  CHECK_THROWS_AS(SGD<float>({.lr = -0.1}), value_error);
  CHECK_THROWS_AS(SGD<float>({.momentum = -0.5}), value_error);
  SGD<float> sgd({.lr = 0.1, .momentum = 0.9});
  std::vector<float> p3{1, 2, 3}, p2{1, 2};
  const std::vector<float> g3{1, 1, 1};
  sgd.step(std::span<float>(p3), std::span<const float>(g3));
  CHECK_THROWS_AS(sgd.step(std::span<float>(p2), std::span<const float>(g3.data(), 2)), shape_error);
  CHECK_THROWS_AS(sgd.step(std::span<float>(p3), std::span<const float>(g3.data(), 2)), shape_error);
}

TEST_CASE("clip_grad_norm: above and below the maximum, infinity and 1-norms, non-finite norms") {
  std::vector<double> g{3.0, -4.0};
  CHECK(clip_grad_norm(std::span<double>(g), 10.0) == doctest::Approx(5.0));
  CHECK(g[0] == 3.0);  // coefficient 10 / 5.000001 clamped to 1
  CHECK(g[1] == -4.0);
  CHECK(clip_grad_norm(std::span<double>(g), 1.0) == doctest::Approx(5.0));
  CHECK(g[0] == doctest::Approx(3.0 / (5.0 + 1e-6)).epsilon(1e-14));
  CHECK(g[1] == doctest::Approx(-4.0 / (5.0 + 1e-6)).epsilon(1e-14));

  std::vector<float> h{-7.f, 2.f, 3.f};
  CHECK(clip_grad_norm(std::span<float>(h), 3.5, std::numeric_limits<double>::infinity()) == 7.0);
  CHECK(h[0] == doctest::Approx(-7.0 * 3.5 / 7.000001));
  CHECK(h[1] == doctest::Approx(2.0 * 3.5 / 7.000001));

  std::vector<double> k{1.0, -2.0, 3.0};
  CHECK(clip_grad_norm(std::span<double>(k), 100.0, 1.0) == doctest::Approx(6.0));
  CHECK(clip_grad_norm(std::span<double>(k), 100.0, 3.0) == doctest::Approx(std::cbrt(36.0)));
  CHECK(k[2] == 3.0);

  std::vector<double> bad{1.0, std::numeric_limits<double>::quiet_NaN()};
  CHECK_THROWS_AS(clip_grad_norm(std::span<double>(bad), 1.0, 2.0, true), value_error);
  CHECK(bad[0] == 1.0);
  CHECK(std::isnan(clip_grad_norm(std::span<double>(bad), 1.0)));
  CHECK(std::isnan(bad[0]));  // as torch: scaled by a NaN coefficient
  std::vector<double> inf{1.0, std::numeric_limits<double>::infinity()};
  CHECK_THROWS_AS(clip_grad_norm(std::span<double>(inf), 1.0, 2.0, true), value_error);
  CHECK(std::isinf(clip_grad_norm(std::span<double>(inf), 1.0)));
  CHECK(inf[0] == 0.0);

  CHECK(clip_grad_norm(std::span<double>(), 1.0) == 0.0);
  CHECK_THROWS_AS(clip_grad_norm(std::span<double>(g), 1.0, 0.0), value_error);
  CHECK_THROWS_AS(clip_grad_norm(std::span<double>(g), 1.0, -2.0), value_error);

  // The total norm spans everything (accumulated in double): 10^6 values of 1e-3 have L2 norm 1.
  std::vector<float> many(1000000, 1e-3f);
  CHECK(clip_grad_norm(std::span<float>(many), 0.5) == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(many[123] == doctest::Approx(0.5e-3).epsilon(1e-5));
}

// The AVX-512 loops (vector_kernels.hpp) against the scalar loops they replace, written out here: Adam's float update
// must match bit for bit at every length (whole blocks of 16 and the masked remainder), with and without weight
// decay; the sum of squares must match a long-double sum to 1e-12 relative (rounding of up to 1e5 terms in double;
// a value left out would be off by 1e-6 or more) and give the same value on every call.
TEST_CASE("Adam's and the 2-norm's vector loops: Adam bit for bit the scalar loop, the norm to 1e-12") {
  if (!detail::optim_avx512_supported()) {
    MESSAGE("no AVX-512 on this CPU: the scalar loops run, which the other cases check");
    return;
  }
  Rng rng(11);
  for (const double wd : {0.0, 0.01}) {
    for (const std::size_t n : {std::size_t{1}, std::size_t{15}, std::size_t{16}, std::size_t{17}, std::size_t{40},
                                std::size_t{1000}, std::size_t{4099}}) {
      std::vector<float> p(n), g(n), pr, m(n, 0.f), v(n, 0.f);
      for (std::size_t i = 0; i < n; ++i) {
        p[i] = static_cast<float>(rng.normal());
        g[i] = static_cast<float>(rng.normal()) * (i % 7 == 0 ? 1e-6f : 1.f);
      }
      pr = p;
      Adam<float> adam(AdamOptions{.lr = 1e-3, .weight_decay = wd});
      const float b1 = 0.9f, b2 = 0.999f, omb1 = static_cast<float>(1.0 - 0.9), omb2 = static_cast<float>(1.0 - 0.999);
      for (int step = 1; step <= 3; ++step) {
        for (std::size_t i = 0; i < n; ++i) g[i] = g[i] * 0.5f + static_cast<float>(step) * 1e-3f;
        adam.step(std::span<float>(p), std::span<const float>(g));
        const double bc1 = 1.0 - std::pow(0.9, step), bc2 = 1.0 - std::pow(0.999, step);
        const float bc2s = static_cast<float>(std::sqrt(bc2)), nss = static_cast<float>(-(1e-3 / bc1));
        for (std::size_t i = 0; i < n; ++i) {
          const float grad = wd != 0.0 ? std::fma(pr[i], static_cast<float>(wd), g[i]) : g[i];
          m[i] = std::fma(grad, omb1, m[i] * b1);
          v[i] = std::fma(omb2 * grad, grad, v[i] * b2);
          const float denom = std::sqrt(v[i]) / bc2s + 1e-8f;
          pr[i] = pr[i] + nss * m[i] / denom;
        }
        bool same = true;
        for (std::size_t i = 0; i < n; ++i)
          same = same && p[i] == pr[i] && adam.exp_avg()[i] == m[i] && adam.exp_avg_sq()[i] == v[i];
        CHECK_MESSAGE(same, "n = " << n << ", weight decay " << wd << ", step " << step);
      }
    }
  }
  for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{7}, std::size_t{33}, std::size_t{100003}}) {
    std::vector<float> g(n);
    for (auto& x : g) x = static_cast<float>(rng.normal()) * 3.f;
    long double ref = 0;
    for (float x : g) ref += static_cast<long double>(x) * static_cast<long double>(x);
    const double got = detail::sum_of_squares(std::span<const float>(g));
    CHECK(got == doctest::Approx(static_cast<double>(ref)).epsilon(1e-12));  // a sum of 1e5 terms: ~1e-14 typical
    CHECK(detail::sum_of_squares(std::span<const float>(g)) == got);
  }
}

TEST_CASE("StepLR: torch's sequence, chained, and applied to an optimiser") {
  StepLR s(1.0, 2, 0.5);
  CHECK(s.lr() == 1.0);
  CHECK(s.last_epoch() == 0);
  const std::vector<double> expected{1.0, 0.5, 0.5, 0.25, 0.25, 0.125};  // after steps 1..6
  for (double e : expected) CHECK(s.step() == e);
  CHECK(s.last_epoch() == 6);
  CHECK(s.closed_form_lr() == 0.125);

  // FreeMo's paper-era schedule: 1e-4 x 0.95 every 10k steps.
  Adam<float> adam({.lr = 1e-4});
  StepLR freemo(adam, 10000, 0.95);
  for (int i = 0; i < 25000; ++i) freemo.step(adam);
  CHECK(adam.lr() == doctest::Approx(1e-4 * 0.95 * 0.95).epsilon(1e-15));
  CHECK(freemo.lr() == adam.lr());
  CHECK(freemo.closed_form_lr() == doctest::Approx(freemo.lr()).epsilon(1e-15));

  StepLR copy(1e-4, 10000, 0.95);
  copy.restore(freemo.last_epoch(), freemo.lr());
  for (int i = 0; i < 5000; ++i) {
    freemo.step();
    copy.step();
  }
  CHECK(copy.lr() == freemo.lr());
  CHECK(copy.lr() == doctest::Approx(1e-4 * 0.95 * 0.95 * 0.95).epsilon(1e-15));

  CHECK_THROWS_AS(StepLR(1.0, 0), value_error);
  CHECK_THROWS_AS(StepLR(-1.0, 10), value_error);
  CHECK_THROWS_AS(s.restore(-1, 1.0), value_error);
}

}  // namespace test_optim
