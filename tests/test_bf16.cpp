// The bf16 product precision (nn/precision.hpp, nn/bf16_gemm.hpp):
//   - the rounding: the scalar round_to_bf16 and the vector conversion agree bit for bit, ties go to even;
//   - the kernel: every orientation and odd shape equals the product of the bf16-rounded operands summed in double,
//     to float accumulation (1e-5 of the sum of |a b|), and the float product to bf16 rounding (2^-7 of it);
//   - the layers (Linear, Conv1d, LSTM, GRU): forward and backward in bf16 within 2 % (relative Frobenius error) of
//     fp32 on the same weights, and not equal to it (the bf16 path ran);
//   - the setting is per thread and restored by scope; on a CPU without AVX512_BF16 asking for it is an error;
//   - a WeightCache converts a weight once until invalidate(), then again into the same memory, and two threads
//     asking at once get the one copy.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <thread>
#include <vector>

#include "freemo/nn/bf16_gemm.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/gru.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/precision.hpp"
#include "test_support.hpp"

namespace test_bf16 {

using namespace freemo;
using nn::Precision;
using freemo::test::relative_error;
namespace bf = nn::detail::bf16;

namespace {

float from_bits(std::uint32_t u) {
  float f = 0;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
float rounded(float f) { return bf::bf16_to_float(bf::round_to_bf16(f)); }

std::vector<float> random_values(std::size_t n, std::mt19937& gen) {
  std::normal_distribution<float> d;
  std::vector<float> v(n);
  for (auto& x : v) x = d(gen);
  return v;
}


}  // namespace

TEST_CASE("bf16: rounding to nearest even, scalar and vector alike") {
  CHECK(bf::round_to_bf16(1.0f) == 0x3f80);
  CHECK(bf::round_to_bf16(from_bits(0x3f808000u)) == 0x3f80);  // a tie goes to the even neighbour, down
  CHECK(bf::round_to_bf16(from_bits(0x3f818000u)) == 0x3f82);  // and up
  CHECK(bf::round_to_bf16(from_bits(0x3f808001u)) == 0x3f81);  // above the tie: up
  CHECK(bf::round_to_bf16(-2.5f) == 0xc020);
  CHECK(std::isinf(bf::bf16_to_float(bf::round_to_bf16(INFINITY))));
  CHECK(std::isnan(bf::bf16_to_float(bf::round_to_bf16(NAN))));
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::ProductPrecision{Precision::bf16}, value_error);
    return;
  }
  std::mt19937 gen(3);
  std::vector<float> v = random_values(1000, gen);
  for (std::size_t i = 0; i < 64; ++i) v[i] = from_bits(0x3f800000u + (static_cast<std::uint32_t>(i) << 15));
  std::vector<std::uint16_t> out(bf::padded_depth(v.size()), 0xffff);
  bf::convert_rows(v.data(), v.size(), 1, v.size(), out.data(), out.size());
  for (std::size_t i = 0; i < v.size(); ++i) REQUIRE(out[i] == bf::round_to_bf16(v[i]));
  for (std::size_t i = v.size(); i < out.size(); ++i) CHECK(out[i] == 0);  // the padding is zero
}

TEST_CASE("bf16: the kernel in every orientation and odd shape") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  std::mt19937 gen(11);
  const std::size_t shapes[][3] = {{1, 1, 1}, {1, 9, 33}, {3, 5, 7}, {4, 6, 32}, {5, 13, 45}, {9, 20, 70},
                                   {17, 7, 64}, {8, 25, 100}, {2, 70, 31}, {33, 1, 129},
                                   {1030, 50, 40}};  // past one 1024-row conversion strip
  for (const auto& s : shapes)
    for (int orientation = 0; orientation < 4; ++orientation)
      for (bool accumulate : {false, true}) {
        const std::size_t m = s[0], n = s[1], k = s[2];
        const bool ta = orientation & 1, tb = orientation & 2;
        const std::size_t lda = (ta ? m : k) + 3, ldb = (tb ? k : n) + 2, ldc = n + 5;  // padded strides
        const std::vector<float> a = random_values((ta ? k : m) * lda, gen), b = random_values((tb ? n : k) * ldb, gen);
        std::vector<float> c = random_values(m * ldc, gen);
        const std::vector<float> c0 = c;
        bf::gemm(m, n, k, a.data(), lda, ta, b.data(), ldb, tb, c.data(), ldc, accumulate);
        for (std::size_t i = 0; i < m; ++i)
          for (std::size_t j = 0; j < n; ++j) {
            double exact = accumulate ? c0[i * ldc + j] : 0, plain = exact, scale = 0;
            for (std::size_t q = 0; q < k; ++q) {
              const float x = ta ? a[q * lda + i] : a[i * lda + q], y = tb ? b[j * ldb + q] : b[q * ldb + j];
              exact += double(rounded(x)) * rounded(y);
              plain += double(x) * y;
              scale += std::fabs(double(x) * y);
            }
            const double got = c[i * ldc + j];
            INFO("m " << m << " n " << n << " k " << k << " ta " << ta << " tb " << tb << " at " << i << "," << j);
            REQUIRE(std::fabs(got - exact) <= 1e-5 * (scale + std::fabs(exact)) + 1e-30);
            REQUIRE(std::fabs(got - plain) <= std::ldexp(1.0, -7) * scale + 1e-5 * std::fabs(plain));
          }
        for (std::size_t i = 0; i < m; ++i)  // nothing written outside the n columns of each row
          for (std::size_t j = n; j < ldc; ++j) REQUIRE(c[i * ldc + j] == c0[i * ldc + j]);
      }
}

TEST_CASE("bf16: a weight converted once equals the general product") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  std::mt19937 gen(5);
  for (std::size_t batch : {1u, 3u, 64u}) {
    const std::size_t m = 40, d = 37;
    const std::vector<float> w = random_values(m * d, gen), x = random_values(batch * d, gen);
    std::vector<float> by_rows(batch * m, 0.5f), by_cols(batch * d, 0.5f), expect_rows = by_rows,
        expect_cols = by_cols;
    bf::Bf16Weight packed;
    packed.pack_rows(w.data(), m, d);  // out (B, M) += x (B, D) W^T
    packed.multiply_add(x.data(), d, batch, by_rows.data(), m);
    bf::gemm(batch, m, d, x.data(), d, false, w.data(), d, true, expect_rows.data(), m, true);
    CHECK(by_rows == expect_rows);
    const std::vector<float> y = random_values(batch * m, gen);
    packed.pack_cols(w.data(), m, d);  // out (B, D) += y (B, M) W, W (M, D)
    packed.multiply_add(y.data(), m, batch, by_cols.data(), d);
    bf::gemm(batch, d, m, y.data(), m, false, w.data(), d, false, expect_cols.data(), d, true);
    CHECK(by_cols == expect_cols);
  }
}

TEST_CASE("bf16: a WeightCache converts once until invalidated, into the same memory, from several threads") {
  if (!nn::bf16_supported()) return;
  std::mt19937 gen(5);
  const std::size_t m = 40, d = 70;
  std::vector<float> w = random_values(m * d, gen);
  const auto reference = [&] {
    bf::PanelBuffer p;
    bf::pack_panel_operand(w.data(), d, true, d, m, p);
    return p;
  };
  bf::WeightCache cache;
  const bf::PanelBuffer& first = cache.panels(w.data(), d, true, d, m);
  const bf::PanelBuffer before = reference();
  CHECK(first == before);
  const std::uint32_t* memory = first.data();
  for (float& x : w) x *= -3.0f;
  CHECK(&cache.panels(w.data(), d, true, d, m) == &first);
  CHECK(first == before);  // not invalidated: the copy of the old weight stays
  cache.invalidate();
  CHECK(cache.panels(w.data(), d, true, d, m) == reference());
  CHECK(first.data() == memory);  // converted again where it was
  CHECK(cache.size() == 1);
  // Two threads asking at once after each change get the one copy, converted from the current weight.
  for (int round = 0; round < 50; ++round) {
    for (float& x : w) x += 0.25f;
    cache.invalidate();
    const bf::PanelBuffer expect = reference();
    const bf::PanelBuffer* got[2] = {nullptr, nullptr};
    std::thread other([&] { got[1] = &cache.panels(w.data(), d, true, d, m); });
    got[0] = &cache.panels(w.data(), d, true, d, m);
    other.join();
    REQUIRE(got[0] == got[1]);
    REQUIRE(*got[0] == expect);
  }
  const bf::Buffer& rows = cache.rows(w.data(), d, true, m, d);  // the same weight as A rows: an entry of its own
  bf::Buffer expect_rows;
  bf::pack_rows_operand(w.data(), d, true, m, d, expect_rows);
  CHECK(rows == expect_rows);
  CHECK(cache.size() == 2);
}

TEST_CASE("bf16: the setting belongs to its thread and its scope") {
  CHECK(nn::product_precision() == Precision::fp32);
  CHECK(nn::parse_precision("bf16") == Precision::bf16);
  CHECK_THROWS_WITH_AS(nn::parse_precision("fp16"), "precision 'fp16' is not one of fp32, bf16", value_error);
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::ProductPrecision{Precision::bf16}, value_error);
    return;
  }
  {
    const nn::ProductPrecision outer(Precision::bf16);
    CHECK(nn::product_precision() == Precision::bf16);
    Precision seen = Precision::bf16;
    std::thread([&] { seen = nn::product_precision(); }).join();
    CHECK(seen == Precision::fp32);
    {
      const nn::ProductPrecision inner(Precision::fp32);
      CHECK(nn::product_precision() == Precision::fp32);
    }
    CHECK(nn::product_precision() == Precision::bf16);
  }
  CHECK(nn::product_precision() == Precision::fp32);
}

namespace {

// Forward and backward of `layer` in fp32 and in bf16 on the same weights, input and output gradient; returns the
// largest relative error of y, the parameter gradients and the input gradient.
template <class L>
double bf16_vs_fp32(const L& layer, const Shape& input_shape, std::mt19937& gen) {
  std::vector<float> params(nn::parameter_count_v<L>);
  Rng rng(7);
  layer.initialize(params.data(), nullptr, rng);
  Tensor<float> x = Tensor<float>::from_shape(input_shape);
  for (auto& v : x) v = std::normal_distribution<float>()(gen);
  Tensor<float> y[2], gx[2], gy;
  std::vector<float> grads[2];
  for (int run = 0; run < 2; ++run) {
    const nn::ProductPrecision precision(run ? Precision::bf16 : Precision::fp32);
    typename L::workspace_type ws;
    const nn::Weights<float> w{params.data(), nullptr, nullptr};
    layer.forward(nn::Context{}, w, x, y[run], ws);
    if (run == 0) {
      gy = Tensor<float>::from_shape(shape_of(y[0]));
      for (auto& v : gy) v = std::normal_distribution<float>()(gen);
    }
    grads[run].assign(params.size(), 0.0f);
    layer.backward(w, grads[run].data(), x, y[run], gy, &gx[run], ws);
  }
  const double ey = relative_error(y[1].data(), y[0].data(), y[0].size());
  const double eg = relative_error(grads[1].data(), grads[0].data(), grads[0].size());
  const double ex = relative_error(gx[1].data(), gx[0].data(), gx[0].size());
  INFO("y " << ey << ", parameter gradients " << eg << ", input gradient " << ex);
  CHECK(ey > 0);  // the bf16 products ran
  CHECK(eg > 0);
  return std::max({ey, eg, ex});
}

}  // namespace

TEST_CASE("bf16: Linear, Conv1d, LSTM and GRU within 2 % of fp32, forward and backward") {
  if (!nn::bf16_supported()) {
    CHECK_THROWS_AS(nn::require_precision(Precision::bf16), value_error);
    return;
  }
  std::mt19937 gen(21);
  CHECK(bf16_vs_fp32(nn::Linear<70, 33>{}, {5, 4, 70}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::Conv1d<13, 40, 3, 1, 1>{}, {3, 13, 25}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::Conv1d<13, 40, 4, 2, 1, nn::PadMode::reflect>{}, {1, 13, 25}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::LSTM<24, 48>{}, {25, 3, 24}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::LSTM<24, 48>{}, {25, 1, 24}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::GRU<24, 40>{}, {25, 3, 24}, gen) < 0.02);
  CHECK(bf16_vs_fp32(nn::GRU<24, 40>{}, {25, 1, 24}, gen) < 0.02);
}

}  // namespace test_bf16
