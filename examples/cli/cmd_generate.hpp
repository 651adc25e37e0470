// `freemo generate IN.wav [--textgrid F | --switch keyword|prosody|manual:0101...|bernoulli:P] [--initial F.npy]
// [--samples N] [--seed S] [--model M] -o OUT.npy|OUT.json`: body motion for a speech recording with a trained FreeMo
// (model/generate.hpp; official generate_on_audio.py / infer_on_audio).
//
//   frames      25 x ceil(duration in s): one 1 s chunk of 25 frames per started second
//   switch      keyword: the official word rule on --textgrid's words (the default with --textgrid); prosody: from
//               the audio alone (the default without); manual:0101...: one code per chunk (shorter strings are
//               refused); bernoulli:P: each chunk 1 with probability P (seeded by --seed)
//   initial     --initial F.npy in localised units (neck at 0, units of the neck-nose distance, y down): (25, 108),
//               (1, 25, 108), (N, 25, 108) or any (F >= 25, 108) of which the first 25 frames are taken; default: the
//               training data's mean pose, held still for 25 frames
//   output      .npy: float32 (samples, frames, 108) in localised units; .json: the official JSON layout (a list of
//               samples of frames of 108 values); written atomically. Points the model never saw in training (its
//               card's absent points, e.g. the eyes and ears of a capture skeleton) are NaN in .npy, null in .json
//   --model     a `freemo train` file; default: the bundled model (model_presets.hpp: bundled_model)
#pragma once

#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cli/command.hpp"
#include "cli/model_presets.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/seam_smoothing.hpp"
#include "freemo/model/switch_spec.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/json_motion.hpp"
#include "freemo/motion/npy_motion.hpp"
#include "freemo/motion/skeleton.hpp"
#include "freemo/text/textgrid.hpp"

namespace freemo::cli {

namespace generate_cli {

struct Settings {
  std::string input, textgrid, switch_spec, initial, model, output, precision = "fp32";
  std::size_t samples = 64;
  std::uint64_t seed = 0;
  bool smooth_seams = false;  ///< the official visualisation's seam smoothing (model/seam_smoothing.hpp)
};

/// The switch codes of `n` chunks as the options say; `what` describes them for the summary line.
inline std::vector<int> switch_codes(const Settings& s, const audio::Audio& sound, std::size_t n, std::string& what) {
  const model::SwitchSource source{.command = "generate"};
  const model::SwitchSpec spec = s.switch_spec.empty() ? model::default_switch_spec(!s.textgrid.empty())
                                                       : model::parse_switch_spec(s.switch_spec, source);
  if (spec.kind != model::SwitchKind::keyword && !s.textgrid.empty())
    throw value_error("generate: --textgrid is used by --switch keyword only");
  std::optional<text::TextGrid> words;
  if (!s.textgrid.empty()) words = text::read_textgrid(s.textgrid);
  what = spec.kind == model::SwitchKind::keyword ? spec.what + " (" + s.textgrid + ")" : spec.what;
  const model::SwitchInputs inputs{.chunks = n, .speech = &sound, .words = words ? &*words : nullptr, .seed = s.seed};
  return model::switch_codes(spec, inputs, source);
}

template <class Net>
int run(const Settings& s, const io::Checkpoint& ckpt, const std::string& model_path) {
  namespace fs = std::filesystem;
  const fs::path out(s.output);
  const std::string ext = out.extension().string();
  if (ext != ".npy" && ext != ".json") throw value_error("generate: -o must end in .npy or .json, got '" + s.output + "'");
  model::check_sample_count(s.samples, "generate: --samples");

  model::Parameters<Net> params(Net{}, 0);
  model::load_into(params, ckpt, model_path);
  const model::ModelCard<float> card = model::model_card<float>(ckpt, model_path);
  const audio::MfccOptions fopt = card.feature_options();
  audio::ReadOptions ro;
  ro.sample_rate = fopt.sample_rate;
  const audio::Audio sound = audio::read_audio(s.input, ro);
  const std::size_t n = model::chunks_for_duration(sound.duration());
  if (n == 0) throw value_error("generate: '" + s.input + "' holds no samples");
  std::string what;
  const std::vector<int> codes = switch_codes(s, sound, n, what);
  const audio::Mfcc<float> mfcc(fopt);
  if (mfcc.num_frames(sound.samples.size()) == 0)
    throw value_error("generate: '" + s.input + "' is " + std::to_string(sound.duration()) + " s long, shorter than one " +
                      fopt.name + " frame (" + std::to_string(fopt.frame_length) + " samples)");
  const Tensor<float> features = mfcc.compute(sound.samples);
  const Tensor<float> initial =
      s.initial.empty() ? card.mean_pose_chunk()
                        : model::initial_pose_frames(io::load_npy<float>(s.initial), card.frames_per_chunk,
                                                     Net::pose_dim, "--initial '" + s.initial + "'");

  model::GenerateOptions gopt = model::generate_options(card, s.samples, s.seed);
  gopt.precision = nn::parse_precision(s.precision);
  const std::size_t rows = audio::feature_frames_per_motion_frame(fopt, card.fps);
  Tensor<float> motion =
      model::generate(params.net(), params.weights(), card.stats, features, rows, codes, initial, gopt);
  if (s.smooth_seams) model::smooth_seams(motion, {.chunk = card.frames_per_chunk});

  if (ext == ".npy") {
    io::save_npy(out, motion);
  } else {  // the samples as motions; a NaN point (one the model never saw) becomes missing, written as null
    motion::save_official_json(out, motion::motions_from_array(motion, motion::freemo54(), card.fps, s.output));
  }
  std::cout << "wrote " << s.output << ": " << s.samples << " samples x " << motion.shape()[1] << " frames x "
            << Net::pose_dim << " (" << sound.duration() << " s of speech, " << n << " chunks, switch " << what
            << ": " << model::codes_string(codes) << "; model " << model_path << ", seed " << s.seed
            << (s.smooth_seams ? ", seams smoothed" : "") << ")\n";
  return 0;
}

}  // namespace generate_cli

inline Command add_generate(CLI::App& app) {
  auto s = std::make_shared<generate_cli::Settings>();
  CLI::App* cmd = app.add_subcommand("generate", "Generate body motion for a speech recording with a trained model");
  cmd->add_option("input", s->input, "Speech audio (WAV, FLAC, OGG, ... any rate and channel count)")->required();
  cmd->add_option("--textgrid", s->textgrid, "Praat TextGrid of the recording's words (for --switch keyword)");
  cmd->add_option("--switch", s->switch_spec,
                  "Switch codes: keyword (default with --textgrid), prosody (default without), prosody:R (the top R "
                  "of the chunks by onset count), manual:0101..., bernoulli:P");
  cmd->add_option("--initial", s->initial, "Initial pose .npy in localised units (default: the training mean pose)");
  cmd->add_option("--samples", s->samples, "Sequences to generate (official 64)")->check(whole_number(1));
  cmd->add_option("--precision", s->precision,
                  "Matrix products in fp32 or bf16 (bfloat16 operands, float sums; needs AVX512_BF16)")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_option("--seed", s->seed, "Seed of the generation: the latent draws (and bernoulli:P's codes)")
      ->check(whole_number());
  cmd->add_option("--model", s->model,
                  "A model file from `freemo train` (default: $FREEMO_MODEL when set, else the bundled model)");
  cmd->add_flag("--smooth-seams", s->smooth_seams,
                "Smooth the 7 frames around each chunk seam as the official visualisation does (draw_utils smooth)");
  cmd->add_option("-o,--output", s->output, "OUT.npy (float32 samples x frames x 108) or OUT.json")->required();
  return {cmd, [s] {
            const std::string path = s->model.empty() ? bundled_model().string() : s->model;
            const io::Checkpoint ckpt = io::load_checkpoint(path);
            const model::ModelCard<float> card = model::model_card<float>(ckpt, path);
            return with_preset(card.preset,
                               [&]<class Net>() { return generate_cli::run<Net>(*s, ckpt, path); });
          }};
}

}  // namespace freemo::cli
