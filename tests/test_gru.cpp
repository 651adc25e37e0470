// GRU: parameter layout, forward against a plain-loop implementation, gradients (Layer-contract and extended form,
// including the initial state and the final-state gradient), workspace reuse and shape errors.
#include <doctest/doctest.h>

#include <cmath>
#include <span>
#include <vector>
#include <xtensor/xview.hpp>

#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/gru.hpp"
#include "freemo/nn/model.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_gru {

using namespace freemo;
using namespace freemo::nn;

namespace {

constexpr std::size_t In = 3, Hd = 4, Steps = 5, Batch = 2;
using L = GRU<In, Hd, double>;

Tensor<double> random_tensor(const Shape& shape, Rng& rng, double scale = 1.0) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  for (auto& v : t) v = scale * rng.normal();
  return t;
}

double sig(double v) { return 1.0 / (1.0 + std::exp(-v)); }

struct NaiveResult {
  Tensor<double> y, h;
};

// torch.nn.GRU written out per step, per gate, per unit, reading the parameters by their PyTorch names.
NaiveResult naive_gru(const Model<L>& m, const Tensor<double>& x, const Tensor<double>* h0) {
  const auto wih = m.parameter("weight_ih_l0").values, whh = m.parameter("weight_hh_l0").values;
  const auto bih = m.parameter("bias_ih_l0").values, bhh = m.parameter("bias_hh_l0").values;
  const std::size_t T = x.shape()[0], B = x.shape()[1];
  NaiveResult r;
  r.y = Tensor<double>::from_shape({T, B, Hd});
  r.h = Tensor<double>::from_shape({B, Hd});
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t j = 0; j < Hd; ++j) r.h(b, j) = h0 ? (*h0)(b, j) : 0.0;
  for (std::size_t t = 0; t < T; ++t) {
    Tensor<double> hn = r.h;
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t j = 0; j < Hd; ++j) {
        double gi[3], gh[3];  // W_i* x + b_i*, W_h* h + b_h* for r, z, n
        for (std::size_t g = 0; g < 3; ++g) {
          const std::size_t row = g * Hd + j;
          gi[g] = bih[row];
          gh[g] = bhh[row];
          for (std::size_t k = 0; k < In; ++k) gi[g] += wih[row * In + k] * x(t, b, k);
          for (std::size_t k = 0; k < Hd; ++k) gh[g] += whh[row * Hd + k] * r.h(b, k);
        }
        const double rg = sig(gi[0] + gh[0]), z = sig(gi[1] + gh[1]);
        const double n = std::tanh(gi[2] + rg * gh[2]);
        hn(b, j) = (1 - z) * n + z * r.h(b, j);
        r.y(t, b, j) = hn(b, j);
      }
    r.h = hn;
  }
  return r;
}

double max_abs_diff(const Tensor<double>& a, const Tensor<double>& b) {
  REQUIRE(a.shape() == b.shape());
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a.data()[i] - b.data()[i]));
  return m;
}

double dot(const Tensor<double>& a, const Tensor<double>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a.data()[i] * b.data()[i];
  return s;
}

}  // namespace

TEST_CASE("GRU parameters have torch.nn.GRU names, shapes, order and initialisation") {
  static_assert(Layer<GRU<108, 1024>>);
  static_assert(L::parameter_count == 3 * Hd * In + 3 * Hd * Hd + 6 * Hd);
  CHECK(GRU<108, 1024>::type_name() == "GRU<108,1024>");
  Model<GRU<8, 16, double>> m(GRU<8, 16, double>{}, 3);
  const auto& p = m.table().parameters;
  REQUIRE(p.size() == 4);
  CHECK(p[0].name == "weight_ih_l0");
  CHECK(p[0].shape == Shape{48, 8});
  CHECK(p[0].offset == 0);
  CHECK(p[1].name == "weight_hh_l0");
  CHECK(p[1].shape == Shape{48, 16});
  CHECK(p[1].offset == 48 * 8);
  CHECK(p[2].name == "bias_ih_l0");
  CHECK(p[2].shape == Shape{48});
  CHECK(p[2].offset == 48 * 8 + 48 * 16);
  CHECK(p[3].name == "bias_hh_l0");
  CHECK(p[3].shape == Shape{48});
  CHECK(p[3].offset == 48 * 8 + 48 * 16 + 48);
  double lo = 1, hi = -1;
  for (double v : m.parameters()) lo = std::min(lo, v), hi = std::max(hi, v);
  CHECK(lo >= -0.25);
  CHECK(hi <= 0.25);
  CHECK(lo < -0.24);
  CHECK(hi > 0.24);
}

TEST_CASE("GRU forward matches a plain-loop GRU, with and without an initial state") {
  Model<L> m(L{}, 11);
  for (auto& v : m.parameters()) v *= 3.0;
  Rng rng(4);
  for (std::size_t batch : {std::size_t{1}, Batch}) {
    CAPTURE(batch);
    const Tensor<double> x = random_tensor({Steps, batch, In}, rng);
    workspace_t<L> ws;
    Tensor<double> y;
    m.forward({}, x, y, ws);
    CHECK(max_abs_diff(y, naive_gru(m, x, nullptr).y) < 1e-12);

    RecurrentState<double> init{random_tensor({batch, Hd}, rng), {}};
    RecurrentState<double> fin;
    m.net().forward({}, m.weights(), x, &init, y, &fin, ws);
    const NaiveResult ref = naive_gru(m, x, &init.h);
    CHECK(max_abs_diff(y, ref.y) < 1e-12);
    CHECK(max_abs_diff(fin.h, ref.h) < 1e-12);
    CHECK(fin.c.size() == 0);
    for (std::size_t b = 0; b < batch; ++b)
      for (std::size_t j = 0; j < Hd; ++j) CHECK(fin.h(b, j) == y(Steps - 1, b, j));

    // The state carries over: two calls on halves equal one call on the whole sequence.
    const Tensor<double> x1 = xt::view(x, xt::range(0, 3), xt::all(), xt::all());
    const Tensor<double> x2 = xt::view(x, xt::range(3, Steps), xt::all(), xt::all());
    RecurrentState<double> mid, end;
    Tensor<double> y1, y2;
    m.net().forward({}, m.weights(), x1, &init, y1, &mid, ws);
    m.net().forward({}, m.weights(), x2, &mid, y2, &end, ws);
    CHECK(max_abs_diff(end.h, ref.h) < 1e-12);
  }
}

TEST_CASE("GRU in float agrees with the double reference") {
  Model<L> md(L{}, 2);
  Model<GRU<In, Hd, float>> mf(GRU<In, Hd, float>{}, 2);
  for (std::size_t i = 0; i < L::parameter_count; ++i) mf.parameters()[i] = static_cast<float>(md.parameters()[i] * 4);
  for (auto& v : md.parameters()) v *= 4;
  Rng rng(8);
  const Tensor<double> x = random_tensor({7, 3, In}, rng, 2.0);
  const Tensor<float> xf = xt::cast<float>(x);
  Tensor<float> yf;
  workspace_t<GRU<In, Hd, float>> ws;
  mf.forward({}, xf, yf, ws);
  const NaiveResult ref = naive_gru(md, x, nullptr);
  double err = 0;
  for (std::size_t i = 0; i < yf.size(); ++i) err = std::max(err, std::abs(yf.data()[i] - ref.y.data()[i]));
  CHECK(err < 1e-5);
}

TEST_CASE("GRU passes the Layer-contract gradient check") {
  for (std::size_t batch : {std::size_t{1}, Batch}) {
    CAPTURE(batch);
    auto r = gradcheck(L{}, {Steps, batch, In});
    INFO(r);
    CHECK(r.passed);
    CHECK(r.checked == Steps * batch * In + L::parameter_count);
  }
}

TEST_CASE("GRU extended backward: initial-state, final-state, input and parameter gradients") {
  for (std::size_t batch : {std::size_t{1}, Batch}) {
    CAPTURE(batch);
    Model<L> m(L{}, 5);
    Rng rng(17);
    for (auto& v : m.parameters()) v += 0.2 * rng.normal();
    const Tensor<double> x = random_tensor({Steps, batch, In}, rng);
    const Tensor<double> h0 = random_tensor({batch, Hd}, rng);
    const Tensor<double> gy = random_tensor({Steps, batch, Hd}, rng);
    const RecurrentState<double> gfinal{random_tensor({batch, Hd}, rng), {}};
    const L layer;

    // loss = sum(y * gy) + sum(h_T * gh)
    auto loss = [&](std::span<const double> params, const Tensor<double>& in, const Tensor<double>& h) {
      Tensor<double> y;
      RecurrentState<double> s0{h, {}}, fin;
      workspace_t<L> ws;
      layer.forward({}, Weights<double>{params.data()}, in, &s0, y, &fin, ws);
      return dot(y, gy) + dot(fin.h, gfinal.h);
    };

    RecurrentState<double> s0{h0, {}}, fin, ginit;
    Tensor<double> y, gx;
    workspace_t<L> ws;
    layer.forward({}, m.weights(), x, &s0, y, &fin, ws);
    std::vector<double> grads(L::parameter_count, 0.0);
    layer.backward(m.weights(), grads.data(), x, y, gy, &gfinal, &gx, &ginit, ws);
    REQUIRE(ginit.h.shape() == h0.shape());
    CHECK(ginit.c.size() == 0);

    const std::span<const double> pspan(m.parameters().data(), L::parameter_count);
    std::vector<double> v(h0.begin(), h0.end()), gv(ginit.h.begin(), ginit.h.end());
    auto r_state = check_gradient(
        [&](std::span<const double> s) {
          Tensor<double> h = Tensor<double>::from_shape({batch, Hd});
          std::copy(s.begin(), s.end(), h.begin());
          return loss(pspan, x, h);
        },
        v, gv, "h0");
    INFO(r_state);
    CHECK(r_state.passed);
    CHECK(r_state.checked == batch * Hd);

    std::vector<double> xv(x.begin(), x.end()), gxv(gx.begin(), gx.end());
    auto r_x = check_gradient(
        [&](std::span<const double> s) {
          Tensor<double> xi = x;
          std::copy(s.begin(), s.end(), xi.begin());
          return loss(pspan, xi, h0);
        },
        xv, gxv, "x");
    INFO(r_x);
    CHECK(r_x.passed);

    std::vector<double> pv(pspan.begin(), pspan.end());
    auto r_p = check_gradient([&](std::span<const double> s) { return loss(s, x, h0); }, pv, grads, "params");
    INFO(r_p);
    CHECK(r_p.passed);

    std::vector<double> twice = grads;
    RecurrentState<double> ginit2;
    Tensor<double> gx2;
    layer.backward(m.weights(), twice.data(), x, y, gy, &gfinal, &gx2, &ginit2, ws);
    for (std::size_t i = 0; i < grads.size(); ++i) CHECK(twice[i] == doctest::Approx(2 * grads[i]).epsilon(1e-12));
    CHECK(max_abs_diff(gx2, gx) == 0.0);
    CHECK(max_abs_diff(ginit2.h, ginit.h) == 0.0);
  }
}

TEST_CASE("GRU: a missing final-state gradient is zero, a missing initial state is zero") {
  Model<L> m(L{}, 6);
  Rng rng(3);
  const Tensor<double> x = random_tensor({Steps, Batch, In}, rng);
  const Tensor<double> gy = random_tensor({Steps, Batch, Hd}, rng);
  const L layer;
  workspace_t<L> ws;
  Tensor<double> y, gx_a, gx_b;
  std::vector<double> ga(L::parameter_count, 0.0), gb(L::parameter_count, 0.0);
  layer.forward({}, m.weights(), x, y, ws);
  layer.backward(m.weights(), ga.data(), x, y, gy, &gx_a, ws);
  RecurrentState<double> zero{xt::zeros<double>({Batch, Hd}), {}};
  RecurrentState<double> empty_grad, ginit;
  layer.forward({}, m.weights(), x, &zero, y, nullptr, ws);
  layer.backward(m.weights(), gb.data(), x, y, gy, &empty_grad, &gx_b, &ginit, ws);
  CHECK(max_abs_diff(gx_a, gx_b) < 1e-14);
  for (std::size_t i = 0; i < ga.size(); ++i) CHECK(ga[i] == doctest::Approx(gb[i]).epsilon(1e-12));

  std::vector<double> v(Batch * Hd, 0.0), gv(ginit.h.begin(), ginit.h.end());
  auto r = check_gradient(
      [&](std::span<const double> s) {
        RecurrentState<double> st{Tensor<double>::from_shape({Batch, Hd}), {}};
        std::copy(s.begin(), s.end(), st.h.begin());
        Tensor<double> out;
        workspace_t<L> w2;
        layer.forward({}, m.weights(), x, &st, out, nullptr, w2);
        return dot(out, gy);
      },
      v, gv, "h0");
  INFO(r);
  CHECK(r.passed);
}

TEST_CASE("GRU with zero time steps passes the state through") {
  Model<L> m(L{}, 1);
  Rng rng(2);
  const Tensor<double> x = Tensor<double>::from_shape({0, Batch, In});
  RecurrentState<double> init{random_tensor({Batch, Hd}, rng), {}}, fin, ginit;
  Tensor<double> y, gx;
  workspace_t<L> ws;
  m.net().forward({}, m.weights(), x, &init, y, &fin, ws);
  CHECK(y.shape() == std::vector<std::size_t>{0, Batch, Hd});
  CHECK(max_abs_diff(fin.h, init.h) == 0.0);
  std::vector<double> grads(L::parameter_count, 0.0);
  m.net().backward(m.weights(), grads.data(), x, y, y, &init, &gx, &ginit, ws);
  CHECK(max_abs_diff(ginit.h, init.h) == 0.0);
  for (double g : grads) CHECK(g == 0.0);
}

TEST_CASE("GRU reuses its workspace memory across calls of the same size") {
  Model<GRU<6, 8>> m;
  Tensor<float> x = xt::ones<float>({4, 3, 6}), y, gx;
  workspace_t<GRU<6, 8>> ws;
  m.forward({}, x, y, ws);
  m.backward(x, y, y, &gx, ws);
  const float* gates = ws.gates.data();
  const float* dih = ws.d_ih.data();
  const float* out = y.data();
  for (int k = 0; k < 3; ++k) {
    m.forward({}, x, y, ws);
    m.backward(x, y, y, &gx, ws);
  }
  CHECK(ws.gates.data() == gates);
  CHECK(ws.d_ih.data() == dih);
  CHECK(y.data() == out);
}

TEST_CASE("GRU shape errors name the layer and the shapes") {
  Model<GRU<3, 4>> m;
  workspace_t<GRU<3, 4>> ws;
  Tensor<float> y;
  auto message = [&](auto&& call) -> std::string {
    try {
      call();
    } catch (const shape_error& e) {
      return e.what();
    }
    return "no shape_error";
  };
  const std::string wrong_in = message([&] {
    Tensor<float> x = xt::zeros<float>({5, 2, 7});
    m.forward({}, x, y, ws);
  });
  CHECK(wrong_in.find("GRU<3,4>") != std::string::npos);
  CHECK(wrong_in.find("(5, 2, 7)") != std::string::npos);
  CHECK(wrong_in.find("(*, *, 3)") != std::string::npos);

  const std::string wrong_rank = message([&] {
    Tensor<float> x = xt::zeros<float>({5, 2, 3, 1});
    m.forward({}, x, y, ws);
  });
  CHECK(wrong_rank.find("GRU<3,4>") != std::string::npos);
  CHECK(wrong_rank.find("(5, 2, 3, 1)") != std::string::npos);

  Tensor<float> x = xt::zeros<float>({5, 2, 3});
  const std::string wrong_h0 = message([&] {
    RecurrentState<float> s{xt::zeros<float>({2, 5}), {}};
    m.net().forward({}, m.weights(), x, &s, y, nullptr, ws);
  });
  CHECK(wrong_h0.find("GRU<3,4>") != std::string::npos);
  CHECK(wrong_h0.find("initial h") != std::string::npos);
  CHECK(wrong_h0.find("(2, 5)") != std::string::npos);
  CHECK(wrong_h0.find("(2, 4)") != std::string::npos);

  m.forward({}, x, y, ws);
  const std::string wrong_y = message([&] {
    Tensor<float> y_bad = xt::zeros<float>({5, 3, 4});
    m.backward(x, y_bad, y_bad, nullptr, ws);
  });
  CHECK(wrong_y.find("GRU<3,4>") != std::string::npos);
  CHECK(wrong_y.find("(5, 3, 4)") != std::string::npos);

  const std::string wrong_gfinal = message([&] {
    RecurrentState<float> g{xt::zeros<float>({1, 4}), {}};
    m.net().backward(m.weights(), m.gradients().data(), x, y, y, &g, nullptr, nullptr, ws);
  });
  CHECK(wrong_gfinal.find("final h gradient") != std::string::npos);

  Tensor<float> x2 = xt::zeros<float>({6, 2, 3}), y2 = xt::zeros<float>({6, 2, 4});
  CHECK_THROWS_AS(m.backward(x2, y2, y2, nullptr, ws), value_error);
}

}  // namespace test_gru
