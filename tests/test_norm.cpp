// LayerNorm and BatchNorm1d: hand-computed normalisation, running statistics after two training steps, both modes'
// gradients, names, initialisation and shape errors.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/norm.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_norm {

using namespace freemo;
using namespace freemo::nn;

namespace {

Tensor<double> filled(const Shape& shape, const std::vector<double>& values) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  REQUIRE(t.size() == values.size());
  for (std::size_t i = 0; i < values.size(); ++i) t.data()[i] = values[i];
  return t;
}

template <class L>
void check_gradients(const L& layer, const Shape& shape, bool training) {
  GradcheckOptions opt;
  opt.training = training;
  auto r = gradcheck(layer, shape, opt);
  INFO(L::type_name() << " " << shape_string(shape) << (training ? " training: " : " eval: ") << r);
  CHECK(r.passed);
  CHECK(r.checked == element_count(shape) + L::parameter_count);
}

}  // namespace

TEST_CASE("LayerNorm normalises the last dimension with the biased variance") {
  using LN = LayerNorm<4, double>;
  // Row 0 = [1, 2, 3, 4]: mean 2.5, biased variance 1.25. Row 1 is constant: variance 0, so y = bias.
  const Tensor<double> x = filled({2, 1, 4}, {1, 2, 3, 4, 5, 5, 5, 5});
  std::vector<double> p = {1, 2, 0.5, -1, /* bias */ 0, 1, 0, 3};
  Tensor<double> y;
  LN::workspace_type ws;
  LN{}.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, y, ws);
  REQUIRE(y.shape() == x.shape());
  const double s = std::sqrt(1.25 + 1e-5);
  const double expected0[4] = {-1.5 / s * 1, -0.5 / s * 2 + 1, 0.5 / s * 0.5, 1.5 / s * -1 + 3};
  for (std::size_t i = 0; i < 4; ++i) CHECK(y(0, 0, i) == doctest::Approx(expected0[i]).epsilon(1e-12));
  for (std::size_t i = 0; i < 4; ++i) CHECK(y(1, 0, i) == doctest::Approx(p[4 + i]).epsilon(1e-12));

  LN eps0;
  eps0.eps = 0;
  eps0.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, y, ws);
  CHECK(y(0, 0, 0) == doctest::Approx(-1.5 / std::sqrt(1.25)).epsilon(1e-14));
  LN bad;
  bad.eps = -1;
  CHECK_THROWS_AS(bad.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, y, ws), value_error);
}

TEST_CASE("LayerNorm names, initialisation and gradients") {
  Model<LayerNorm<512>> model;
  REQUIRE(model.table().parameters.size() == 2);
  CHECK(model.table().parameters[0].name == "weight");
  CHECK(model.table().parameters[0].shape == Shape{512});
  CHECK(model.table().parameters[1].name == "bias");
  for (float v : model.parameter("weight").values) CHECK(v == 1.0f);
  for (float v : model.parameter("bias").values) CHECK(v == 0.0f);
  CHECK(LayerNorm<512>::type_name() == "LayerNorm<512>");

  check_gradients(LayerNorm<5, double>{}, {2, 3, 5}, false);
  check_gradients(LayerNorm<6, double>{}, {4, 6}, false);
  check_gradients(LayerNorm<7, double>{}, {7}, false);
}

TEST_CASE("LayerNorm shape errors") {
  Model<LayerNorm<8>> model;
  Tensor<float> y;
  LayerNorm<8>::workspace_type ws;
  try {
    model.forward({}, Tensor<float>::from_shape({3, 7}), y, ws);
    FAIL("no shape_error");
  } catch (const shape_error& e) {
    const std::string m = e.what();
    CHECK(m.find("LayerNorm<8>") != std::string::npos);
    CHECK(m.find("(3, 7)") != std::string::npos);
    CHECK(m.find("(..., 8)") != std::string::npos);
  }
}

TEST_CASE("BatchNorm1d training mode: batch statistics and torch's running update, by hand") {
  using BN = BatchNorm1d<2, double>;
  std::vector<double> p = {1, 1, 0, 0};  // weight 1, bias 0
  std::vector<double> buffers = {0, 0, 1, 1};
  BN bn;
  bn.eps = 0;
  BN::workspace_type ws;
  Tensor<double> y;
  const Weights<double> w{p.data(), buffers.data(), buffers.data()};

  // (B=2, C=2, L=2). Channel 0 holds 1, 2, 3, 4 (mean 2.5, biased var 1.25, unbiased 5/3);
  // channel 1 holds 0, 0, 2, 2 (mean 1, biased var 1, unbiased 4/3).
  const Tensor<double> x1 = filled({2, 2, 2}, {1, 2, 0, 0, 3, 4, 2, 2});
  bn.forward(Context{true, 0}, w, x1, y, ws);
  const double s = std::sqrt(1.25);
  CHECK(y(0, 0, 0) == doctest::Approx(-1.5 / s));
  CHECK(y(1, 0, 1) == doctest::Approx(1.5 / s));
  CHECK(y(0, 1, 0) == doctest::Approx(-1.0));
  CHECK(y(1, 1, 1) == doctest::Approx(1.0));
  // running = 0.9 running + 0.1 batch: mean [0.25, 0.1], var [0.9 + 0.1 * 5/3, 0.9 + 0.1 * 4/3].
  CHECK(buffers[0] == doctest::Approx(0.25));
  CHECK(buffers[1] == doctest::Approx(0.1));
  CHECK(buffers[2] == doctest::Approx(1.0 + 1.0 / 15.0));
  CHECK(buffers[3] == doctest::Approx(1.0 + 1.0 / 30.0));

  // Second step, channels swapped: channel 0 mean 1 (unbiased 4/3), channel 1 mean 2.5 (unbiased 5/3).
  const Tensor<double> x2 = filled({2, 2, 2}, {0, 0, 1, 2, 2, 2, 3, 4});
  bn.forward(Context{true, 1}, w, x2, y, ws);
  CHECK(buffers[0] == doctest::Approx(0.325));                             // 0.9 * 0.25 + 0.1 * 1
  CHECK(buffers[1] == doctest::Approx(0.34));                              // 0.9 * 0.1 + 0.1 * 2.5
  CHECK(buffers[2] == doctest::Approx(0.9 * (1.0 + 1.0 / 15) + 0.4 / 3));  // 1.0933...
  CHECK(buffers[3] == doctest::Approx(0.9 * (1.0 + 1.0 / 30) + 0.5 / 3));  // 1.0966...

  // Without Weights::running the statistics are left alone.
  const std::vector<double> before = buffers;
  bn.forward(Context{true, 2}, Weights<double>{p.data(), buffers.data(), nullptr}, x1, y, ws);
  CHECK(buffers == before);

  // Evaluation mode: the running statistics, an affine map y = (x - rm) / sqrt(rv + eps) * weight + bias.
  std::vector<double> q = {2, -1, 0.5, 3};
  BN ev;  // eps 1e-5
  ev.forward(Context{false, 0}, Weights<double>{q.data(), buffers.data(), nullptr}, x1, y, ws);
  for (std::size_t b = 0; b < 2; ++b)
    for (std::size_t c = 0; c < 2; ++c)
      for (std::size_t t = 0; t < 2; ++t)
        CHECK(y(b, c, t) ==
              doctest::Approx((x1(b, c, t) - buffers[c]) / std::sqrt(buffers[2 + c] + 1e-5) * q[c] + q[2 + c]));
  CHECK(buffers == before);
}

TEST_CASE("BatchNorm1d on (batch, channels) and inside a Model") {
  using BN = BatchNorm1d<3>;
  Model<BN> model;
  const auto& t = model.table();
  REQUIRE(t.parameters.size() == 2);
  REQUIRE(t.buffers.size() == 2);
  CHECK(t.parameters[0].name == "weight");
  CHECK(t.parameters[1].name == "bias");
  CHECK(t.buffers[0].name == "running_mean");
  CHECK(t.buffers[0].shape == Shape{3});
  CHECK(t.buffers[1].name == "running_var");
  CHECK(t.buffers[1].offset == 3);
  static_assert(BN::buffer_count == 6);
  for (float v : model.buffer("running_mean").values) CHECK(v == 0.0f);
  for (float v : model.buffer("running_var").values) CHECK(v == 1.0f);
  CHECK(BN::type_name() == "BatchNorm1d<3>");

  // Channel c of the (4, 3) input holds c, c + 2, c + 4, c + 6: mean c + 3, unbiased variance 20 / 3.
  Tensor<float> x = Tensor<float>::from_shape({4, 3});
  for (std::size_t b = 0; b < 4; ++b)
    for (std::size_t c = 0; c < 3; ++c) x(b, c) = float(c + 2 * b);
  Tensor<float> y;
  BN::workspace_type ws;
  model.forward(Context{true, 0}, x, y, ws);  // const forward: statistics unchanged
  CHECK(model.buffer("running_mean").values[2] == 0.0f);
  model.train_forward(Context{true, 0}, x, y, ws);
  for (std::size_t c = 0; c < 3; ++c) {
    CHECK(model.buffer("running_mean").values[c] == doctest::Approx(0.1 * (c + 3.0)));
    CHECK(model.buffer("running_var").values[c] == doctest::Approx(0.9 + 0.1 * 20.0 / 3.0));
    // biased variance 5: y = (x - mean) / sqrt(5 + eps)
    CHECK(y(0, c) == doctest::Approx(-3.0 / std::sqrt(5.0 + 1e-5)));
  }
  model.train_forward(Context{false, 0}, x, y, ws);  // evaluation: nothing changes
  CHECK(model.buffer("running_mean").values[0] == doctest::Approx(0.3));
  CHECK(model.buffer("running_mean").values[1] == doctest::Approx(0.4));
}

TEST_CASE("BatchNorm1d passes gradient checks in both modes") {
  for (bool training : {true, false}) {
    check_gradients(BatchNorm1d<3, double>{}, {4, 3}, training);
    check_gradients(BatchNorm1d<3, double>{}, {3, 3, 4}, training);
    check_gradients(BatchNorm1d<2, double>{}, {2, 2, 1}, training);
    check_gradients(BatchNorm1d<2, double>{}, {1, 2, 3}, training);
  }
  // Evaluation with non-trivial running statistics, checked through the generic checker.
  using BN = BatchNorm1d<2, double>;
  std::vector<double> p = {1.5, -0.7, 0.2, 0.3}, buffers = {0.4, -1.0, 2.0, 0.5};
  const Tensor<double> x = filled({2, 2, 2}, {0.1, -0.3, 0.7, 1.2, -0.5, 0.4, 0.9, -1.1});
  for (bool training : {true, false}) {
    auto loss = [&](std::span<const double> v) {
      std::vector<double> pv(v.begin(), v.begin() + 4);
      Tensor<double> xv = x, y;
      for (std::size_t i = 0; i < 8; ++i) xv.data()[i] = v[4 + i];
      BN::workspace_type ws;
      BN{}.forward(Context{training, 0}, Weights<double>{pv.data(), buffers.data(), nullptr}, xv, y, ws);
      double s = 0;
      for (std::size_t i = 0; i < 8; ++i) s += y.data()[i] * double(i + 1);
      return s;
    };
    Tensor<double> y, gx, gy = filled({2, 2, 2}, {1, 2, 3, 4, 5, 6, 7, 8});
    BN::workspace_type ws;
    const Weights<double> w{p.data(), buffers.data(), nullptr};
    BN{}.forward(Context{training, 0}, w, x, y, ws);
    std::vector<double> g(4, 0.0);
    BN{}.backward(w, g.data(), x, y, gy, &gx, ws);
    std::vector<double> point(p), analytic(g);
    point.insert(point.end(), x.begin(), x.end());
    analytic.insert(analytic.end(), gx.begin(), gx.end());
    auto r = check_gradient(loss, point, analytic);
    INFO((training ? "training: " : "eval: ") << r);
    CHECK(r.passed);
  }
}

TEST_CASE("BatchNorm1d errors") {
  using BN = BatchNorm1d<3, double>;
  std::vector<double> p = {1, 1, 1, 0, 0, 0}, buffers = {0, 0, 0, 1, 1, 1};
  const Weights<double> w{p.data(), buffers.data(), nullptr};
  Tensor<double> y;
  BN::workspace_type ws;
  auto message = [&](const Shape& shape, bool training) -> std::string {
    Tensor<double> x = Tensor<double>::from_shape(shape);
    x.fill(0.5);
    try {
      BN{}.forward(Context{training, 0}, w, x, y, ws);
    } catch (const shape_error& e) {
      return e.what();
    }
    return "no shape_error";
  };
  // torch: "Expected more than 1 value per channel when training".
  CHECK(message({1, 3}, true).find("BatchNorm1d<3>") != std::string::npos);
  CHECK(message({1, 3, 1}, true).find("(1, 3, 1)") != std::string::npos);
  CHECK(message({1, 3}, false) == "no shape_error");
  CHECK(message({1, 3, 2}, true) == "no shape_error");
  const std::string wrong = message({4, 2, 5}, false);
  CHECK(wrong.find("BatchNorm1d<3>") != std::string::npos);
  CHECK(wrong.find("(4, 2, 5)") != std::string::npos);
  CHECK(message({4}, false) != "no shape_error");
  CHECK(message({4, 3, 2, 2}, false) != "no shape_error");

  Tensor<double> x = Tensor<double>::from_shape({2, 3});
  x.fill(1.0);
  CHECK_THROWS_AS(BN{}.forward(Context{false, 0}, Weights<double>{p.data(), nullptr, nullptr}, x, y, ws),
                  value_error);
  BN bad;
  bad.momentum = 1.5;
  CHECK_THROWS_AS(bad.forward(Context{true, 0}, w, x, y, ws), value_error);
}

}  // namespace test_norm
