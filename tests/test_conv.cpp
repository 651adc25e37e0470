// Conv1d: forward against hand-computed cases and a direct convolution written here, gradients in every padding
// mode and stride, parameter names, initialisation, workspace reuse and shape errors.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/model.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_conv {

using namespace freemo;
using namespace freemo::nn;

namespace {

Tensor<double> random_tensor(const Shape& shape, std::uint64_t seed) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  Rng rng(seed);
  for (auto& v : t) v = rng.normal();
  return t;
}

/// The textbook definition: y[b,o,t] = bias[o] + sum_{c,k} w[o,c,k] * xpad[b,c,t*stride+k], where xpad is x with
/// `pad` elements added on both sides (zeros, or the mirror image without the edge).
Tensor<double> direct_conv(const Tensor<double>& x, const std::vector<double>& w, const double* bias,
                           std::size_t out_ch, std::size_t kernel, std::size_t stride, std::size_t pad,
                           bool reflect) {
  const std::size_t B = x.shape()[0], C = x.shape()[1], L = x.shape()[2];
  const std::size_t Lp = L + 2 * pad;
  std::vector<double> xpad(B * C * Lp, 0.0);
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t c = 0; c < C; ++c)
      for (std::size_t j = 0; j < Lp; ++j) {
        const long i = static_cast<long>(j) - static_cast<long>(pad);
        long src = i;
        if (i < 0) src = reflect ? -i : -1;
        if (i >= static_cast<long>(L)) src = reflect ? 2 * static_cast<long>(L) - 2 - i : -1;
        xpad[(b * C + c) * Lp + j] = src < 0 ? 0.0 : x(b, c, static_cast<std::size_t>(src));
      }
  const std::size_t Lo = (Lp - kernel) / stride + 1;
  Tensor<double> y = Tensor<double>::from_shape({B, out_ch, Lo});
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t o = 0; o < out_ch; ++o)
      for (std::size_t t = 0; t < Lo; ++t) {
        double s = bias ? bias[o] : 0.0;
        for (std::size_t c = 0; c < C; ++c)
          for (std::size_t k = 0; k < kernel; ++k)
            s += w[(o * C + c) * kernel + k] * xpad[(b * C + c) * Lp + t * stride + k];
        y(b, o, t) = s;
      }
  return y;
}

template <class Conv>
void check_against_direct(std::size_t batch, std::size_t length, bool bias = true) {
  std::vector<double> p(Conv::parameter_count);
  Rng rng(11);
  for (auto& v : p) v = rng.normal();
  const Tensor<double> x = random_tensor({batch, Conv::in_channels, length}, 3);
  Tensor<double> y;
  typename Conv::workspace_type ws;
  Conv{}.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, y, ws);
  std::vector<double> w(p.begin(), p.begin() + static_cast<long>(Conv::out_channels * Conv::in_channels *
                                                                  Conv::kernel_size));
  const Tensor<double> expected =
      direct_conv(x, w, bias ? p.data() + Conv::bias_offset : nullptr, Conv::out_channels, Conv::kernel_size,
                  Conv::stride, Conv::padding, Conv::padding_mode == PadMode::reflect);
  REQUIRE(y.shape() == expected.shape());
  double err = 0;
  for (std::size_t i = 0; i < y.size(); ++i) err = std::max(err, std::abs(y.data()[i] - expected.data()[i]));
  CHECK(err < 1e-12);
}

template <class Conv>
void check_gradients(const Shape& shape) {
  auto r = gradcheck(Conv{}, shape);
  INFO(Conv::type_name() << " " << shape_string(shape) << ": " << r);
  CHECK(r.passed);
  CHECK(r.checked == element_count(shape) + Conv::parameter_count);
}

}  // namespace

TEST_CASE("Conv1d forward on hand-computed cases") {
  // x = [1, 2, 3, 4], w = [1, 10, 100], bias 0.5, kernel 3.
  Tensor<double> x = Tensor<double>::from_shape({1, 1, 4});
  for (std::size_t i = 0; i < 4; ++i) x(0, 0, i) = double(i + 1);
  std::vector<double> p = {1.0, 10.0, 100.0, 0.5};
  const Weights<double> w{p.data(), nullptr, nullptr};
  Tensor<double> y;

  SUBCASE("no padding") {  // [1 + 20 + 300, 2 + 30 + 400]
    Conv1d<1, 1, 3, 1, 0, PadMode::zeros, double>::workspace_type ws;
    Conv1d<1, 1, 3, 1, 0, PadMode::zeros, double>{}.forward({}, w, x, y, ws);
    REQUIRE(y.shape() == Tensor<double>::shape_type{1, 1, 2});
    CHECK(y(0, 0, 0) == doctest::Approx(321.5));
    CHECK(y(0, 0, 1) == doctest::Approx(432.5));
  }
  SUBCASE("zero padding 1") {  // padded [0, 1, 2, 3, 4, 0]
    Conv1d<1, 1, 3, 1, 1, PadMode::zeros, double>::workspace_type ws;
    Conv1d<1, 1, 3, 1, 1, PadMode::zeros, double>{}.forward({}, w, x, y, ws);
    REQUIRE(y.shape() == Tensor<double>::shape_type{1, 1, 4});
    CHECK(y(0, 0, 0) == doctest::Approx(210.5));
    CHECK(y(0, 0, 1) == doctest::Approx(321.5));
    CHECK(y(0, 0, 2) == doctest::Approx(432.5));
    CHECK(y(0, 0, 3) == doctest::Approx(43.5));
  }
  SUBCASE("reflect padding 1") {  // padded [2, 1, 2, 3, 4, 3]
    Conv1d<1, 1, 3, 1, 1, PadMode::reflect, double>::workspace_type ws;
    Conv1d<1, 1, 3, 1, 1, PadMode::reflect, double>{}.forward({}, w, x, y, ws);
    REQUIRE(y.shape() == Tensor<double>::shape_type{1, 1, 4});
    CHECK(y(0, 0, 0) == doctest::Approx(212.5));
    CHECK(y(0, 0, 3) == doctest::Approx(343.5));
  }
  SUBCASE("stride 2, zero padding 1") {  // windows start at 0 and 2 of [0, 1, 2, 3, 4, 0]
    Conv1d<1, 1, 3, 2, 1, PadMode::zeros, double>::workspace_type ws;
    Conv1d<1, 1, 3, 2, 1, PadMode::zeros, double>{}.forward({}, w, x, y, ws);
    REQUIRE(y.shape() == Tensor<double>::shape_type{1, 1, 2});
    CHECK(y(0, 0, 0) == doctest::Approx(210.5));
    CHECK(y(0, 0, 1) == doctest::Approx(432.5));
  }
  SUBCASE("reflect padding 3 of a length-4 input") {  // padded [4, 3, 2, 1, 2, 3, 4, 3, 2, 1]
    std::vector<double> q = {1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // w = e0: y = the padded sequence
    Conv1d<1, 1, 7, 1, 3, PadMode::reflect, double>::workspace_type ws;
    Conv1d<1, 1, 7, 1, 3, PadMode::reflect, double>{}.forward({}, Weights<double>{q.data(), nullptr, nullptr}, x,
                                                               y, ws);
    REQUIRE(y.shape() == Tensor<double>::shape_type{1, 1, 4});
    CHECK(y(0, 0, 0) == 4.0);
    CHECK(y(0, 0, 1) == 3.0);
    CHECK(y(0, 0, 2) == 2.0);
    CHECK(y(0, 0, 3) == 1.0);
  }
}

TEST_CASE("Conv1d matches a direct convolution") {
  check_against_direct<Conv1d<3, 4, 3, 1, 0, PadMode::zeros, double>>(2, 8);
  check_against_direct<Conv1d<3, 4, 3, 1, 0, PadMode::zeros, double>>(1, 8);
  check_against_direct<Conv1d<3, 4, 7, 1, 3, PadMode::zeros, double>>(3, 10);
  check_against_direct<Conv1d<3, 4, 7, 1, 3, PadMode::reflect, double>>(3, 10);
  check_against_direct<Conv1d<3, 4, 7, 1, 3, PadMode::reflect, double>>(2, 4);  // padding reaches the far end
  check_against_direct<Conv1d<2, 5, 4, 3, 2, PadMode::zeros, double>>(2, 11);
  check_against_direct<Conv1d<2, 5, 4, 3, 2, PadMode::reflect, double>>(2, 11);
  check_against_direct<Conv1d<2, 3, 5, 2, 4, PadMode::zeros, double>>(2, 1);  // every window mostly padding
  check_against_direct<Conv1d<2, 3, 2, 2, 0, PadMode::zeros, double, false>>(2, 9, false);
  check_against_direct<Conv1d<5, 2, 1, 1, 0, PadMode::zeros, double>>(4, 6);
}

TEST_CASE("Conv1d in float agrees with double") {
  using CF = Conv1d<6, 5, 7, 1, 3, PadMode::reflect, float>;
  using CD = Conv1d<6, 5, 7, 1, 3, PadMode::reflect, double>;
  std::vector<float> pf(CF::parameter_count);
  std::vector<double> pd(CD::parameter_count);
  Rng rng(2);
  CF{}.initialize(pf.data(), nullptr, rng);
  for (std::size_t i = 0; i < pf.size(); ++i) pd[i] = pf[i];
  const Tensor<double> xd = random_tensor({4, 6, 9}, 8);
  Tensor<float> xf = Tensor<float>::from_shape({4, 6, 9});
  for (std::size_t i = 0; i < xd.size(); ++i) xf.data()[i] = static_cast<float>(xd.data()[i]);
  Tensor<float> yf;
  Tensor<double> yd;
  CF::workspace_type wf;
  CD::workspace_type wd;
  CF{}.forward({}, Weights<float>{pf.data(), nullptr, nullptr}, xf, yf, wf);
  CD{}.forward({}, Weights<double>{pd.data(), nullptr, nullptr}, xd, yd, wd);
  for (std::size_t i = 0; i < yd.size(); ++i) CHECK(yf.data()[i] == doctest::Approx(yd.data()[i]).epsilon(1e-5));
}

namespace {
/// A float Conv1d against the same layer in double (whose products stay Eigen's, on the input unfolded whole):
/// outputs, parameter and input gradients to a relative 1e-5 of each tensor's norm. The float forward runs on the
/// kit's kernels where the CPU has them, which unfold the input one 48-column block at a time; the backward then
/// unfolds it itself.
template <std::size_t In, std::size_t Out, std::size_t K, std::size_t S, std::size_t P, PadMode M>
void check_float_against_double(std::size_t batch, std::size_t length) {
  using CF = Conv1d<In, Out, K, S, P, M, float>;
  using CD = Conv1d<In, Out, K, S, P, M, double>;
  std::vector<float> pf(CF::parameter_count);
  std::vector<double> pd(CD::parameter_count);
  Rng rng(5);
  CF{}.initialize(pf.data(), nullptr, rng);
  for (std::size_t i = 0; i < pf.size(); ++i) pd[i] = pf[i];
  const Tensor<double> xd = random_tensor({batch, In, length}, 9);
  Tensor<float> xf = Tensor<float>::from_shape(shape_of(xd));
  for (std::size_t i = 0; i < xd.size(); ++i) xf.data()[i] = static_cast<float>(xd.data()[i]);
  Tensor<float> yf, gxf;
  Tensor<double> yd, gxd;
  typename CF::workspace_type wf;
  typename CD::workspace_type wd;
  CF{}.forward({}, Weights<float>{pf.data(), nullptr, nullptr}, xf, yf, wf);
  CD{}.forward({}, Weights<double>{pd.data(), nullptr, nullptr}, xd, yd, wd);
  const Tensor<double> gyd = random_tensor(shape_of(yd), 10);
  Tensor<float> gyf = Tensor<float>::from_shape(shape_of(gyd));
  for (std::size_t i = 0; i < gyd.size(); ++i) gyf.data()[i] = static_cast<float>(gyd.data()[i]);
  std::vector<float> gf(CF::parameter_count, 0.0f);
  std::vector<double> gd(CD::parameter_count, 0.0);
  CF{}.backward(Weights<float>{pf.data(), nullptr, nullptr}, gf.data(), xf, yf, gyf, &gxf, wf);
  CD{}.backward(Weights<double>{pd.data(), nullptr, nullptr}, gd.data(), xd, yd, gyd, &gxd, wd);
  const auto relative = [](const auto* f, const double* d, std::size_t n) {
    double diff = 0, norm = 0;
    for (std::size_t i = 0; i < n; ++i) {
      diff += (double(f[i]) - d[i]) * (double(f[i]) - d[i]);
      norm += d[i] * d[i];
    }
    return std::sqrt(diff / norm);
  };
  INFO(CF::type_name() << " on " << shape_string(xd.shape()));
  REQUIRE(yf.size() == yd.size());
  CHECK(relative(yf.data(), yd.data(), yd.size()) < 1e-5);
  CHECK(relative(gf.data(), gd.data(), gd.size()) < 1e-5);
  CHECK(relative(gxf.data(), gxd.data(), gxd.size()) < 1e-5);
}
}  // namespace

TEST_CASE("Conv1d in float, batches of many column blocks, agrees with double forward and backward") {
  // Column blocks that start and end inside a batch item, items shorter than a block, padding and strides.
  check_float_against_double<6, 5, 7, 1, 3, PadMode::reflect>(5, 23);  // 115 columns
  check_float_against_double<4, 6, 4, 2, 2, PadMode::zeros>(7, 19);    // 70 columns of 10
  check_float_against_double<13, 64, 7, 1, 0, PadMode::zeros>(3, 40);  // the paper G_r's first layer
  check_float_against_double<3, 8, 5, 1, 2, PadMode::reflect>(40, 3);  // items of 3 columns, many per block
  check_float_against_double<8, 4, 3, 1, 1, PadMode::zeros>(1, 150);   // one item over four blocks
}

TEST_CASE("Conv1d passes gradient checks with zero and reflect padding and strides") {
  check_gradients<Conv1d<3, 4, 3, 1, 0, PadMode::zeros, double>>({2, 3, 8});
  check_gradients<Conv1d<3, 4, 3, 1, 0, PadMode::zeros, double>>({1, 3, 8});
  check_gradients<Conv1d<3, 4, 3, 2, 1, PadMode::zeros, double>>({2, 3, 9});
  check_gradients<Conv1d<3, 4, 5, 1, 2, PadMode::reflect, double>>({2, 3, 6});
  check_gradients<Conv1d<3, 4, 5, 1, 2, PadMode::reflect, double>>({1, 3, 3});
  check_gradients<Conv1d<2, 3, 4, 3, 3, PadMode::reflect, double>>({3, 2, 5});
  check_gradients<Conv1d<2, 3, 4, 3, 3, PadMode::zeros, double>>({3, 2, 5});
  check_gradients<Conv1d<3, 2, 3, 1, 1, PadMode::zeros, double, false>>({2, 3, 5});
}

TEST_CASE("Conv1d accumulates parameter gradients and may skip the input gradient") {
  using C = Conv1d<2, 3, 3, 1, 1, PadMode::reflect, double>;
  std::vector<double> p(C::parameter_count);
  Rng rng(4);
  C{}.initialize(p.data(), nullptr, rng);
  const Weights<double> w{p.data(), nullptr, nullptr};
  const Tensor<double> x = random_tensor({2, 2, 5}, 6);
  Tensor<double> y, gx;
  C::workspace_type ws;
  C{}.forward({}, w, x, y, ws);
  const Tensor<double> gy = random_tensor(shape_of(y), 7);
  std::vector<double> once(C::parameter_count, 0.0), twice(C::parameter_count, 0.0);
  C{}.backward(w, once.data(), x, y, gy, &gx, ws);
  C{}.backward(w, twice.data(), x, y, gy, nullptr, ws);
  C{}.backward(w, twice.data(), x, y, gy, nullptr, ws);
  for (std::size_t i = 0; i < once.size(); ++i) CHECK(twice[i] == doctest::Approx(2 * once[i]));
  CHECK(gx.shape() == x.shape());
}

TEST_CASE("Conv1d names, shapes, type name and initialisation follow torch") {
  using C = Conv1d<13, 64, 7, 1, 3>;
  static_assert(C::parameter_count == 64 * 13 * 7 + 64);
  static_assert(Conv1d<4, 2, 3, 1, 0, PadMode::zeros, float, false>::parameter_count == 24);
  static_assert(C::output_length(25) == 25);
  static_assert(Conv1d<1, 1, 7>::output_length(104) == 98);
  Model<C> model(C{}, 5);
  const auto& t = model.table();
  REQUIRE(t.parameters.size() == 2);
  CHECK(t.parameters[0].name == "weight");
  CHECK(t.parameters[0].shape == Shape{64, 13, 7});
  CHECK(t.parameters[1].name == "bias");
  CHECK(t.parameters[1].shape == Shape{64});
  CHECK(t.parameters[1].offset == 64 * 13 * 7);

  CHECK(Conv1d<13, 64, 7>::type_name() == "Conv1d<13,64,7>");
  CHECK(Conv1d<13, 64, 7, 2>::type_name() == "Conv1d<13,64,7,2>");
  CHECK(C::type_name() == "Conv1d<13,64,7,1,3>");
  CHECK(Conv1d<128, 256, 7, 1, 3, PadMode::reflect>::type_name() == "Conv1d<128,256,7,1,3,reflect>");
  CHECK(Conv1d<4, 2, 3, 1, 0, PadMode::zeros, float, false>::type_name() == "Conv1d<4,2,3,nobias>");

  // kaiming_uniform(a = sqrt 5) and the bias both draw from U(-1/sqrt(fan_in), 1/sqrt(fan_in)), fan_in = 13 * 7.
  const double bound = 1.0 / std::sqrt(13.0 * 7.0);
  double wmax = 0, bmax = 0, wsq = 0;
  for (float v : model.parameter("weight").values) {
    wmax = std::max(wmax, std::abs(double(v)));
    wsq += double(v) * v;
  }
  for (float v : model.parameter("bias").values) bmax = std::max(bmax, std::abs(double(v)));
  CHECK(wmax <= bound);
  CHECK(wmax > 0.95 * bound);
  CHECK(bmax <= bound);
  CHECK(bmax > 0.8 * bound);
  // The variance of U(-a, a) is a^2 / 3.
  CHECK(wsq / (64 * 13 * 7) == doctest::Approx(bound * bound / 3).epsilon(0.05));
}

TEST_CASE("Conv1d reuses its workspace across calls of the same size") {
  using C = Conv1d<8, 16, 7, 1, 3>;
  Model<C> model(C{}, 1);
  Tensor<float> x = Tensor<float>::from_shape({4, 8, 20});
  for (std::size_t i = 0; i < x.size(); ++i) x.data()[i] = float(i % 7) - 3.0f;
  Tensor<float> y, gx;
  C::workspace_type ws;
  model.forward({}, x, y, ws);
  Tensor<float> gy = y;
  model.backward(x, y, gy, &gx, ws);
  const float* cols = ws.cols.data();
  const float* out = ws.out.data();
  const float* gcols = ws.gcols.data();
  const float* ydata = y.data();
  Tensor<float> y_small;
  Tensor<float> x_small = Tensor<float>::from_shape({1, 8, 20});
  model.forward({}, x_small, y_small, ws);  // a smaller call keeps the capacity
  model.forward({}, x, y, ws);
  model.backward(x, y, gy, &gx, ws);
  CHECK(ws.cols.data() == cols);
  CHECK(ws.out.data() == out);
  CHECK(ws.gcols.data() == gcols);
  CHECK(y.data() == ydata);
}

TEST_CASE("Conv1d shape errors name the layer and both shapes") {
  using C = Conv1d<3, 4, 7>;
  Model<C> model;
  Tensor<float> y;
  C::workspace_type ws;
  auto message = [&](const Tensor<float>& x) -> std::string {
    try {
      model.forward({}, x, y, ws);
    } catch (const shape_error& e) {
      return e.what();
    }
    return "no shape_error";
  };
  const std::string wrong_channels = message(Tensor<float>::from_shape({2, 5, 9}));
  CHECK(wrong_channels.find("Conv1d<3,4,7>") != std::string::npos);
  CHECK(wrong_channels.find("(2, 5, 9)") != std::string::npos);
  CHECK(wrong_channels.find("(*, 3, *)") != std::string::npos);
  CHECK(message(Tensor<float>::from_shape({2, 3})).find("(2, 3)") != std::string::npos);
  const std::string too_short = message(Tensor<float>::from_shape({2, 3, 6}));
  CHECK(too_short.find("Conv1d<3,4,7>") != std::string::npos);
  CHECK(too_short.find("(2, 3, 6)") != std::string::npos);
  CHECK(message(Tensor<float>::from_shape({2, 3, 7})) == "no shape_error");

  // Reflect padding needs padding < length, as torch; zero padding does not.
  using R = Conv1d<1, 1, 3, 1, 2, PadMode::reflect, double>;
  using Z = Conv1d<1, 1, 3, 1, 2, PadMode::zeros, double>;
  std::vector<double> p(4, 0.5);
  Tensor<double> x = Tensor<double>::from_shape({1, 1, 2}), yd;
  R::workspace_type rws;
  Z::workspace_type zws;
  CHECK_THROWS_AS(R{}.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, yd, rws), shape_error);
  CHECK_NOTHROW(Z{}.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, yd, zws));
  x = Tensor<double>::from_shape({1, 1, 3});
  CHECK_NOTHROW(R{}.forward({}, Weights<double>{p.data(), nullptr, nullptr}, x, yd, rws));

  // An output gradient of the wrong shape.
  Tensor<float> x3 = Tensor<float>::from_shape({2, 3, 9});
  x3.fill(1.0f);
  model.forward({}, x3, y, ws);
  Tensor<float> bad = Tensor<float>::from_shape({2, 4, 4}), gx;
  CHECK_THROWS_AS(model.backward(x3, y, bad, &gx, ws), shape_error);
}

}  // namespace test_conv
