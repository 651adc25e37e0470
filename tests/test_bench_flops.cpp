// nn::FlopCounter (nn/flops.hpp), which gives the benchmarks their FLOPs (freemo/bench/generator_benchmarks.hpp,
// bench_model, bench_generators): on the paper preset it must count exactly the FLOPs of the paper model's formulas,
// which bench_model entered by hand before the counter existed and the model table of docs/performance.md reports
// (one generation step in each mode, and the objective of each mode, whose backward adds nothing); counters nest,
// count the calls of other threads while they live, and nothing outside them; the FLOPs of fp32 products are told
// apart from bf16 ones (a bf16 objective's forwards kept in fp32: its two encoder passes and the posterior).
#include <doctest/doctest.h>

#include <cstddef>
#include <cstdint>
#include <thread>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/flops.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/precision.hpp"

namespace test_bench_flops {

using namespace freemo;
using namespace freemo::model;

// The paper preset's forward FLOPs per window (2 per multiply-add; element-wise work not counted; PyTorch's count:
// the decoder's input projection at every one of its 25 steps).
constexpr double linear(double in, double out) { return 2.0 * in * out; }
constexpr double lstm(double in, double h, double t) { return 2.0 * t * 4.0 * h * (in + h); }
constexpr double resblock(double in, double f) {
  return linear(in, f / 2) + linear(f / 2, f / 2) + linear(f / 2, f) + linear(in, f);
}
constexpr double conv(double in, double out, double lout, double k) { return 2.0 * out * lout * in * k; }
constexpr double P = 108, H = 1024, C = 512, S = 512, L = 512, F = 1024, A = 13, T = 25;
constexpr double encoder = lstm(P, H, T) + linear(H, C + S);
constexpr double posterior = resblock(S, F) + 2 * linear(F, L);
constexpr double state = resblock(C + S, F) + 2 * linear(F, H);  // code block + h_fc + c_fc
constexpr double latent = linear(L, S) + resblock(2 * S, S) + linear(S, S) + state;
constexpr double decoder = lstm(S, H, T) + T * linear(H, P);
// G_r on 100 MFCC frames: conv output lengths 98, 47, 21 (each then pooled by 2), 20, 40, 25.
constexpr double rhythm = conv(A, 64, 98, 7) + conv(64, 128, 47, 7) + conv(128, 256, 21, 7) + conv(256, 256, 20, 7) +
                          conv(256, 128, 40, 7) + conv(128, P, 25, 7);
constexpr double predict_flops(bool zero) { return encoder + latent + decoder + (zero ? rhythm : 0.0); }
// two encoder passes, the posterior, the latent decoder and two reconstruction states, three decoder passes, G_r
constexpr double objective_flops(bool zero) {
  return 2 * encoder + posterior + latent + 2 * state + 3 * decoder + (zero ? rhythm : 0.0);
}
static_assert(predict_flops(false) == 565960704.0);  // bench_model's Generate/trans/B1/fp32 FLOP_per_call

Tensor<float> normal(const Shape& shape, std::uint64_t seed) {
  Tensor<float> t = Tensor<float>::from_shape(shape);
  Rng rng(seed);
  for (auto& v : t) v = static_cast<float>(rng.normal());
  return t;
}

TEST_CASE("FlopCounter: the paper preset counts its formulas' FLOPs, the backward none") {
  using Net = PaperFreeMo<float>;
  Parameters<Net> params(Net{}, 1);
  constexpr std::size_t B = 2;
  Window<float> w;
  w.history = normal({B, 108, 25}, 1);
  w.future = normal({B, 108, 25}, 2);
  w.audio = normal({B, 13, 100}, 3);
  Net::Workspace ws;
  Outputs<float> out;
  Tensor<float> motion;
  Rng rng(4);
  for (const Mode mode : {Mode::trans, Mode::zero}) {
    const bool zero = mode == Mode::zero;
    CAPTURE(zero);
    {
      const nn::FlopCounter counter;
      params.net().predict(params.weights(), mode, w.history, w.audio, 25, rng, motion, ws);
      CHECK(counter.flops() == static_cast<std::uint64_t>(B * predict_flops(zero)));
    }
    {
      const nn::FlopCounter counter;
      params.train_objective(nn::Context{true, 5}, mode, w, paper_loss_options(), 10, out, ws);
      CHECK(counter.flops() == static_cast<std::uint64_t>(B * objective_flops(zero)));
      CHECK(counter.fp32_flops() == counter.flops());  // an fp32 thread: every product fp32
    }
    if (nn::bf16_supported()) {  // bf16 keeping its default forwards in fp32: the two encoder passes, the posterior
      const nn::ProductPrecision bf16(nn::Precision::bf16);
      const nn::FlopCounter counter;
      params.train_objective(nn::Context{true, 5}, mode, w, paper_loss_options(), 10, out, ws);
      CHECK(counter.flops() == static_cast<std::uint64_t>(B * objective_flops(zero)));
      CHECK(counter.fp32_flops() == static_cast<std::uint64_t>(B * (2 * encoder + posterior)));
      w.fp32_forward = {};
      const nn::FlopCounter none;
      params.train_objective(nn::Context{true, 5}, mode, w, paper_loss_options(), 10, out, ws);
      CHECK(none.fp32_flops() == 0);
      w.fp32_forward = default_fp32_forward;
    } else {
      CHECK_THROWS_AS(nn::require_precision(nn::Precision::bf16), value_error);
    }
  }
}

TEST_CASE("FlopCounter: nested counters, other threads, nothing outside") {
  using Layer = nn::Linear<1024, 1024, float>;
  AlignedVector<float> p(Layer::parameter_count, 0.0f);
  const Tensor<float> x = normal({3, 1024}, 6);
  const std::uint64_t one = 2ULL * 3 * 1024 * 1024;
  nn::Weights<float> weights;
  weights.params = p.data();
  auto call = [&] {
    Tensor<float> y;
    nn::NoWorkspace ws;
    Layer{}.forward(nn::Context{}, weights, x, y, ws);
  };
  call();  // no counter: counts nowhere
  const nn::FlopCounter outer;
  call();
  {
    const nn::FlopCounter inner;
    call();
    std::thread other(call);
    other.join();
    CHECK(inner.flops() == 2 * one);
    CHECK(outer.flops() == one);  // the inner counter's calls reach the outer one when it ends
  }
  CHECK(outer.flops() == 3 * one);
  CHECK(outer.fp32_flops() == 3 * one);
  if (nn::bf16_supported()) {  // a call on a bf16 thread counts, but not as fp32; the inner one's share carries over
    {
      const nn::FlopCounter inner;
      const nn::ProductPrecision bf16(nn::Precision::bf16);
      call();
      CHECK(inner.flops() == one);
      CHECK(inner.fp32_flops() == 0);
    }
    CHECK(outer.flops() == 4 * one);
    CHECK(outer.fp32_flops() == 3 * one);
  }
}

}  // namespace test_bench_flops
