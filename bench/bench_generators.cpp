// The generators side by side: the cases of freemo/bench/generator_benchmarks.hpp (one generation step at batch 1
// and 64 in both modes, the streaming step, the objective with its backward in both modes, the Trainer's step at 1
// and 2 threads) for the paper and small presets and for the extensions of examples/extend/ composed at the paper's
// sizes, each with one policy swapped:
//
//   paper              model::PaperFreeMo<float> (21,790,424 parameters)
//   small              model::SmallFreeMo<float>
//   gru-encoder        f_enc over GRU(108 -> 1024) instead of LSTM(108 -> 1024) (the gru_encoder extension's alias)
//   mixture-prior      a learned mixture of 4 Gaussians over the 512 latent dimensions as the prior
//                      (examples/extend/mixture_prior.hpp)
//   attention-encoder  f_enc of 2 Transformer encoder layers (E 512, 8 heads, feed-forward 2048) over the 25 frames,
//                      mean over time, Linear(512 -> 1024) (examples/extend/attention_encoder.hpp)
//
// plus Peak/GEMM/fp32, this machine's matrix-product peak (the table's fraction of the peak). Case names
// <model>/Generate/<trans|zero>/B<b>, <model>/Stream/B1, <model>/Objective/<trans|zero>/B64,
// <model>/TrainStep/B64+64/threads:<n>. bench/run_generator_benchmarks.py runs it and prints the table
// (docs/benchmarking.md); `--benchmark_filter='^gru-encoder/'` runs one model.
#include <type_traits>

#include "attention_encoder.hpp"
#include "freemo/bench/generator_benchmarks.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/gru.hpp"
#include "mixture_prior.hpp"

namespace fm = freemo::model;

template <class Enc, class Prior = fm::StandardNormalPrior<512>>
using PaperWith = fm::FreeMo<fm::PoseModeBranch<Enc, fm::ResPosteriorEncoder<512, 1024, 512>,
                                                fm::AddLatentDecoder<512, 512, 512, 1024, 1024>,
                                                fm::LstmMotionDecoder<512, 1024, 108>, Prior>,
                             fm::RhythmicBranch<fm::Audio2Pose<13, 64, 128, 256, 256, 128, 108, 25>>>;

using PaperLstmEncoder = fm::LstmMotionEncoder<108, 1024, 512, 512>;
using GruEncoderFreeMo = PaperWith<fm::RecurrentMotionEncoder<freemo::nn::GRU<108, 1024>, 512, 512>>;
using MixturePriorFreeMo = PaperWith<PaperLstmEncoder, extension::LearnedMixturePrior<512, 4>>;
using AttentionEncoderFreeMo = PaperWith<extension::AttentionMotionEncoder<108, 512, 8, 2048, 512, 512, float>>;
static_assert(std::is_same_v<PaperWith<PaperLstmEncoder>, fm::PaperFreeMo<float>>);

int main(int argc, char** argv) {
  namespace fb = freemo::bench;
  fb::register_generator<fm::PaperFreeMo<float>>("paper");
  fb::register_generator<fm::SmallFreeMo<float>>("small");
  fb::register_generator<GruEncoderFreeMo>("gru-encoder");
  fb::register_generator<MixturePriorFreeMo>("mixture-prior");
  fb::register_generator<AttentionEncoderFreeMo>("attention-encoder");
  fb::register_gemm_peak(freemo::nn::Precision::fp32);
  return fb::run(argc, argv);
}
