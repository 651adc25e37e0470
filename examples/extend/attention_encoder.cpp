// Extension: a motion encoder f_enc built on self-attention instead of the paper's LSTM, written here from the kit's
// layers with no edit of the kit:
//   motion (B, P, T) -> per frame Linear(P -> E) + sinusoidal positional encoding -> 2 x nn::TransformerEncoderLayer
//   -> mean over time -> Linear(E -> C + S) -> e = [content | LayerNorm(S)(style)]
// It models freemo::model::MotionEncoder (an nn::Layer with pose_dim, content_dim and style_dim, the style half of
// its output already normalised), so FreeMo takes it in place of LstmMotionEncoder beside the other paper policies.
//   build/bin/extend_attention_encoder tests/fixtures/dataset/manifest.txt
#include <cstdio>
#include <exception>
#include <sstream>
#include <string>

#include "attention_encoder.hpp"
#include "extension_check.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/gradcheck.hpp"

namespace fm = freemo::model;
namespace nn = freemo::nn;

using extension::AttentionMotionEncoder;  // attention_encoder.hpp

// Pose 108 (the dataset's), E 16 with 4 heads and feed-forward 32, content 8 + style 8, latent 8, fc 16, MFCC 13.
template <class T>
using Encoder = AttentionMotionEncoder<108, 16, 4, 32, 8, 8, T>;
template <class T>
using AttentionFreeMo =
    fm::FreeMo<fm::PoseModeBranch<Encoder<T>, fm::ResPosteriorEncoder<8, 16, 8, T>,
                                  fm::AddLatentDecoder<8, 8, 8, 16, 16, T>, fm::LstmMotionDecoder<8, 16, 108, T>,
                                  fm::StandardNormalPrior<8, T>>,
               fm::RhythmicBranch<fm::Audio2Pose<13, 4, 4, 4, 4, 4, 108, 25, T>>>;

int main(int argc, char** argv) try {
  extension::Checks checks{"attention_encoder"};
  // The encoder alone, every input and parameter element (training mode: the dropout masks of a fixed seed).
  for (const bool training : {false, true}) {
    nn::GradcheckOptions go;
    go.training = training;
    const nn::GradcheckResult r = nn::gradcheck(Encoder<double>{}, {2, 108, 6}, go);
    std::ostringstream report;
    report << r;
    std::printf("      %s\n", report.str().c_str());
    checks.expect(r.passed && r.checked == 2 * 108 * 6 + Encoder<double>::parameter_count,
                  std::string("encoder gradient, ") + (training ? "training" : "eval") + " (" +
                      std::to_string(r.checked) + " elements, central differences)");
  }
  extension::check_gradients<AttentionFreeMo<double>>(checks, 25, 100);
  const auto data = extension::load_dataset(argc, argv);
  fm::Parameters<AttentionFreeMo<float>> model(AttentionFreeMo<float>{}, 1);
  checks.expect(model.info("pose.encoder.layers.1.self_attn.in_proj_weight").shape == freemo::Shape{48, 16},
                "parameters named as torch's nn.TransformerEncoder: pose.encoder.layers.1.self_attn.in_proj_weight");
  fm::Trainer<AttentionFreeMo<float>> trainer(model, data, extension::small_run());
  extension::check_training(checks, trainer, model, data, 60);
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_attention_encoder: %s\n", e.what());
  return 1;
}
