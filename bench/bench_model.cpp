// Model benchmarks of the `paper` preset (freemo::model::PaperFreeMo<float>, 21,790,424 parameters) on one thread:
//
//   Generate/<trans|zero>/B<1|64>/<p>   one generation step, FreeMo::predict: the encoder on the previous
//                                       25-frame chunk, z from the prior (trans) or zero + G_r(audio) (zero), the
//                                       decoder's 25 frames (1 s of motion at 25 fps). Dropout off (inference).
//   Objective/<trans|zero>/B64/<p>      one training objective of 64 windows with its backward (parameter gradients).
//   TrainStep/B64+64/<p>                one training step: zero the gradients, objective(trans, 64 windows) +
//                                       objective(zero, 64 windows), both accumulating, clip_grad_norm(5), one Adam
//                                       step (lr 1e-4, the official trainer's optimiser), training mode (Dropout on
//                                       in G_r).
//   TrainerStep/B64+64/<p>/threads:N    the same step through freemo::model::Trainer (model/train.hpp) with N threads
//                                       (one shard per mode: the c = 1 and c = 0 batches in parallel at N = 2); wall
//                                       time.
//   Peak/GEMM/<p>                       this machine's matrix-product peak in each precision, for the rooflines: a
//                                       (1024 x 1024) x (1024 x 1024) product, Eigen's kernel in fp32 (its packing
//                                       included), the kit's bf16 kernel on operands converted beforehand in bf16.
//   Peak/ReadBandwidth                  memory bandwidth: a sum over 512 MiB of float (bytes/s counter).
// <p> is the precision of the layers' matrix products (nn/precision.hpp): fp32, or bf16 where the CPU has
// AVX512_BF16 (the bf16 cases are not registered elsewhere, and the program says so in its context).
//
// bench/run_model_benchmarks.py runs this program with the PyTorch peer bench/peer_pytorch_model.py (the same model
// in PyTorch, tests/reference/freemo_reference.py) in the same run and prints the comparison (docs/performance.md).
//
// Counters: GFLOP/s (forward FLOPs counted per layer as in bench_layers.cpp: a multiply-add is 2 FLOPs, element-wise
// work not counted; a training objective counts 3 x its forward, nominally); frames/s (motion frames produced per
// second of CPU time; generation only) and RTF (seconds of motion per second of CPU time = B x 1 s / time).
// Every case is steady state: the model, inputs, outputs and workspaces are made (and one warm-up call sizes the
// workspaces) once per case, shared by all its repetitions; the timed loop only calls the model.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/model/train.hpp"
#include "freemo/nn/bf16_gemm.hpp"
#include "freemo/nn/precision.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"

namespace {

using freemo::Shape;
using freemo::Tensor;
using namespace freemo::model;
using Net = PaperFreeMo<float>;
using freemo::nn::Precision;
using freemo::nn::ProductPrecision;
static_assert(Net::parameter_count == paper_parameter_count);

constexpr std::size_t kSteps = 25;       // frames per chunk: 1 s of motion at 25 fps
constexpr std::size_t kAudioLen = 100;   // MFCC frames per chunk (13 x 100)
constexpr double kChunkSeconds = 1.0;

Tensor<float> random_tensor(const Shape& shape, std::uint64_t seed, double scale = 1.0) {
  Tensor<float> t = Tensor<float>::from_shape(shape);
  freemo::Rng rng(seed);
  for (auto& v : t) v = static_cast<float>(scale * rng.normal());
  return t;
}

// ---- FLOP counts of the paper preset (forward, per window) ------------------------------------------------------
constexpr double linear(double in, double out) { return 2.0 * in * out; }
constexpr double lstm(double in, double h, double t) { return 2.0 * t * 4.0 * h * (in + h); }
constexpr double resblock(double in, double f) {
  return linear(in, f / 2) + linear(f / 2, f / 2) + linear(f / 2, f) + linear(in, f);
}
constexpr double conv(double in, double out, double lout, double k) { return 2.0 * out * lout * in * k; }

constexpr double P = 108, H = 1024, C = 512, S = 512, L = 512, F = 1024, A = 13, T = kSteps;
constexpr double encoder_flops = lstm(P, H, T) + linear(H, C + S);
constexpr double posterior_flops = resblock(S, F) + 2 * linear(F, L);
constexpr double state_flops = resblock(C + S, F) + 2 * linear(F, H);  // code block + h_fc + c_fc
constexpr double latent_flops = linear(L, S) + resblock(2 * S, S) + linear(S, S) + state_flops;
constexpr double decoder_flops = lstm(S, H, T) + T * linear(H, P);
// G_r on 100 MFCC frames: conv output lengths 98, 47, 21 (each then pooled by 2), 20, 40, 25.
constexpr double rhythm_flops = conv(A, 64, 98, 7) + conv(64, 128, 47, 7) + conv(128, 256, 21, 7) +
                                conv(256, 256, 20, 7) + conv(256, 128, 40, 7) + conv(128, P, 25, 7);
constexpr double predict_flops(bool zero) {
  return encoder_flops + latent_flops + decoder_flops + (zero ? rhythm_flops : 0.0);
}
// objective forward: two encoder passes, posterior, latent decoder + two reconstruction states, three decoder
// passes, G_r in zero mode.
constexpr double objective_forward_flops(bool zero) {
  return 2 * encoder_flops + posterior_flops + latent_flops + 2 * state_flops + 3 * decoder_flops +
         (zero ? rhythm_flops : 0.0);
}

void set_counters(benchmark::State& state, double flops_per_call, double frames_per_call) {
  const auto it = static_cast<double>(state.iterations());
  state.counters["GFLOP/s"] = benchmark::Counter(flops_per_call * it * 1e-9, benchmark::Counter::kIsRate);
  state.counters["FLOP_per_call"] = benchmark::Counter(flops_per_call);
  if (frames_per_call > 0) {
    state.counters["frames/s"] = benchmark::Counter(frames_per_call * it, benchmark::Counter::kIsRate);
    state.counters["RTF"] =
        benchmark::Counter(frames_per_call / static_cast<double>(kSteps) * kChunkSeconds * it,
                           benchmark::Counter::kIsRate);
  }
}

// One model for every case (21.8 M parameters, seeded PyTorch-default initialisation).
Parameters<Net>& shared_model() {
  static auto model = std::make_unique<Parameters<Net>>(Net{}, 1);
  return *model;
}

Window<float> make_window(std::size_t batch, std::uint64_t seed) {
  Window<float> w;
  w.history = random_tensor({batch, 108, kSteps}, seed);
  w.future = random_tensor({batch, 108, kSteps}, seed + 1);
  w.audio = random_tensor({batch, 13, kAudioLen}, seed + 2, 10.0);
  return w;  // confidence: all ones; noise: drawn from the call's seed
}

// ---- generation -------------------------------------------------------------------------------------------------
struct GenerateCase {
  Tensor<float> previous, audio, motion;
  Net::Workspace ws;
  freemo::nn::detail::bf16::WeightCache weights_bf16;  // as freemo::model::Generator keeps one in bf16
};

void BM_Generate(benchmark::State& state, Mode mode, std::size_t batch, Precision precision) {
  auto& model = shared_model();
  const ProductPrecision scope(precision);
  static std::unique_ptr<GenerateCase> cases[2][2][2];
  auto& c = cases[mode == Mode::zero][batch > 1][precision == Precision::bf16];
  if (!c) c = std::make_unique<GenerateCase>();
  const freemo::nn::detail::bf16::UseWeightCache cached(precision == Precision::bf16 ? &c->weights_bf16 : nullptr);
  freemo::Rng rng(7);
  if (c->previous.dimension() == 0) {  // first call of this case: inputs and a warm-up
    c->previous = random_tensor({batch, 108, kSteps}, 11);
    c->audio = random_tensor({batch, 13, kAudioLen}, 12, 10.0);
    model.net().predict(model.weights(), mode, c->previous, c->audio, kSteps, rng, c->motion, c->ws);  // warm-up
  }
  for (auto _ : state) {
    model.net().predict(model.weights(), mode, c->previous, c->audio, kSteps, rng, c->motion, c->ws);
    benchmark::DoNotOptimize(c->motion.data());
    benchmark::ClobberMemory();
  }
  const double b = static_cast<double>(batch);
  set_counters(state, b * predict_flops(mode == Mode::zero), b * static_cast<double>(kSteps));
  state.counters["weight_bytes"] = benchmark::Counter(static_cast<double>(Net::parameter_count) *
                                                      (precision == Precision::bf16 ? 2.0 : 4.0));
}

// ---- training ---------------------------------------------------------------------------------------------------
constexpr std::uint64_t kLossStep = 1000;  // the annealed loss weights' step (any value costs the same)

struct TrainCase {
  Window<float> trans, zero;
  Outputs<float> out;
  Net::Workspace ws_trans, ws_zero;
  freemo::optim::Adam<float> adam{freemo::optim::AdamOptions{1e-4}};
  std::uint64_t step = 0;
};

TrainCase& train_case(std::size_t batch, Precision precision) {
  static std::unique_ptr<TrainCase> cases[2];
  auto& c = cases[precision == Precision::bf16];
  if (!c) {
    c = std::make_unique<TrainCase>();
    c->trans = make_window(batch, 21);
    c->zero = make_window(batch, 31);
  }
  return *c;
}

void train_step(Parameters<Net>& model, TrainCase& c, const LossOptions& opt) {
  ++c.step;
  model.zero_grad();
  const freemo::nn::Context ctx{true, 1000 + c.step};
  model.train_objective(ctx.child(0), Mode::trans, c.trans, opt, kLossStep, c.out, c.ws_trans);
  model.train_objective(ctx.child(1), Mode::zero, c.zero, opt, kLossStep, c.out, c.ws_zero);
  freemo::optim::clip_grad_norm(model.gradients(), 5.0);
  c.adam.step(model);
}

void BM_TrainStep(benchmark::State& state, std::size_t batch, Precision precision) {
  auto& model = shared_model();
  const ProductPrecision scope(precision);
  auto& c = train_case(batch, precision);
  const LossOptions opt = paper_loss_options();
  if (c.step == 0) train_step(model, c, opt);  // warm-up: sizes the workspaces and the optimiser state
  for (auto _ : state) {
    train_step(model, c, opt);
    benchmark::DoNotOptimize(model.parameters().data());
    benchmark::ClobberMemory();
  }
  const double b = static_cast<double>(batch);
  set_counters(state, 3.0 * b * (objective_forward_flops(false) + objective_forward_flops(true)), 0.0);
}

// A one-clip dataset only gives the Trainer its shapes and statistics; the batches are given to step().
const freemo::motion::Dataset<float>& shape_dataset() {
  static const auto data = [] {
    freemo::motion::Clip<float> c;
    c.name = "bench";
    c.frames = random_tensor({120, 108}, 41);
    c.confidence = Tensor<float>::from_shape({120, 108});
    c.confidence.fill(1.0f);
    c.features = random_tensor({480, 13}, 42, 10.0);
    freemo::motion::DatasetOptions o;
    o.features = freemo::audio::MfccOptions::psf_paper();
    std::vector<freemo::motion::Clip<float>> clips{c};
    return freemo::motion::Dataset<float>::from_clips(std::move(clips), o);
  }();
  return data;
}

freemo::motion::Batch<float> as_batch(const Window<float>& w) {
  freemo::motion::Batch<float> b;
  b.pre_poses = w.history;
  b.poses = w.future;
  b.conf = Tensor<float>::from_shape(freemo::shape_of(w.future));
  b.conf.fill(1.0f);
  b.pre_conf = b.conf;
  b.audio = w.audio;
  b.labels.assign(w.history.shape()[0], 1);
  return b;
}

void BM_TrainerStep(benchmark::State& state, std::size_t threads, Precision precision) {
  auto& model = shared_model();
  auto& c = train_case(64, precision);
  TrainOptions o;
  o.batch = 64;
  o.threads = threads;
  o.precision = precision;
  o.shards = 1;
  Trainer<Net> trainer(model, shape_dataset(), o);
  const auto bt = as_batch(c.trans), bz = as_batch(c.zero);
  trainer.step(bt, bz);  // warm-up
  for (auto _ : state) {
    const StepReport r = trainer.step(bt, bz);
    benchmark::DoNotOptimize(r.total);
    benchmark::ClobberMemory();
  }
  set_counters(state, 3.0 * 64.0 * (objective_forward_flops(false) + objective_forward_flops(true)), 0.0);
}

void BM_Objective(benchmark::State& state, Mode mode, std::size_t batch, Precision precision) {
  auto& model = shared_model();
  const ProductPrecision scope(precision);
  auto& c = train_case(batch, precision);
  const LossOptions opt = paper_loss_options();
  const Window<float>& in = mode == Mode::trans ? c.trans : c.zero;
  Net::Workspace& ws = mode == Mode::trans ? c.ws_trans : c.ws_zero;
  const freemo::nn::Context ctx{true, 99};
  model.train_objective(ctx, mode, in, opt, kLossStep, c.out, ws);  // warm-up
  for (auto _ : state) {
    model.train_objective(ctx, mode, in, opt, kLossStep, c.out, ws);  // gradients accumulate (not a training step)
    benchmark::DoNotOptimize(model.gradients().data());
    benchmark::ClobberMemory();
  }
  const double b = static_cast<double>(batch);
  set_counters(state, 3.0 * b * objective_forward_flops(mode == Mode::zero), 0.0);
}

// ---- this machine's peaks, for the rooflines ----------------------------------------------------------------------
constexpr std::size_t kPeakSize = 1024;

void BM_PeakGemm(benchmark::State& state, Precision precision) {
  namespace bf = freemo::nn::detail::bf16;
  using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const auto n = static_cast<Eigen::Index>(kPeakSize);
  const Mat a = Mat::Random(n, n), b = Mat::Random(n, n);
  Mat c(n, n);
  bf::Buffer a16;
  bf::PanelBuffer b16;
  if (precision == Precision::bf16) {  // the kernel alone: operands converted once, outside the timing
    bf::pack_rows_operand(a.data(), kPeakSize, true, kPeakSize, kPeakSize, a16);
    bf::pack_panel_operand(b.data(), kPeakSize, false, kPeakSize, kPeakSize, b16);
  }
  for (auto _ : state) {
    if (precision == Precision::bf16)
      bf::gemm_packed(kPeakSize, kPeakSize, bf::padded_depth(kPeakSize), a16.data(), b16.data(), c.data(), kPeakSize,
                      false);
    else
      c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, 2.0 * static_cast<double>(kPeakSize * kPeakSize * kPeakSize), 0.0);
}

void BM_PeakReadBandwidth(benchmark::State& state) {
  const std::size_t n = (std::size_t{512} << 20) / sizeof(float);
  std::vector<float> data(n, 1.0f);
  for (auto _ : state) {
    Eigen::Map<const Eigen::ArrayXf> m(data.data(), static_cast<Eigen::Index>(n));
    float s = m.sum();
    benchmark::DoNotOptimize(s);
  }
  state.counters["bytes/s"] = benchmark::Counter(static_cast<double>(n * sizeof(float)) *
                                                     static_cast<double>(state.iterations()),
                                                 benchmark::Counter::kIsRate);
}

// Case names are the ones bench/peer_pytorch_model.py uses; the last part is the precision of the products.
void register_all() {
  std::vector<Precision> precisions{Precision::fp32};
  if (freemo::nn::bf16_supported()) precisions.push_back(Precision::bf16);
  for (Precision p : precisions) {
    const std::string tag = std::string("/") + freemo::nn::precision_name(p);
    for (std::size_t b : {std::size_t{1}, std::size_t{64}})
      for (Mode m : {Mode::trans, Mode::zero}) {
        const std::string name =
            std::string("Generate/") + (m == Mode::trans ? "trans" : "zero") + "/B" + std::to_string(b) + tag;
        benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& s) { BM_Generate(s, m, b, p); })
            ->Unit(benchmark::kMillisecond);
      }
    for (Mode m : {Mode::trans, Mode::zero}) {
      const std::string name = std::string("Objective/") + (m == Mode::trans ? "trans" : "zero") + "/B64" + tag;
      benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& s) { BM_Objective(s, m, 64, p); })
          ->Unit(benchmark::kMillisecond);
    }
    benchmark::RegisterBenchmark(("TrainStep/B64+64" + tag).c_str(),
                                 [=](benchmark::State& s) { BM_TrainStep(s, 64, p); })
        ->Unit(benchmark::kMillisecond);
    for (std::size_t t : {std::size_t{1}, std::size_t{2}}) {
      const std::string name = "TrainerStep/B64+64" + tag + "/threads:" + std::to_string(t);
      benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& s) { BM_TrainerStep(s, t, p); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    }
    benchmark::RegisterBenchmark(("Peak/GEMM" + tag).c_str(), [=](benchmark::State& s) { BM_PeakGemm(s, p); })
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("Peak/ReadBandwidth", BM_PeakReadBandwidth)->Unit(benchmark::kMillisecond);
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::AddCustomContext("model", "PaperFreeMo<float> (" + std::to_string(Net::parameter_count) + " parameters)");
  benchmark::AddCustomContext("eigen_version", std::to_string(EIGEN_WORLD_VERSION) + "." +
                                                   std::to_string(EIGEN_MAJOR_VERSION) + "." +
                                                   std::to_string(EIGEN_MINOR_VERSION));
  benchmark::AddCustomContext("eigen_simd", Eigen::SimdInstructionSetsInUse());
  benchmark::AddCustomContext("eigen_threads", std::to_string(Eigen::nbThreads()));
  benchmark::AddCustomContext("bf16", freemo::nn::bf16_supported() ? "AVX512_BF16 (bf16 cases registered)"
                                                                   : "not on this CPU (no bf16 cases)");
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
