// MultiheadAttention and TransformerEncoderLayer: names and initialisation, gradients by central differences (both
// modes, dropout with a fixed mask, the causal mask), what dropout and the causal mask do, shape and setting errors,
// and PyTorch parity against the goldens of tests/reference/make_attention_goldens.py (float and double; tolerance
// rule in tests/golden_util.hpp: rtol 1e-5 float, 1e-10 double).
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "freemo/nn/attention.hpp"
#include "freemo/nn/gradcheck.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/transformer.hpp"
#include "golden_util.hpp"

// Everything below is in its own namespace: tests/CMakeLists.txt compiles this file together with others as
// one translation unit, where file-local names of different files must not meet.
namespace test_attention {

using namespace freemo;
using namespace freemo::nn;

namespace {

Tensor<double> randn(const Shape& shape, Rng& rng) {
  Tensor<double> t = Tensor<double>::from_shape(shape);
  for (auto& v : t) v = rng.normal();
  return t;
}

template <class L>
void check_gradients(const L& layer, const Shape& shape, bool training, const std::string& what) {
  GradcheckOptions opt;
  opt.training = training;
  const GradcheckResult r = gradcheck(layer, shape, opt);
  INFO(what << " " << shape_string(shape) << (training ? " training: " : " eval: ") << r);
  CHECK(r.passed);
  CHECK(r.checked == element_count(shape) + L::parameter_count);
}

template <class L>
std::vector<std::string> parameter_names(const L& layer) {
  ParameterTable table;
  layer.describe(table, Scope{});
  std::vector<std::string> names;
  for (const auto& info : table.parameters) names.push_back(info.name + " " + shape_string(info.shape));
  return names;
}

template <class L>
void expect_shape_error(const L& layer, const Tensor<double>& x) {
  Model<L> m(layer, 1);
  Tensor<double> y;
  workspace_t<L> ws;
  CHECK_THROWS_AS(m.forward(Context{}, x, y, ws), shape_error);
}

}  // namespace

TEST_CASE("MultiheadAttention: state_dict names and torch's initialisation") {
  using A = MultiheadAttention<8, 2, double>;
  static_assert(A::parameter_count == 4 * 8 * 8 + 4 * 8);
  static_assert(check_layer<A>());
  CHECK(parameter_names(A{}) == std::vector<std::string>{"in_proj_weight (24, 8)", "in_proj_bias (24,)",
                                                         "out_proj.weight (8, 8)", "out_proj.bias (8,)"});
  CHECK(A::type_name() == "MultiheadAttention<8,2>");
  Model<A> m(A{}, 3);
  const double xavier = std::sqrt(6.0 / (8 + 24)), kaiming = 1.0 / std::sqrt(8.0);
  auto max_abs = [](std::span<const double> v) {
    double a = 0;
    for (double x : v) a = std::max(a, std::abs(x));
    return a;
  };
  const auto& cm = m;
  CHECK(max_abs(cm.parameter("in_proj_weight").values) <= xavier);
  CHECK(max_abs(cm.parameter("in_proj_weight").values) > 0.9 * xavier);
  CHECK(max_abs(cm.parameter("out_proj.weight").values) <= kaiming);
  CHECK(max_abs(cm.parameter("out_proj.weight").values) > 0.8 * kaiming);
  CHECK(max_abs(cm.parameter("in_proj_bias").values) == 0.0);
  CHECK(max_abs(cm.parameter("out_proj.bias").values) == 0.0);
}

TEST_CASE("MultiheadAttention gradients: eval, training with dropout, causal, one head") {
  check_gradients(MultiheadAttention<8, 2, double>{}, {5, 3, 8}, false, "attention");
  check_gradients(MultiheadAttention<8, 2, double>{.dropout = 0.3}, {5, 3, 8}, true, "attention, dropout 0.3");
  check_gradients(MultiheadAttention<8, 2, double>{.causal = true}, {5, 3, 8}, false, "causal attention");
  check_gradients(MultiheadAttention<8, 4, double>{.dropout = 0.3, .causal = true}, {4, 2, 8}, true,
                  "causal attention, dropout 0.3");
  check_gradients(MultiheadAttention<6, 1, double>{}, {3, 2, 6}, false, "one head");
  check_gradients(MultiheadAttention<6, 3, double>{}, {1, 2, 6}, false, "one position");
}

TEST_CASE("MultiheadAttention: a null input gradient skips it and parameter gradients accumulate") {
  using A = MultiheadAttention<8, 2, double>;
  Model<A> m(A{}, 4);
  Rng rng(5);
  for (auto& p : m.parameters()) p += 0.1 * rng.normal();
  const Tensor<double> x = randn({4, 2, 8}, rng), gy = randn({4, 2, 8}, rng);
  Tensor<double> y, gx;
  A::workspace_type ws;
  m.forward(Context{}, x, y, ws);
  m.zero_grad();
  m.backward(x, y, gy, &gx, ws);
  const std::vector<double> once(m.gradients().begin(), m.gradients().end());
  m.backward(x, y, gy, nullptr, ws);
  for (std::size_t i = 0; i < once.size(); ++i) REQUIRE(m.gradients()[i] == doctest::Approx(2 * once[i]));
}

TEST_CASE("MultiheadAttention dropout acts on the attention weights in training mode only") {
  using A = MultiheadAttention<8, 2, double>;
  Rng rng(6);
  Model<A> m(A{.dropout = 0.5}, 2);
  for (auto& p : m.parameters()) p += 0.1 * rng.normal();
  const Tensor<double> x = randn({6, 3, 8}, rng);
  A::workspace_type ws;
  Tensor<double> eval, reference, a, b, c;
  m.forward(Context{false, 1}, x, eval, ws);
  Model<A> plain(A{}, 2);
  std::copy(m.parameters().begin(), m.parameters().end(), plain.parameters().begin());
  plain.forward(Context{true, 1}, x, reference, ws);  // p = 0: no dropout even in training mode
  CHECK(eval == reference);
  m.forward(Context{true, 1}, x, a, ws);
  m.forward(Context{true, 1}, x, b, ws);
  m.forward(Context{true, 2}, x, c, ws);
  CHECK(a == b);  // the mask comes from the seed
  CHECK(a != c);
  CHECK(a != eval);
  // About half of the weights are zero, the others doubled.
  std::size_t zeros = 0;
  for (double v : ws.dropped) zeros += v == 0.0;
  CHECK(zeros > ws.dropped.size() / 4);
  CHECK(zeros < 3 * ws.dropped.size() / 4);
  // p = 1 drops every weight: each head's output is 0, so y = out_proj.bias at every position.
  Model<A> all(A{.dropout = 1.0}, 2);
  std::copy(m.parameters().begin(), m.parameters().end(), all.parameters().begin());
  all.forward(Context{true, 3}, x, a, ws);
  const auto bias = all.parameter("out_proj.bias").values;
  for (std::size_t r = 0; r < 18; ++r)
    for (std::size_t j = 0; j < 8; ++j) REQUIRE(a.data()[r * 8 + j] == doctest::Approx(bias[j]).epsilon(1e-14));
}

TEST_CASE("MultiheadAttention causal mask: no position sees a later one") {
  using A = MultiheadAttention<8, 2, double>;
  Rng rng(7);
  Model<A> m(A{.causal = true}, 2);
  for (auto& p : m.parameters()) p += 0.1 * rng.normal();
  const std::size_t L = 5, B = 2;
  Tensor<double> x = randn({L, B, 8}, rng);
  A::workspace_type ws;
  Tensor<double> y, y2;
  m.forward(Context{}, x, y, ws);
  for (std::size_t i = 0; i < ws.weights.shape()[0]; ++i)
    for (std::size_t q = 0; q < L; ++q) {
      double sum = 0;
      for (std::size_t k = 0; k < L; ++k) {
        sum += ws.weights(i, q, k);
        if (k > q) REQUIRE(ws.weights(i, q, k) == 0.0);
      }
      REQUIRE(sum == doctest::Approx(1.0).epsilon(1e-14));
    }
  // Changing the last position changes only the last output.
  for (std::size_t b = 0; b < B; ++b)
    for (std::size_t j = 0; j < 8; ++j) x(L - 1, b, j) += 1.0;
  m.forward(Context{}, x, y2, ws);
  for (std::size_t t = 0; t + 1 < L; ++t)
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t j = 0; j < 8; ++j) REQUIRE(y2(t, b, j) == y(t, b, j));
  CHECK(y2(L - 1, 0, 0) != y(L - 1, 0, 0));
  // The first position attends to itself alone: y_0 = (x_0 W_v^T + b_v) W_o^T + b_o.
  const auto w_in = matrix_at(m.parameter("in_proj_weight").values.data(), 24, 8);
  const auto b_in = vector_at(m.parameter("in_proj_bias").values.data(), 24);
  const auto w_out = matrix_at(m.parameter("out_proj.weight").values.data(), 8, 8);
  const auto b_out = vector_at(m.parameter("out_proj.bias").values.data(), 8);
  for (std::size_t b = 0; b < B; ++b) {
    const Eigen::VectorXd x0 = as_matrix(x).row(static_cast<Eigen::Index>(b)).transpose();
    const Eigen::VectorXd v0 = w_in.bottomRows(8) * x0 + b_in.tail(8);
    const Eigen::VectorXd y0 = w_out * v0 + b_out;
    for (std::size_t j = 0; j < 8; ++j) CHECK(y2(0, b, j) == doctest::Approx(y0(static_cast<Eigen::Index>(j))));
  }
}

TEST_CASE("MultiheadAttention: shape and setting errors") {
  using A = MultiheadAttention<8, 2, double>;
  expect_shape_error(A{}, Tensor<double>::from_shape({5, 3, 7}));
  expect_shape_error(A{}, Tensor<double>::from_shape({15, 8}));
  expect_shape_error(A{}, Tensor<double>::from_shape({1, 5, 3, 8}));
  Model<A> m(A{}, 1);
  A::workspace_type ws;
  Tensor<double> x = Tensor<double>::from_shape({5, 3, 8}), y, gx;
  x.fill(0.5);
  try {
    m.forward(Context{}, Tensor<double>::from_shape({5, 3, 6}), y, ws);
    FAIL("no exception");
  } catch (const shape_error& e) {
    CHECK(std::string(e.what()) == "MultiheadAttention<8,2>: input has shape (5, 3, 6), expected (*, *, 8)");
  }
  // backward without its forward, with another input, or with a wrong output gradient
  y = x;
  CHECK_THROWS_AS(m.backward(x, y, y, &gx, ws), value_error);
  m.forward(Context{}, x, y, ws);
  const Tensor<double> other = Tensor<double>::from_shape({4, 3, 8});
  CHECK_THROWS_AS(m.backward(other, other, other, &gx, ws), value_error);
  CHECK_THROWS_AS(m.backward(x, y, Tensor<double>::from_shape({5, 3, 4}), &gx, ws), shape_error);
  for (double p : {-0.1, 1.5, std::nan("")}) {
    Model<A> bad(A{.dropout = p}, 1);
    CHECK_THROWS_AS(bad.forward(Context{true, 1}, x, y, ws), value_error);
  }
  // Empty sequences and batches are fine.
  m.forward(Context{}, Tensor<double>::from_shape({0, 3, 8}), y, ws);
  CHECK(y.shape() == Shape{0, 3, 8});
}

TEST_CASE("TransformerEncoderLayer: state_dict names and initialisation") {
  using Enc = TransformerEncoderLayer<8, 2, 12, double>;
  static_assert(check_layer<Enc>());
  static_assert(Enc::parameter_count == (4 * 64 + 32) + (8 * 12 + 12) + (12 * 8 + 8) + 2 * 16);
  CHECK(parameter_names(Enc{}) ==
        std::vector<std::string>{"self_attn.in_proj_weight (24, 8)", "self_attn.in_proj_bias (24,)",
                                 "self_attn.out_proj.weight (8, 8)", "self_attn.out_proj.bias (8,)",
                                 "linear1.weight (12, 8)", "linear1.bias (12,)", "linear2.weight (8, 12)",
                                 "linear2.bias (8,)", "norm1.weight (8,)", "norm1.bias (8,)", "norm2.weight (8,)",
                                 "norm2.bias (8,)"});
  CHECK(Enc::type_name() == "TransformerEncoderLayer<8,2,12>");
  CHECK(Enc{}.dropout == doctest::Approx(0.1));  // torch's default
  Model<Enc> m(Enc{}, 1);
  const auto& cm = m;
  for (double v : cm.parameter("norm1.weight").values) CHECK(v == 1.0);
  for (double v : cm.parameter("self_attn.in_proj_bias").values) CHECK(v == 0.0);
  double lin = 0;
  for (double v : cm.parameter("linear1.bias").values) lin = std::max(lin, std::abs(v));
  CHECK(lin > 0.0);
  CHECK(lin <= 1.0 / std::sqrt(8.0));
}

TEST_CASE("TransformerEncoderLayer gradients: post-norm and pre-norm, eval and training with dropout, causal") {
  using Enc = TransformerEncoderLayer<8, 2, 12, double>;
  check_gradients(Enc{}, {4, 3, 8}, false, "post-norm");
  check_gradients(Enc{.dropout = 0.2}, {4, 3, 8}, true, "post-norm, dropout 0.2");
  check_gradients(Enc{.norm_first = true}, {4, 3, 8}, false, "pre-norm");
  check_gradients(Enc{.dropout = 0.2, .norm_first = true}, {4, 3, 8}, true, "pre-norm, dropout 0.2");
  check_gradients(Enc{.dropout = 0.2, .causal = true}, {4, 3, 8}, true, "causal, dropout 0.2");
}

TEST_CASE("TransformerEncoderLayer: dropout only in training mode, causal mask, errors") {
  using Enc = TransformerEncoderLayer<8, 2, 12, double>;
  Rng rng(8);
  Model<Enc> m(Enc{.dropout = 0.3}, 2);
  const Tensor<double> x = randn({5, 2, 8}, rng);
  Enc::workspace_type ws;
  Tensor<double> eval, eval2, train;
  m.forward(Context{false, 1}, x, eval, ws);
  Model<Enc> no_drop(Enc{.dropout = 0.0}, 2);
  no_drop.forward(Context{true, 1}, x, eval2, ws);
  CHECK(eval == eval2);
  m.forward(Context{true, 1}, x, train, ws);
  CHECK(train != eval);
  // causal: the first position's output depends on the first input position only
  Model<Enc> causal(Enc{.causal = true}, 2);
  Tensor<double> y, y2, x2 = x;
  causal.forward(Context{}, x, y, ws);
  for (std::size_t t = 1; t < 5; ++t)
    for (std::size_t b = 0; b < 2; ++b)
      for (std::size_t j = 0; j < 8; ++j) x2(t, b, j) += 1.0;
  causal.forward(Context{}, x2, y2, ws);
  for (std::size_t b = 0; b < 2; ++b)
    for (std::size_t j = 0; j < 8; ++j) REQUIRE(y2(0, b, j) == y(0, b, j));
  CHECK(y2(1, 0, 0) != y(1, 0, 0));

  expect_shape_error(Enc{}, Tensor<double>::from_shape({5, 2, 9}));
  expect_shape_error(Enc{}, Tensor<double>::from_shape({10, 8}));
  Tensor<double> gx;
  Enc::workspace_type fresh;
  CHECK_THROWS_AS(m.backward(x, eval, eval, &gx, fresh), value_error);
  m.forward(Context{}, x, y, ws);
  CHECK_THROWS_AS(m.backward(x, y, Tensor<double>::from_shape({5, 2, 3}), &gx, ws), shape_error);
}

TEST_CASE_TEMPLATE("parity: MultiheadAttention matches torch.nn.MultiheadAttention (eval, dropout 0.1 unused)", T,
                   float, double) {
  using A = MultiheadAttention<16, 4, T>;
  golden::check_layer_case("attention/mha", A{.dropout = T(0.1)});
  golden::check_layer_case("attention/mha_causal", A{.dropout = T(0.1), .causal = true});
}

TEST_CASE_TEMPLATE("parity: TransformerEncoderLayer matches torch.nn.TransformerEncoderLayer (eval)", T, float,
                   double) {
  using Enc = TransformerEncoderLayer<16, 4, 32, T>;
  golden::check_layer_case("attention/encoder_layer", Enc{.dropout = T(0.1)});
  golden::check_layer_case("attention/encoder_layer_norm_first", Enc{.dropout = T(0.1), .norm_first = true});
}

}  // namespace test_attention
