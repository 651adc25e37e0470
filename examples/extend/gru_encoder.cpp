// Extension: the motion encoder f_enc over a GRU instead of the paper's LSTM. The whole change is one type alias:
// the kit's RecurrentMotionEncoder takes any one-layer recurrent layer, and nn::GRU is one.
//   build/bin/extend_gru_encoder tests/fixtures/dataset/manifest.txt
#include <cstdio>
#include <exception>

#include "extension_check.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/gru.hpp"

namespace fm = freemo::model;

// The paper structure at small widths (pose 108, hidden 16, content 8 + style 8, latent 8, fc 16, MFCC 13 x 100).
template <class T>
using GruEncoder = fm::RecurrentMotionEncoder<freemo::nn::GRU<108, 16, T>, 8, 8>;  // the swap

template <class T>
using GruFreeMo = fm::FreeMo<fm::PoseModeBranch<GruEncoder<T>, fm::ResPosteriorEncoder<8, 16, 8, T>,
                                                fm::AddLatentDecoder<8, 8, 8, 16, 16, T>,
                                                fm::LstmMotionDecoder<8, 16, 108, T>, fm::StandardNormalPrior<8, T>>,
                             fm::RhythmicBranch<fm::Audio2Pose<13, 4, 4, 4, 4, 4, 108, 25, T>>>;

int main(int argc, char** argv) try {
  extension::Checks checks{"gru_encoder"};
  extension::check_gradients<GruFreeMo<double>>(checks, 25, 100);
  const auto data = extension::load_dataset(argc, argv);
  fm::Parameters<GruFreeMo<float>> model(GruFreeMo<float>{}, 1);
  checks.expect(model.table().parameters.front().name == "pose.encoder.rnn.weight_ih_l0",
                "parameters named as PyTorch's nn.GRU: " + model.table().parameters.front().name);
  fm::Trainer<GruFreeMo<float>> trainer(model, data, extension::small_run());
  extension::check_training(checks, trainer, model, data, 60);
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_gru_encoder: %s\n", e.what());
  return 1;
}
