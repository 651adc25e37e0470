// Dropout: identity outside training, keep rate and scale in training, reproducible masks, gradients, settings.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "freemo/nn/dropout.hpp"
#include "freemo/nn/gradcheck.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_dropout {

using namespace freemo;
using namespace freemo::nn;

namespace {
Tensor<double> ramp(const Shape& shape) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  for (std::size_t i = 0; i < t.size(); ++i) t.data()[i] = 1.0 + double(i % 13);
  return t;
}
}  // namespace

TEST_CASE("Dropout is the identity in evaluation, when disabled and for p = 0") {
  const Tensor<double> x = ramp({3, 4, 5});
  Tensor<double> y, gx;
  Dropout<double>::workspace_type ws;
  Dropout<double> d;
  d.forward(Context{false, 3}, {}, x, y, ws);
  CHECK(y == x);
  d.backward({}, nullptr, x, y, x, &gx, ws);
  CHECK(gx == x);

  Dropout<double> off;
  off.enabled = false;
  off.forward(Context{true, 3}, {}, x, y, ws);
  CHECK(y == x);
  Dropout<double> zero;
  zero.p = 0;
  zero.forward(Context{true, 3}, {}, x, y, ws);
  CHECK(y == x);
  CHECK_FALSE(zero.active(Context{true, 3}));
  CHECK(d.active(Context{true, 3}));
  CHECK(Dropout<>::type_name() == "Dropout");
}

TEST_CASE("Dropout keeps 1 - p of the elements, scaled by 1 / (1 - p)") {
  const std::size_t n = 200000;
  Tensor<double> x = Tensor<double>::from_shape({n / 100, 100});
  x.fill(2.0);
  for (double p : {0.2, 0.5, 0.9}) {
    Dropout<double> d;
    d.p = p;
    Tensor<double> y;
    Dropout<double>::workspace_type ws;
    d.forward(Context{true, 42}, {}, x, y, ws);
    std::size_t kept = 0, wrong = 0;
    double sum = 0;
    for (double v : y) {
      if (v != 0) {
        ++kept;
        if (std::abs(v - 2.0 / (1.0 - p)) > 1e-12) ++wrong;
      }
      sum += v;
    }
    const double rate = double(kept) / double(n);
    const double sigma = std::sqrt(p * (1 - p) / double(n));
    INFO("p = " << p << ", keep rate " << rate);
    CHECK(wrong == 0);
    CHECK(std::abs(rate - (1 - p)) < 6 * sigma);
    // The expectation is preserved: mean(y) = mean(x).
    CHECK(std::abs(sum / double(n) - 2.0) < 6 * 2.0 / (1 - p) * sigma);
  }
  // Dropping is independent of position: both halves of the tensor lose about as much.
  Dropout<float> d;
  Tensor<float> xf = Tensor<float>::from_shape({2, n / 2});
  xf.fill(1.0f);
  Tensor<float> yf;
  Dropout<float>::workspace_type ws;
  d.forward(Context{true, 7}, {}, xf, yf, ws);
  std::size_t first = 0, second = 0;
  for (std::size_t i = 0; i < n / 2; ++i) {
    first += yf(0, i) != 0.0f;
    second += yf(1, i) != 0.0f;
  }
  CHECK(std::abs(double(first) - double(second)) < 6 * std::sqrt(0.25 * double(n)));
}

TEST_CASE("Dropout masks are reproducible from the context seed") {
  const Tensor<double> x = ramp({8, 50});
  Dropout<double> d;
  Tensor<double> a, b, c;
  Dropout<double>::workspace_type ws;
  d.forward(Context{true, 5}, {}, x, a, ws);
  d.forward(Context{true, 5}, {}, x, b, ws);
  d.forward(Context{true, 6}, {}, x, c, ws);
  CHECK(a == b);
  CHECK(a != c);
  // Children of one context draw different masks.
  const Context parent{true, 5};
  d.forward(parent.child(0), {}, x, b, ws);
  d.forward(parent.child(1), {}, x, c, ws);
  CHECK(b != c);
}

TEST_CASE("Dropout gradients: the mask in training, the identity otherwise") {
  Dropout<double> d;
  d.p = 0.3;
  for (bool training : {true, false}) {
    GradcheckOptions opt;
    opt.training = training;
    auto r = gradcheck(d, {6, 7}, opt);
    INFO((training ? "training: " : "eval: ") << r);
    CHECK(r.passed);
    CHECK(r.checked == 42);
  }
  // The backward mask is the forward mask: gx = y / x elementwise for x != 0.
  const Tensor<double> x = ramp({4, 25});
  Tensor<double> y, gx;
  Dropout<double>::workspace_type ws;
  d.forward(Context{true, 9}, {}, x, y, ws);
  Tensor<double> ones = y;
  ones.fill(1.0);
  d.backward({}, nullptr, x, y, ones, &gx, ws);
  for (std::size_t i = 0; i < x.size(); ++i) CHECK(gx.data()[i] == doctest::Approx(y.data()[i] / x.data()[i]));
}

TEST_CASE("Dropout settings") {
  const Tensor<double> x = ramp({2, 10});
  Tensor<double> y;
  Dropout<double>::workspace_type ws;
  for (double p : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    Dropout<double> d;
    d.p = p;
    CHECK_THROWS_AS(d.forward(Context{true, 1}, {}, x, y, ws), value_error);
    CHECK_THROWS_AS(d.forward(Context{false, 1}, {}, x, y, ws), value_error);
  }
  // p = 1, as torch: everything is dropped, no infinities or NaNs.
  Dropout<double> all;
  all.p = 1;
  all.forward(Context{true, 1}, {}, x, y, ws);
  for (double v : y) CHECK(v == 0.0);
  Tensor<double> gx;
  all.backward({}, nullptr, x, y, x, &gx, ws);
  for (double v : gx) CHECK(v == 0.0);
  all.forward(Context{false, 1}, {}, x, y, ws);
  CHECK(y == x);
}

}  // namespace test_dropout
