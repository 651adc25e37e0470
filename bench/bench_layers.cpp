// Layer benchmarks on one thread: forward and forward+backward of the layers the FreeMo model spends its time in,
// at batch 1 (streaming inference) and batch 64 (training), float, plus this machine's GEMM peak measured with Eigen
// in the same program (the yardstick for batch 64). bench/run_layer_benchmarks.py runs this program together with
// the PyTorch peer bench/peer_pytorch_layers.py and prints the comparison; docs/performance.md has the results.
//
// FLOP counts (a multiply-add is 2 FLOPs; element-wise work, biases and activations are not counted):
//   Linear  In->Out, batch B              forward 2*B*In*Out
//   LSTM    In->H, T steps, batch B       forward 2*T*B*4H*(In+H)
//   Conv1d  In->Out, kernel K, batch B    forward 2*B*Out*Lout*In*K
//   forward+backward (parameter AND input gradients) = 3 x forward, for every layer.
//   GEMM    N x N x N                     2*N^3
//
// Times and rates are CPU time of the one thread (Google Benchmark's default clock): on a machine that other jobs
// share, wall time also counts the time the thread waited for a core. The JSON output holds both.
//
// Every case is steady state: model, inputs, outputs, gradients and workspaces are allocated before the timed loop,
// and the loop only calls Model::forward / Model::backward. Parameter gradients accumulate across iterations, as the
// layer contract says (a training step would zero them once per step; that memset is not part of the layer).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cstddef>
#include <string>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/nn/conv1d.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/lstm.hpp"
#include "freemo/nn/model.hpp"

namespace {

using freemo::Shape;
using freemo::Tensor;
using namespace freemo::nn;

Tensor<float> random_tensor(const Shape& shape, std::uint64_t seed) {
  Tensor<float> t = Tensor<float>::from_shape(shape);
  freemo::Rng rng(seed);
  for (auto& v : t) v = static_cast<float>(rng.normal());
  return t;
}

void set_flops(benchmark::State& state, double flops_per_call) {
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops_per_call * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
  state.counters["FLOP_per_call"] = benchmark::Counter(flops_per_call);
}

enum class Mode { forward, forward_backward };

// One layer, its model and every tensor a call touches.
template <class Net>
void run_layer(benchmark::State& state, Mode mode, const Shape& x_shape, double forward_flops) {
  Model<Net> model(Net{}, 1);
  const Tensor<float> x = random_tensor(x_shape, 2);
  Tensor<float> y, gx;
  workspace_t<Net> ws;
  const Context ctx{mode == Mode::forward_backward, 0};
  model.forward(ctx, x, y, ws);  // sizes y and the workspace
  const Tensor<float> gy = random_tensor(freemo::shape_of(y), 3);
  if (mode == Mode::forward_backward) model.backward(x, y, gy, &gx, ws);  // sizes gx and the backward workspace

  if (mode == Mode::forward) {
    for (auto _ : state) {
      model.forward(ctx, x, y, ws);
      benchmark::DoNotOptimize(y.data());
      benchmark::ClobberMemory();
    }
    set_flops(state, forward_flops);
  } else {
    for (auto _ : state) {
      model.forward(ctx, x, y, ws);
      model.backward(x, y, gy, &gx, ws);
      benchmark::DoNotOptimize(y.data());
      benchmark::DoNotOptimize(gx.data());
      benchmark::DoNotOptimize(model.gradients().data());
      benchmark::ClobberMemory();
    }
    set_flops(state, 3.0 * forward_flops);
  }
}

// The same case names as bench/peer_pytorch_layers.py: <layer>/<fwd|fwdbwd>/B<batch>.
template <class Net>
void register_layer(const std::string& layer, std::size_t batch, const Shape& x_shape, double forward_flops) {
  for (Mode mode : {Mode::forward, Mode::forward_backward}) {
    const std::string name =
        layer + (mode == Mode::forward ? "/fwd" : "/fwdbwd") + "/B" + std::to_string(batch);
    benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& s) { run_layer<Net>(s, mode, x_shape, forward_flops); })
        ->Unit(benchmark::kMicrosecond);
  }
}

// Square row-major float GEMM, C = A B, Eigen's blocked kernel: the machine's practical single-thread peak.
void BM_GemmPeak(benchmark::State& state) {
  const auto n = static_cast<Eigen::Index>(state.range(0));
  using M = freemo::RowMatrix<float>;
  const M a = M::Random(n, n), b = M::Random(n, n);
  M c(n, n);
  c.noalias() = a * b;
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  set_flops(state, 2.0 * static_cast<double>(n) * static_cast<double>(n) * static_cast<double>(n));
}

void register_all() {
  constexpr std::size_t steps = 25;
  for (std::size_t b : {std::size_t{1}, std::size_t{64}}) {
    const double db = static_cast<double>(b);
    register_layer<Linear<1024, 1024>>("Linear_1024x1024", b, {b, 1024}, 2.0 * db * 1024 * 1024);
    register_layer<LSTM<108, 1024>>("LSTM_108x1024_T25", b, {steps, b, 108},
                                    2.0 * steps * db * 4 * 1024 * (108 + 1024));
    register_layer<LSTM<512, 1024>>("LSTM_512x1024_T25", b, {steps, b, 512},
                                    2.0 * steps * db * 4 * 1024 * (512 + 1024));
    register_layer<Conv1d<128, 256, 7, 1, 3>>("Conv1d_128x256_K7_L50", b, {b, 128, 50},
                                              2.0 * db * 256 * 50 * 128 * 7);
  }
  benchmark::RegisterBenchmark("GemmPeak", BM_GemmPeak)
      ->Arg(512)
      ->Arg(1024)
      ->Arg(2048)
      ->Unit(benchmark::kMillisecond);
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::AddCustomContext("eigen_version", std::to_string(EIGEN_WORLD_VERSION) + "." +
                                                   std::to_string(EIGEN_MAJOR_VERSION) + "." +
                                                   std::to_string(EIGEN_MINOR_VERSION));
  benchmark::AddCustomContext("eigen_simd", Eigen::SimdInstructionSetsInUse());
  benchmark::AddCustomContext("eigen_threads", std::to_string(Eigen::nbThreads()));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
