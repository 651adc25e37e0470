// Model benchmarks of the `paper` preset (freemo::model::PaperFreeMo<float>, 21,790,424 parameters) on one thread:
//
//   Generate/<trans|zero>/B<1|64>/<p>   one generation step, FreeMo::predict: the encoder on the previous
//                                       25-frame chunk, z from the prior (trans) or zero + G_r(audio) (zero), the
//                                       decoder's 25 frames (1 s of motion at 25 fps). Dropout off (inference).
//   Objective/<trans|zero>/B64/<p>      one training objective of 64 windows with its backward (parameter gradients).
//   TrainStep/B64+64/<p>                one training step: zero the gradients, objective(trans, 64 windows) +
//                                       objective(zero, 64 windows), both accumulating, clip_grad_norm(5), one Adam
//                                       step (lr 1e-4, the official trainer's optimiser), training mode (Dropout on
//                                       in G_r). In bf16 the encoder's and the posterior's forwards keep fp32
//                                       products, as `freemo train --precision bf16` does (model/fp32_parts.hpp),
//                                       and each weight is converted to bf16 once per step, as the Trainer does.
//   TrainStep/B64+64/bf16/none-kept     the same with every product in bf16 (--fp32-forward none): what keeping
//                                       those forwards in fp32 costs.
//   TrainerStep/B64+64/<p>/threads:N    the same step through freemo::model::Trainer (model/train.hpp) with N threads
//                                       (one shard per mode: the c = 1 and c = 0 batches in parallel at N = 2); wall
//                                       time.
//   TrainerStep/B64+64/<p>/threads:2/shards:2  two threads, each mode's batch in two shards of 32 windows: each
//                                       thread runs one shard of each mode (`freemo train --threads 2 --shards 2`).
//   Peak/GEMM/<p>                       this machine's matrix-product peak in each precision, for the rooflines: a
//                                       (1024 x 1024) x (1024 x 1024) product by the layers' kernel on operands
//                                       packed beforehand: the kit's fp32 kernel (Eigen's on a CPU without
//                                       AVX-512), the kit's bf16 kernel.
//   Peak/ReadBandwidth                  memory bandwidth: a sum over 512 MiB of float (bytes/s counter).
// <p> is the precision of the layers' matrix products (nn/precision.hpp): fp32, or bf16 where the CPU has
// AVX512_BF16 (the bf16 cases are not registered elsewhere, and the program says so in its context).
//
// bench/run_model_benchmarks.py runs this program with the PyTorch peer bench/peer_pytorch_model.py (the same model
// in PyTorch, tests/reference/freemo_reference.py) in the same run and prints the comparison (docs/performance.md).
//
// The kit's cases (Generate, Objective, TrainerStep, the peaks) are those of freemo/bench/generator_benchmarks.hpp
// under the names above; TrainStep, the step as the PyTorch peer writes it, is this program's own.
// Counters: GFLOP/s and FLOP_per_call (the layers' nominal forward FLOPs, counted by nn::FlopCounter during each
// case's warm-up call, nn/flops.hpp: a multiply-add is 2 FLOPs, element-wise work not counted, the counts PyTorch's
// layers compute; a case with a backward counts 3 x its forward, nominally); frames/s (generation) and RTF (seconds
// of motion per second of CPU time: generated, B x 1 s / time, or trained on); parameters, param_bytes, and for
// generation weight_bytes (4 or 2 bytes per parameter in the products' precision).
// Every case is steady state: the model, inputs, outputs and workspaces are made (and one warm-up call sizes the
// workspaces) once per case, shared by all its repetitions; the timed loop only calls the model.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "freemo/bench/generator_benchmarks.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/flops.hpp"
#include "freemo/nn/precision.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"

namespace {

using namespace freemo::model;
using Net = PaperFreeMo<float>;
using freemo::nn::Precision;
namespace fb = freemo::bench;
static_assert(Net::parameter_count == paper_parameter_count);

const char* const kModel = "paper";  // the one model every case shares

fb::Sizes sizes(Precision p) {
  fb::Sizes s;
  s.precision = p;
  return s;
}

// ---- TrainStep: the training step as the PyTorch peer writes it --------------------------------------------------
constexpr std::uint64_t kLossStep = 1000;  // the annealed loss weights' step (any value costs the same)

struct TrainCase {
  Window<float> trans, zero;
  Outputs<float> out;
  Net::Workspace ws_trans, ws_zero;
  freemo::optim::Adam<float> adam{freemo::optim::AdamOptions{1e-4}};
  freemo::nn::Bf16WeightCache weights_bf16;  // as model::Trainer keeps one in bf16
  std::uint64_t step = 0;
  double flops = 0, fp32_flops = 0;
};

void train_step(Parameters<Net>& model, TrainCase& c, const LossOptions& opt) {
  ++c.step;
  model.zero_grad();
  const freemo::nn::Context ctx{true, 1000 + c.step};
  {  // bf16: each weight converted once for both objectives, as the Trainer does (the last step changed them all)
    c.weights_bf16.invalidate();
    const freemo::nn::UseBf16WeightCache cached(
        freemo::nn::product_precision() == Precision::bf16 ? &c.weights_bf16 : nullptr);
    model.train_objective(ctx.child(0), Mode::trans, c.trans, opt, kLossStep, c.out, c.ws_trans);
    model.train_objective(ctx.child(1), Mode::zero, c.zero, opt, kLossStep, c.out, c.ws_zero);
  }
  freemo::optim::clip_grad_norm(model.gradients(), 5.0);
  c.adam.step(model);
}

/// `kept`: the forwards that keep fp32 products when `precision` is bf16 (Window::fp32_forward).
void BM_TrainStep(benchmark::State& state, std::size_t batch, Precision precision, Fp32Parts kept) {
  auto& model = fb::shared_model<Net>(kModel);
  const freemo::nn::ProductPrecision scope(precision);
  static std::unique_ptr<TrainCase> cases[3];  // fp32, bf16 keeping `kept`, bf16 keeping none
  auto& c = cases[precision == Precision::fp32 ? 0 : kept.empty() ? 2 : 1];
  const LossOptions opt = paper_loss_options();
  if (!c) {
    c = std::make_unique<TrainCase>();
    c->trans = fb::detail::random_window<Net>(sizes(precision), batch, 21);
    c->zero = fb::detail::random_window<Net>(sizes(precision), batch, 31);
    c->trans.fp32_forward = c->zero.fp32_forward = kept;
    const freemo::nn::FlopCounter counter;  // warm-up: sizes the workspaces and the optimiser state
    train_step(model, *c, opt);
    c->flops = 3.0 * static_cast<double>(counter.flops());
    c->fp32_flops = fb::detail::fp32_flops_of(sizes(precision), counter);
  }
  for (auto _ : state) {
    train_step(model, *c, opt);
    benchmark::DoNotOptimize(model.parameters().data());
    benchmark::ClobberMemory();
  }
  fb::detail::set_counters(state, fb::detail::per_call<Net>(c->flops, 2.0 * static_cast<double>(batch), c->fp32_flops));
  if (precision == Precision::bf16)  // the memory of the step's bf16 weight copies
    state.counters["bf16_cache_bytes"] = static_cast<double>(c->weights_bf16.bytes());
}

// Case names are the ones bench/peer_pytorch_model.py uses; the last part is the precision of the products.
void register_all() {
  std::vector<Precision> precisions{Precision::fp32};
  if (freemo::nn::bf16_supported()) precisions.push_back(Precision::bf16);
  for (Precision p : precisions) {
    const std::string tag = std::string("/") + freemo::nn::precision_name(p);
    for (std::size_t b : {std::size_t{1}, std::size_t{64}})
      for (Mode m : {Mode::trans, Mode::zero})
        fb::register_generate<Net>(kModel, std::string("Generate/") + (m == Mode::trans ? "trans" : "zero") +
                                               "/B" + std::to_string(b) + tag,
                                   sizes(p), m, b);
    for (Mode m : {Mode::trans, Mode::zero})
      fb::register_objective<Net>(kModel, std::string("Objective/") + (m == Mode::trans ? "trans" : "zero") +
                                              "/B64" + tag,
                                  sizes(p), m);
    benchmark::RegisterBenchmark(("TrainStep/B64+64" + tag).c_str(),
                                 [=](benchmark::State& s) { BM_TrainStep(s, 64, p, default_fp32_forward); })
        ->Unit(benchmark::kMillisecond);
    if (p == Precision::bf16)
      benchmark::RegisterBenchmark("TrainStep/B64+64/bf16/none-kept",
                                   [=](benchmark::State& s) { BM_TrainStep(s, 64, p, Fp32Parts{}); })
          ->Unit(benchmark::kMillisecond);
    for (std::size_t t : {std::size_t{1}, std::size_t{2}})
      fb::register_train_step<Net>(kModel, "TrainerStep/B64+64" + tag + "/threads:" + std::to_string(t), sizes(p),
                                   t);
    fb::register_train_step<Net>(kModel, "TrainerStep/B64+64" + tag + "/threads:2/shards:2", sizes(p), 2, 2);
    fb::register_gemm_peak(p);
  }
  fb::register_read_bandwidth();
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::AddCustomContext("model", "PaperFreeMo<float> (" + std::to_string(Net::parameter_count) + " parameters)");
  return fb::run(argc, argv);
}
