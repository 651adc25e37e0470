// Losses and the reparameterisation: hand-computed values, central-difference gradients, shape errors.
#include <doctest/doctest.h>

#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/loss.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_loss {

using namespace freemo;
using namespace freemo::nn;

namespace {
Tensor<double> make(const Shape& shape, std::initializer_list<double> values) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  std::size_t i = 0;
  for (double v : values) t.data()[i++] = v;
  REQUIRE(i == t.size());
  return t;
}
Tensor<double> random_tensor(const Shape& shape, Rng& rng, double scale = 1.0) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  for (auto& v : t) v = scale * rng.normal();
  return t;
}
std::span<const double> span_of(const Tensor<double>& t) { return {t.data(), t.size()}; }
Tensor<double> from_span(std::span<const double> v, const Shape& shape) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  std::copy(v.begin(), v.end(), t.data());
  return t;
}
}  // namespace

TEST_CASE("mse_loss: mean of squared errors, masked mean, empty selection") {
  const auto p = make({2, 2}, {1.0, 2.0, 3.0, 4.0});
  const auto t = make({2, 2}, {0.0, 4.0, 3.0, 1.0});
  Tensor<double> g;
  // errors 1, -2, 0, 3 -> squares 1, 4, 0, 9 -> mean 14/4
  CHECK(mse_loss(p, t, &g) == doctest::Approx(3.5));
  CHECK(g(0, 0) == doctest::Approx(2.0 * 1 / 4));
  CHECK(g(0, 1) == doctest::Approx(2.0 * -2 / 4));
  CHECK(g(1, 0) == 0.0);
  CHECK(g(1, 1) == doctest::Approx(2.0 * 3 / 4));

  const auto mask = make({2, 2}, {1.0, 0.0, 0.0, 1.0});  // selects errors 1 and 3 -> (1 + 9) / 2
  CHECK(mse_loss(p, t, &g, &mask) == doctest::Approx(5.0));
  CHECK(g(0, 0) == doctest::Approx(1.0));
  CHECK(g(0, 1) == 0.0);
  CHECK(g(1, 0) == 0.0);
  CHECK(g(1, 1) == doctest::Approx(3.0));

  const auto none = make({2, 2}, {0.0, 0.0, 0.0, 0.0});
  CHECK(mse_loss(p, t, &g, &none) == 0.0);
  for (double v : g) CHECK(v == 0.0);
  CHECK(mse_loss(p, t, nullptr) == doctest::Approx(3.5));

  // float works and the confidence-style mask (conf >= 0.01 turned into 0/1) selects as pred[mask]
  Tensor<float> pf = {1.f, 2.f, 3.f};
  Tensor<float> tf = {1.f, 0.f, 0.f};
  Tensor<float> mf = {1.f, 1.f, 0.f};
  CHECK(mse_loss(pf, tf, nullptr, &mf) == doctest::Approx(2.0f));
}

TEST_CASE("l1_loss: mean absolute error, sign gradient, 0 at equality") {
  const auto p = make({4}, {1.0, 2.0, 3.0, -1.0});
  const auto t = make({4}, {0.0, 4.0, 3.0, 1.0});
  Tensor<double> g;
  CHECK(l1_loss(p, t, &g) == doctest::Approx((1.0 + 2 + 0 + 2) / 4));
  CHECK(g(0) == doctest::Approx(0.25));
  CHECK(g(1) == doctest::Approx(-0.25));
  CHECK(g(2) == 0.0);
  CHECK(g(3) == doctest::Approx(-0.25));
  const auto mask = make({4}, {0.0, 1.0, 1.0, 0.0});
  CHECK(l1_loss(p, t, &g, &mask) == doctest::Approx(1.0));
  CHECK(g(1) == doctest::Approx(-0.5));
  CHECK(g(0) == 0.0);
}

TEST_CASE("mse_loss and l1_loss gradients match central differences") {
  Rng rng(3);
  const Shape shape{3, 5};
  const auto p = random_tensor(shape, rng);
  const auto t = random_tensor(shape, rng);
  Tensor<double> mask = Tensor<double>::from_shape(shape);
  for (auto& v : mask) v = rng.uniform01() < 0.5 ? 0.0 : 1.0;
  for (const Tensor<double>* m : std::vector<const Tensor<double>*>{nullptr, &mask}) {
    Tensor<double> g;
    (void)mse_loss(p, t, &g, m);
    auto f = [&](std::span<const double> v) { return mse_loss(from_span(v, shape), t, nullptr, m); };
    auto r = check_gradient(f, span_of(p), span_of(g), "mse pred");
    INFO(r);
    CHECK(r.passed);
    (void)l1_loss(p, t, &g, m);
    auto f1 = [&](std::span<const double> v) { return l1_loss(from_span(v, shape), t, nullptr, m); };
    auto r1 = check_gradient(f1, span_of(p), span_of(g), "l1 pred");
    INFO(r1);
    CHECK(r1.passed);
  }
}

TEST_CASE("kl_standard_normal matches the closed form and its gradients") {
  // Row 0: mu = (0, 1), logvar = (0, log 2): KL = 0.5 * [(1 + 0 - 1 - 0)... per dim: 0.5*(sigma^2 + mu^2 - 1 - log sigma^2)
  //   dim0: 0.5*(1 + 0 - 1 - 0) = 0; dim1: 0.5*(2 + 1 - 1 - log 2) = 1 - 0.5 log 2
  // Row 1: mu = (2, 0), logvar = (-1, 0): dim0: 0.5*(e^-1 + 4 - 1 + 1) = 0.5 e^-1 + 2; dim1: 0
  const auto mu = make({2, 2}, {0.0, 1.0, 2.0, 0.0});
  const auto lv = make({2, 2}, {0.0, std::log(2.0), -1.0, 0.0});
  const double kl0 = 1.0 - 0.5 * std::log(2.0);
  const double kl1 = 0.5 * std::exp(-1.0) + 2.0;
  const auto rows = kl_standard_normal_rows(mu, lv);
  REQUIRE(rows.shape() == std::vector<std::size_t>{2});
  CHECK(rows(0) == doctest::Approx(kl0));
  CHECK(rows(1) == doctest::Approx(kl1));
  Tensor<double> gmu, glv;
  CHECK(kl_standard_normal(mu, lv, &gmu, &glv) == doctest::Approx((kl0 + kl1) / 2));
  CHECK(gmu(1, 0) == doctest::Approx(2.0 / 2));
  CHECK(glv(0, 1) == doctest::Approx(0.5 * (2.0 - 1.0) / 2));

  // Leading dimensions are all rows: (2, 3, 4) has 6 rows.
  Rng rng(11);
  const Shape shape{2, 3, 4};
  const auto m3 = random_tensor(shape, rng);
  const auto l3 = random_tensor(shape, rng, 0.5);
  const auto per_row = kl_standard_normal_rows(m3, l3);
  REQUIRE(per_row.size() == 6);
  double mean = 0.0;
  for (std::size_t r = 0; r < 6; ++r) {
    double kl = 0.0;  // 0.5 * sum(sigma^2 + mu^2 - 1 - log sigma^2)
    for (std::size_t d = 0; d < 4; ++d) {
      const double m = m3.data()[r * 4 + d], l = l3.data()[r * 4 + d];
      kl += 0.5 * (std::exp(l) + m * m - 1.0 - l);
    }
    CHECK(per_row(r) == doctest::Approx(kl).epsilon(1e-12));
    mean += kl / 6;
  }
  CHECK(kl_standard_normal(m3, l3, &gmu, &glv) == doctest::Approx(mean).epsilon(1e-12));
  auto f_mu = [&](std::span<const double> v) { return kl_standard_normal(from_span(v, shape), l3, nullptr, nullptr); };
  auto f_lv = [&](std::span<const double> v) { return kl_standard_normal(m3, from_span(v, shape), nullptr, nullptr); };
  auto r1 = check_gradient(f_mu, span_of(m3), span_of(gmu), "mu");
  INFO(r1);
  CHECK(r1.passed);
  auto r2 = check_gradient(f_lv, span_of(l3), span_of(glv), "logvar");
  INFO(r2);
  CHECK(r2.passed);

  // The minimum: mu = 0, logvar = 0 gives exactly 0.
  Tensor<double> zeros = Tensor<double>::from_shape({3, 2});
  zeros.fill(0.0);
  CHECK(kl_standard_normal(zeros, zeros, &gmu, &glv) == 0.0);
}

TEST_CASE("reparameterize: value and gradients") {
  const auto mu = make({1, 2}, {1.0, -1.0});
  const auto lv = make({1, 2}, {std::log(4.0), 0.0});  // sigma = 2, 1
  const auto eps = make({1, 2}, {0.5, -2.0});
  Tensor<double> z;
  reparameterize(mu, lv, eps, z);
  CHECK(z(0, 0) == doctest::Approx(1.0 + 2.0 * 0.5));
  CHECK(z(0, 1) == doctest::Approx(-1.0 - 2.0));

  Rng rng(5);
  const Shape shape{3, 4};
  const auto m = random_tensor(shape, rng), l = random_tensor(shape, rng, 0.5), e = random_tensor(shape, rng);
  const auto gz = random_tensor(shape, rng);  // L = sum(z * gz)
  Tensor<double> gmu, glv;
  reparameterize_backward(m, l, e, gz, &gmu, &glv);
  auto loss = [&](const Tensor<double>& mm, const Tensor<double>& ll) {
    Tensor<double> zz;
    reparameterize(mm, ll, e, zz);
    double s = 0;
    for (std::size_t i = 0; i < zz.size(); ++i) s += zz.data()[i] * gz.data()[i];
    return s;
  };
  auto r1 = check_gradient([&](std::span<const double> v) { return loss(from_span(v, shape), l); }, span_of(m),
                           span_of(gmu), "mu");
  INFO(r1);
  CHECK(r1.passed);
  auto r2 = check_gradient([&](std::span<const double> v) { return loss(m, from_span(v, shape)); }, span_of(l),
                           span_of(glv), "logvar");
  INFO(r2);
  CHECK(r2.passed);
  reparameterize_backward(m, l, e, gz, nullptr, &glv);  // skipping one gradient is allowed
}

TEST_CASE("standard-normal noise is reproducible and roughly standard") {
  Rng a(42), b(42);
  const auto x = standard_normal<double>({4000}, a);
  Tensor<float> y = Tensor<float>::from_shape({4000});
  fill_standard_normal(y, b);
  double mean = 0, sq = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    CHECK(static_cast<float>(x(i)) == y(i));
    mean += x(i) / 4000;
    sq += x(i) * x(i) / 4000;
  }
  CHECK(std::abs(mean) < 0.1);
  CHECK(std::abs(sq - 1.0) < 0.1);
}

TEST_CASE("loss shape mismatches name the loss and both shapes") {
  Tensor<double> a = Tensor<double>::from_shape({2, 3}), b = Tensor<double>::from_shape({3, 2});
  a.fill(0);
  b.fill(0);
  auto expect = [](auto fn, const char* who) {
    try {
      fn();
      FAIL("no shape_error");
    } catch (const shape_error& e) {
      const std::string msg = e.what();
      INFO(msg);
      CHECK(msg.find(who) != std::string::npos);
      CHECK(msg.find("(2, 3)") != std::string::npos);
      CHECK(msg.find("(3, 2)") != std::string::npos);
    }
  };
  expect([&] { (void)mse_loss(a, b, nullptr); }, "mse_loss");
  expect([&] { (void)l1_loss(a, b, nullptr); }, "l1_loss");
  expect([&] { (void)mse_loss(a, a, nullptr, &b); }, "mse_loss");
  expect([&] { (void)kl_standard_normal(a, b, nullptr, nullptr); }, "kl_standard_normal");
  expect([&] { (void)kl_standard_normal_rows(a, b); }, "kl_standard_normal_rows");
  Tensor<double> z;
  expect([&] { reparameterize(a, a, b, z); }, "reparameterize");
  expect([&] { reparameterize_backward(a, a, a, b, &z, &z); }, "reparameterize_backward");
}

}  // namespace test_loss
