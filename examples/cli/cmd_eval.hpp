// `freemo eval --model M --manifest FILE [--split test] [--samples 64] -o REPORT.md|REPORT.json`: evaluates a trained
// FreeMo on the clips of one split of a manifest against their ground truth and against the paper's baselines, with
// the metrics of docs/evaluation.md (paper §4.1-4.3, Tables 1-2 and 5; official src/evaluation/metrics.py for LVD).
//
//   generation  for each clip: `samples` sequences (the generate loop, model/generate.hpp) from the clip's first 25
//               ground-truth frames as the initial pose (the same for every sample), with the keyword switch when a
//               .TextGrid lies next to the audio, else the prosody switch; the clip's ground truth in the same
//               localised units (motion/dataset.hpp load_clip)
//   rows        the model; the baselines Last-step Velocity and Mean Velocity (one sequence each, eval/baselines.hpp),
//               a random real window of the training split (`samples` sequences); the deterministic regression
//               baseline with --regression M (a model trained with `freemo train --no-vae`: the kit's model with its
//               VAE removed); the model itself with every switch code 0 (z = 0 everywhere, no model needed); the
//               ablations of paper Table 5 with
//               --ablation-no-rhythm M2 / --ablation-no-reg M3 (models trained with `freemo train --no-rhythm-loss` /
//               `--no-reg-loss`); the ground truth itself, for reference
//   metrics     LVD (arm-and-hand points, per clip and averaged), diversity (per clip, averaged; rows of one
//               sequence have none), BeatAlign (shoulders, elbows and wrists against the speech onsets), FGD (the
//               fixed autoencoder protocol trained on the training split's real 25-frame windows, cut every 5
//               frames; the real side is the split's ground-truth windows cut every 5 frames, the generated side
//               windows cut every 25 frames), quality (the fixed classifier protocol freemo-quality-v2: the training
//               split's real windows against as many of the row's windows as the ground truth has, 16 repeats;
//               the rows of real motion, the random real window and the ground truth, show what real motion scores)
// Every row also gets the quality score's standard error and range over the repeats and the mean absolute velocity
// and acceleration of its windows (motion_energy.hpp), in a second table; with --quality-views the quality of the
// windows' mean poses alone and of their motion alone (window_views.hpp), which tells what the classifier goes by.
// With --save-samples DIR every row's sequences (as the metrics see them, localised units) and the real training
// windows are written to DIR as .npy files (save_samples below names them), for analyses outside the kit.
// With --smooth-seams every generated row's chunk seams are smoothed as the official visualisation does
// (model/seam_smoothing.hpp) before any metric; the baselines and the ground truth are left as they are.
// The report: a Markdown file of tables (.md) or one JSON object (.json), written atomically. A progress bar on
// standard error (--no-progress to hide it).
#pragma once

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>
#include <xtensor/xview.hpp>

#include "cli/command.hpp"
#include "cli/model_presets.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/core/progress.hpp"
#include "freemo/eval/baselines.hpp"
#include "freemo/eval/beat_align.hpp"
#include "freemo/eval/diversity.hpp"
#include "freemo/eval/fgd.hpp"
#include "freemo/eval/lvd.hpp"
#include "freemo/eval/motion_energy.hpp"
#include "freemo/eval/motion_input.hpp"
#include "freemo/eval/quality.hpp"
#include "freemo/eval/window_views.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/seam_smoothing.hpp"
#include "freemo/model/switch.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/dataset.hpp"

namespace freemo::cli {

namespace eval_cli {

struct Settings {
  std::string model, manifest, split = "test", output, no_rhythm, no_reg, regression, save_fgd_encoder, save_samples;
  std::size_t samples = 64, quality_repeats = 16;
  double switch_rate = 0;  ///< > 0: the prosody switch marks this fraction of the chunks (model/switch_prosody.hpp)
  std::uint64_t seed = 0, metric_seed = 1;
  bool no_progress = false;
  bool smooth_seams = false;  ///< every generated row's seams smoothed (model/seam_smoothing.hpp)
  bool quality_views = false;  ///< also the quality of the windows' mean poses and of their motion (window_views.hpp)
};

/// One evaluated clip: its ground truth, the audio, the switch codes the model gets.
struct ClipInput {
  std::string name;
  std::filesystem::path audio;
  Tensor<double> gt;            ///< (frames, 108), localised; a missing point at (0, 0) (motion/dataset.hpp)
  std::vector<std::size_t> missing;  ///< the points missing in every frame of the ground truth
  std::vector<int> codes;       ///< one per 1 s chunk
  std::string switch_what;      ///< keyword (file) or prosody
  std::vector<double> beats;    ///< audio onsets in seconds
};

/// `samples` sequences for each clip with the model in `path` (codes all 0 when `zero_codes`), localised units.
template <class Net>
std::vector<Tensor<double>> generate_clips(const io::Checkpoint& ckpt, const std::string& path,
                                           const std::vector<ClipInput>& clips, bool zero_codes, const Settings& s) {
  model::Parameters<Net> params(Net{}, 0);
  model::load_into(params, ckpt, path);
  const model::ModelCard<float> card = model::model_card<float>(ckpt, path);
  const audio::MfccOptions fopt = card.feature_options();
  const audio::Mfcc<float> mfcc(fopt);
  const std::size_t rows = audio::feature_frames_per_motion_frame(fopt, card.fps);
  std::vector<Tensor<double>> out;
  for (const ClipInput& c : clips) {
    audio::ReadOptions ro;
    ro.sample_rate = fopt.sample_rate;
    const audio::Audio sound = audio::read_audio(c.audio, ro);
    const Tensor<float> features = mfcc.compute(sound.samples);
    std::vector<int> codes = c.codes;
    if (zero_codes) std::fill(codes.begin(), codes.end(), 0);
    const std::size_t T = card.frames_per_chunk, D = Net::pose_dim;
    if (c.gt.shape()[0] < T || c.gt.shape()[1] != D)
      throw shape_error("eval: clip " + c.name + " has " + shape_string(c.gt.shape()) + " frames; the initial pose "
                        "needs at least " + std::to_string(T) + " frames of " + std::to_string(D));
    Tensor<float> initial = Tensor<float>::from_shape({T, D});
    for (std::size_t i = 0; i < T * D; ++i) initial.data()[i] = static_cast<float>(c.gt.data()[i]);
    const model::GenerateOptions gopt = model::generate_options(card, s.samples, s.seed);
    Tensor<float> m =
        model::generate(params.net(), params.weights(), card.stats, features, rows, codes, initial, gopt);
    if (s.smooth_seams) model::smooth_seams(m, {.chunk = T});
    // The points the model never saw come out NaN; the ground truth lacks them too (checked by the caller) and
    // holds them at (0, 0), so they are compared as that constant and add nothing to any metric.
    for (auto& v : m)
      if (std::isnan(v)) v = 0.0f;
    out.push_back(xt::cast<double>(m));
  }
  return out;
}

inline std::vector<std::size_t> arm_points() { return {2, 3, 4, 5, 6, 7}; }  // shoulders, elbows, wrists

/// Windows of 25 frames every `stride` frames of (samples, frames, 108) or (frames, 108), as float.
inline Tensor<float> windows(const Tensor<double>& x, std::size_t stride) {
  const Tensor<float> f = xt::cast<float>(x);
  return eval::cut_windows(f, 25, stride);
}

/// Windows of several motions joined along the first axis.
inline Tensor<float> join(const std::vector<Tensor<float>>& parts) {
  std::size_t n = 0;
  for (const auto& p : parts) n += p.shape()[0];
  Tensor<float> out = Tensor<float>::from_shape({n, 25, 108});
  std::size_t at = 0;
  for (const auto& p : parts) {
    std::copy(p.data(), p.data() + p.size(), out.data() + at);
    at += p.size();
  }
  return out;
}

struct Row {
  std::string name, note;
  std::string file;                    ///< the stem of its --save-samples files
  std::vector<Tensor<double>> motion;  ///< per clip: (samples, frames, 108)
  nlohmann::ordered_json result;
};

inline std::string fmt(const nlohmann::ordered_json& v, int digits = 4) {
  if (v.is_null()) return "–";
  std::ostringstream o;
  o << std::setprecision(digits) << v.get<double>();
  return o.str();
}

/// --save-samples: DIR/real_train_windows.npy (windows, 25, 108) and DIR/<row>.clip<i>.npy (samples, frames, 108),
/// or (frames, 108) for the rows of one sequence (the ground truth, the velocity baselines), for every row and clip i
/// of the split: float32, localised units, as every metric sees them (seams smoothed with --smooth-seams); each file
/// written atomically, so `freemo metrics --pred <row>.clip<i>.npy --gt ground_truth.clip<i>.npy` reads them.
inline void make_samples_folder(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw io_error("eval: cannot make the --save-samples folder '" + dir.string() + "'" +
                   (ec ? ": " + ec.message() : std::string()));
}

inline void save_samples(const std::filesystem::path& dir, const Tensor<float>& real, const std::vector<Row>& rows) {
  io::save_npy(dir / "real_train_windows.npy", real);
  for (const Row& r : rows)
    for (std::size_t i = 0; i < r.motion.size(); ++i) {
      Tensor<float> m = xt::cast<float>(r.motion[i]);
      if (m.shape()[0] == 1) m = Tensor<float>(xt::view(m, 0, xt::all(), xt::all()));  // one sequence: (frames, 108)
      io::save_npy(dir / (r.file + ".clip" + std::to_string(i) + ".npy"), m);
    }
}

inline std::string markdown(const nlohmann::ordered_json& j) {
  std::ostringstream o;
  o << "# freemo eval\n\n";
  o << "- model: `" << j["model"].get<std::string>() << "`\n- manifest: `" << j["manifest"].get<std::string>()
    << "`, split `" << j["split"].get<std::string>() << "`: " << j["clips"].size() << " clips\n- samples per clip: "
    << j["samples"] << ", generation seed " << j["seed"] << ", metric seed " << j["metric_seed"] << "\n";
  if (j["seams_smoothed"].get<bool>())
    o << "- the generated rows' chunk seams smoothed as the official visualisation (draw_utils `smooth`)\n";
  o << "- real training windows: " << j["real_train_windows"] << " (25 frames, every 5 frames)\n";
  if (j.contains("samples_saved"))
    o << "- every row's sequences saved in `" << j["samples_saved"].get<std::string>() << "` (--save-samples)\n";
  for (const auto& c : j["clips"])
    o << "- clip " << c["name"].get<std::string>() << ": " << c["frames"] << " frames, switch "
      << c["switch"].get<std::string>() << " " << c["codes"].get<std::string>() << ", " << c["audio_beats"]
      << " audio beats\n";
  o << "\n| method | LVD ↓ | diversity | BeatAlign | FGD ↓ | quality (P(real)) | held-out acc. | quality, all windows (v1) |\n"
       "|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& r : j["rows"]) {
    const auto get = [&](const char* k) { return r.contains(k) ? r[k] : nlohmann::ordered_json(); };
    const auto q = r.contains("quality") ? r["quality"] : nlohmann::ordered_json::object();
    const auto q1 = r.contains("quality_all_windows") ? r["quality_all_windows"] : nlohmann::ordered_json::object();
    o << "| " << r["method"].get<std::string>() << " | " << fmt(get("lvd")) << " | " << fmt(get("diversity")) << " | "
      << fmt(get("beat_align")) << " | " << fmt(get("fgd")) << " | "
      << fmt(q.contains("score") ? q["score"] : nlohmann::ordered_json()) << " | "
      << fmt(q.contains("heldout_accuracy") ? q["heldout_accuracy"] : nlohmann::ordered_json()) << " | "
      << fmt(q1.contains("score") ? q1["score"] : nlohmann::ordered_json()) << " |\n";
  }
  o << "\nPer clip (LVD / diversity / BeatAlign):\n\n| method |";
  for (const auto& c : j["clips"]) o << " " << c["name"].get<std::string>() << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < j["clips"].size(); ++i) o << "---|";
  o << "\n";
  for (const auto& r : j["rows"]) {
    o << "| " << r["method"].get<std::string>() << " |";
    for (const auto& pc : r["per_clip"])
      o << " " << fmt(pc["lvd"]) << " / " << fmt(pc.contains("diversity") ? pc["diversity"] : nlohmann::ordered_json())
        << " / " << fmt(pc["beat_align"]) << " |";
    o << "\n";
  }
  const bool views = j["quality_views"].get<bool>();
  o << "\nQuality in detail (freemo-quality-v2: the mean over the repeats, its standard error and the repeats' range)"
       " and the motion of the windows the classifier sees (arm-and-hand points, per frame):\n\n"
       "| method | quality | ± s.e. | repeats' range |";
  if (views) o << " mean pose only | ± s.e. | motion only | ± s.e. |";
  o << " mean abs. velocity | mean abs. acceleration |\n|---|---:|---:|---:|";
  if (views) o << "---:|---:|---:|---:|";
  o << "---:|---:|\n";
  const auto& re = j["real_train_motion_energy"];
  o << "| real training windows (the classifier's real side) | – | – | – |";
  if (views) o << " – | – | – | – |";
  o << " " << fmt(re["velocity"]) << " | " << fmt(re["acceleration"]) << " |\n";
  for (const auto& r : j["rows"]) {
    o << "| " << r["method"].get<std::string>() << " |";
    if (r.contains("quality")) {
      const auto& q = r["quality"];
      o << " " << fmt(q["score"]) << " | " << fmt(q["score_se"], 2) << " | " << fmt(q["score_min"], 2) << " – "
        << fmt(q["score_max"], 2) << " |";
    } else {
      o << " – | – | – |";
    }
    if (views) {
      if (r.contains("quality_views"))
        for (const char* v : {"mean_pose", "motion"})
          o << " " << fmt(r["quality_views"][v]["score"]) << " | " << fmt(r["quality_views"][v]["score_se"], 2) << " |";
      else
        o << " – | – | – | – |";
    }
    if (r.contains("motion_energy"))
      o << " " << fmt(r["motion_energy"]["velocity"]) << " | " << fmt(r["motion_energy"]["acceleration"]) << " |\n";
    else
      o << " – | – |\n";
  }
  o << "\nNotes:\n\n";
  for (const auto& r : j["rows"])
    if (r.contains("note")) o << "- " << r["method"].get<std::string>() << ": " << r["note"].get<std::string>() << "\n";
  for (const auto& n : j["notes"]) o << "- " << n.get<std::string>() << "\n";
  return o.str();
}

inline int run(const Settings& s) {
  namespace fs = std::filesystem;
  const std::string ext = fs::path(s.output).extension().string();
  if (ext != ".md" && ext != ".json") throw value_error("eval: -o must end in .md or .json, got '" + s.output + "'");
  if (s.samples == 0) throw value_error("eval: --samples must be positive");
  if (s.quality_repeats == 0) throw value_error("eval: --quality-repeats must be positive");
  if (!(s.switch_rate >= 0 && s.switch_rate <= 1)) throw value_error("eval: --switch-rate must be in [0, 1]");
  const std::optional<motion::Split> split = motion::parse_split(s.split);
  if (!split) throw value_error("eval: unknown --split '" + s.split + "' (train, val or test)");
  if (!s.save_samples.empty()) make_samples_folder(s.save_samples);  // before the long part

  const io::Checkpoint ckpt = io::load_checkpoint(s.model);
  const model::ModelCard<float> card = model::model_card<float>(ckpt, s.model);
  struct Extra {
    std::string name, path, note, file;
  };
  std::vector<Extra> ablations;
  if (!s.no_rhythm.empty())
    ablations.push_back(
        {"FreeMo without L_r (ablation)", s.no_rhythm, "the model of --ablation-no-rhythm", "no_rhythm"});
  if (!s.no_reg.empty())
    ablations.push_back({"FreeMo without L_reg (ablation)", s.no_reg, "the model of --ablation-no-reg", "no_reg"});
  std::vector<io::Checkpoint> ablation_ckpts;
  for (const auto& a : ablations) ablation_ckpts.push_back(io::load_checkpoint(a.path));
  std::optional<io::Checkpoint> regression;
  if (!s.regression.empty()) {
    regression = io::load_checkpoint(s.regression);
    if (model::model_card<float>(*regression, s.regression).latent)
      throw value_error("eval: --regression '" + s.regression + "' was trained with its VAE; the deterministic "
                        "regression baseline is a model trained with `freemo train --no-vae`");
  }

  // The clips: ground truth in localised units at the model's frame rate.
  const motion::Manifest manifest = motion::load_manifest(s.manifest);
  const std::vector<motion::Split> splits = motion::assign_splits(manifest);
  motion::DatasetOptions dopt;
  dopt.fps = card.fps;
  dopt.features = card.feature_options();
  const audio::Mfcc<float> mfcc(dopt.features, audio::FftRigor::estimate);
  std::vector<ClipInput> clips;
  std::vector<Tensor<float>> train_windows;
  for (std::size_t i = 0; i < manifest.clips.size(); ++i) {
    if (splits[i] != *split && splits[i] != motion::Split::train) continue;
    const motion::ManifestEntry& e = manifest.clips[i];
    const motion::Clip<float> c = motion::load_clip<float>(e.audio, e.motion, dopt, mfcc, manifest.where(e));
    const Tensor<double> gt = xt::cast<double>(c.frames);
    if (splits[i] == motion::Split::train) {
      if (gt.shape()[0] >= 25) train_windows.push_back(windows(gt, 5));
      if (*split != motion::Split::train) continue;
    }
    ClipInput in;
    in.name = manifest.where(e);
    in.audio = e.audio;
    in.gt = gt;
    for (std::size_t p = 0; p < gt.shape()[1] / 2; ++p) {
      bool seen = false;
      for (std::size_t f = 0; f < gt.shape()[0] && !seen; ++f) seen = c.confidence(f, 2 * p) > 0;
      if (!seen) in.missing.push_back(p);
    }
    audio::ReadOptions ro;
    ro.sample_rate = dopt.features.sample_rate;
    const audio::Audio sound = audio::read_audio(e.audio, ro);
    const std::size_t n = model::chunks_for_duration(sound.duration());
    if (n == 0) throw value_error("eval: '" + e.audio.string() + "' holds no samples");
    fs::path tg = e.audio;
    tg.replace_extension(".TextGrid");
    if (fs::exists(tg)) {
      in.codes = model::KeywordSwitch::from_file(tg.string()).codes(n);
      in.switch_what = "keyword (" + tg.filename().string() + ")";
    } else {
      model::ProsodySwitchOptions po;
      po.rate = s.switch_rate;
      in.codes = model::ProsodySwitch<float>(sound, po).codes(n);
      in.switch_what = s.switch_rate > 0 ? "prosody at rate " + std::to_string(s.switch_rate) : "prosody";
    }
    in.beats = eval::audio_beats<float>(audio::read_audio(e.audio).samples);
    clips.push_back(std::move(in));
  }
  if (clips.empty()) throw value_error("eval: '" + s.manifest + "' has no clip in the " + s.split + " split");
  if (train_windows.empty())
    throw value_error("eval: '" + s.manifest + "' has no training clip of 25 frames or more: the FGD autoencoder, the "
                      "quality classifier and the random-window baseline need the real training windows");
  const Tensor<float> real = join(train_windows);
  const Tensor<double> real_d = xt::cast<double>(real);

  const std::size_t models = 2 + ablations.size() + (regression ? 1 : 0);
  const std::size_t jobs = clips.size() * models + 5 + models;
  ProgressBar bar("eval", jobs, "jobs/s", !s.no_progress);
  std::size_t done = 0;
  auto tick = [&](const std::string& what) { bar.update(++done, what); };

  std::vector<Row> rows;
  auto gen = [&](const io::Checkpoint& c, const std::string& path, bool zero) {
    const model::ModelCard<float> k = model::model_card<float>(c, path);
    for (const ClipInput& clip : clips)
      for (std::size_t p : k.absent_points)
        if (std::find(clip.missing.begin(), clip.missing.end(), p) == clip.missing.end())
          throw value_error("eval: the model '" + path + "' never saw the point " + motion::freemo54().joints[p] +
                            " in training, but the ground truth of " + clip.name + " holds it; evaluate the model "
                            "on data that lacks the same points");
    auto m = with_preset(k.preset, [&]<class Net>() { return generate_clips<Net>(c, path, clips, zero, s); });
    done += clips.size() - 1;
    tick("generated with " + fs::path(path).filename().string());
    return m;
  };
  rows.push_back({"FreeMo", "the model: " + s.model, "freemo", gen(ckpt, s.model, false), {}});
  if (regression)
    rows.push_back({"Deterministic regression (FreeMo without its VAE)",
                    "the model of --regression, trained with `freemo train --no-vae` (z = 0 at every chunk, no "
                    "L_vae): " + s.regression,
                    "regression", gen(*regression, s.regression, false),
                    {}});
  rows.push_back({"FreeMo, all codes 0 (z = 0)",
                  "the model generated with every switch code 0: z = 0 everywhere, G_r added at every chunk",
                  "all_codes_0", gen(ckpt, s.model, true),
                  {}});
  for (std::size_t a = 0; a < ablations.size(); ++a)
    rows.push_back({ablations[a].name, ablations[a].note + ": " + ablations[a].path, ablations[a].file,
                    gen(ablation_ckpts[a], ablations[a].path, false), {}});
  {
    Row lsv{"Last-step Velocity", "one sequence per clip", "last_step_velocity", {}, {}};
    Row mv{"Mean Velocity", "one sequence per clip (signed mean velocity)", "mean_velocity", {}, {}};
    Row rr{"Random real window (training split)", "", "random_real_window", {}, {}};
    Row gt{"Ground truth (reference)", "the clips themselves", "ground_truth", {}, {}};
    Rng rng(s.metric_seed);
    for (const ClipInput& c : clips) {
      lsv.motion.push_back(eval::as_samples("eval", "baseline", eval::last_step_velocity(c.gt, 25)));
      mv.motion.push_back(eval::as_samples("eval", "baseline", eval::mean_velocity(c.gt, 25)));
      rr.motion.push_back(eval::random_real_window(real_d, c.gt.shape()[0], s.samples, rng));
      gt.motion.push_back(eval::as_samples("eval", "ground truth", c.gt));
    }
    rr.note = std::to_string(s.samples) + " sequences per clip from the training split's real windows (Rng(" +
              std::to_string(s.metric_seed) + "))";
    rows.push_back(std::move(lsv));
    rows.push_back(std::move(mv));
    rows.push_back(std::move(rr));
    rows.push_back(std::move(gt));
  }

  if (!s.save_samples.empty()) save_samples(s.save_samples, real, rows);

  // FGD's autoencoder on the training split's real windows (the fixed protocol).
  eval::FgdTrainOptions fo;
  fo.seed = s.metric_seed;
  const eval::FgdAutoencoder<> ae = eval::FgdAutoencoder<>::train(real, fo);
  if (!s.save_fgd_encoder.empty()) ae.save(s.save_fgd_encoder);  // atomic, like every checkpoint
  tick("FGD autoencoder");
  std::vector<Tensor<float>> gt_parts;
  for (const ClipInput& c : clips)
    if (c.gt.shape()[0] >= 25) gt_parts.push_back(windows(c.gt, 5));
  const Tensor<float> gt_windows = join(gt_parts);
  // The quality score's window count: the ground truth's windows every 25 frames (what its own row holds).
  std::size_t quality_count = 0;
  for (const ClipInput& c : clips)
    if (c.gt.shape()[0] >= 25) quality_count += windows(c.gt, 25).shape()[0];

  const auto pts = eval::arm_hand_points();
  const auto arms = arm_points();
  Tensor<float> real_mean_pose, real_motion;
  if (s.quality_views) real_mean_pose = eval::mean_pose_windows(real), real_motion = eval::motion_windows(real);
  const eval::LvdOptions lo{};
  const eval::BeatAlignOptions bo{.sigma = 0.1, .fps = card.fps, .order = 3};
  nlohmann::ordered_json report;
  report["model"] = s.model;
  report["manifest"] = s.manifest;
  report["split"] = s.split;
  report["samples"] = s.samples;
  report["seed"] = s.seed;
  report["metric_seed"] = s.metric_seed;
  report["seams_smoothed"] = s.smooth_seams;
  report["real_train_windows"] = real.shape()[0];
  {
    const eval::MotionEnergy e = eval::motion_energy(eval::select_points(real, pts));
    report["real_train_motion_energy"] = {{"velocity", e.velocity}, {"acceleration", e.acceleration}};
  }
  report["quality_views"] = s.quality_views;
  if (!s.save_samples.empty()) report["samples_saved"] = s.save_samples;
  report["fgd_encoder"] = {{"protocol", eval::fgd_protocol_name}, {"final_loss", ae.final_loss()}};
  if (!s.save_fgd_encoder.empty()) report["fgd_encoder"]["saved"] = s.save_fgd_encoder;
  report["clips"] = nlohmann::ordered_json::array();
  for (const ClipInput& c : clips)
    report["clips"].push_back({{"name", c.name}, {"frames", c.gt.shape()[0]}, {"switch", c.switch_what},
                               {"codes", model::codes_string(c.codes)}, {"audio_beats", c.beats.size()}});
  report["rows"] = nlohmann::ordered_json::array();
  for (Row& r : rows) {
    nlohmann::ordered_json j;
    j["method"] = r.name;
    double lvd_sum = 0, div_sum = 0, ba_sum = 0;
    std::size_t div_n = 0;
    std::vector<Tensor<float>> parts;
    j["per_clip"] = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < clips.size(); ++i) {
      const Tensor<double>& m = r.motion[i];
      nlohmann::ordered_json pc;
      pc["lvd"] = eval::lvd(eval::select_points(m, pts), eval::select_points(clips[i].gt, pts), lo);
      lvd_sum += pc["lvd"].get<double>();
      if (m.shape()[0] >= 2) {
        pc["diversity"] = eval::diversity(eval::select_points(m, pts));
        div_sum += pc["diversity"].get<double>();
        ++div_n;
      }
      pc["beat_align"] = eval::beat_align(eval::select_points(m, arms), clips[i].beats, bo);
      ba_sum += pc["beat_align"].get<double>();
      j["per_clip"].push_back(pc);
      parts.push_back(windows(m, 25));
    }
    const double n = double(clips.size());
    j["lvd"] = lvd_sum / n;
    if (div_n == clips.size()) j["diversity"] = div_sum / n;
    j["beat_align"] = ba_sum / n;
    const Tensor<float> w = join(parts);
    j["windows"] = w.shape()[0];
    if (w.shape()[0] > 0) {
      const eval::MotionEnergy energy = eval::motion_energy(eval::select_points(w, pts));
      j["motion_energy"] = {{"velocity", energy.velocity}, {"acceleration", energy.acceleration}};
    }
    if (w.shape()[0] >= 2 && gt_windows.shape()[0] >= 2) j["fgd"] = ae.fgd(gt_windows, w);
    if (w.shape()[0] >= quality_count && quality_count >= 4 && real.shape()[0] >= 4) {
      eval::QualityTrainOptions qo;
      qo.seed = s.metric_seed;
      // v2 (the table): every row at the ground truth's window count, --quality-repeats times; v1 on all windows.
      const eval::QualityAtCountResult q =
          eval::QualityClassifier<>::evaluate_at_count(real, w, quality_count, s.quality_repeats, qo);
      const eval::QualityResult all = eval::QualityClassifier<>::evaluate(real, w, qo);
      j["quality"] = {{"protocol", eval::quality_at_count_protocol_name}, {"score", q.score},
                      {"score_min", q.score_min}, {"score_max", q.score_max},
                      {"heldout_accuracy", q.heldout_accuracy}, {"windows", q.count}, {"repeats", q.repeats}};
      j["quality"]["score_se"] = q.score_se;
      j["quality_all_windows"] = {{"protocol", eval::quality_protocol_name}, {"score", all.score},
                                  {"heldout_accuracy", all.heldout_accuracy}, {"heldout_generated",
                                  all.heldout_generated}};
      if (s.quality_views) {
        const auto view = [&](const Tensor<float>& r, const Tensor<float>& g) {
          const eval::QualityAtCountResult v =
              eval::QualityClassifier<>::evaluate_at_count(r, g, quality_count, s.quality_repeats, qo);
          return nlohmann::ordered_json{{"score", v.score}, {"score_se", v.score_se}};
        };
        j["quality_views"] = {{"mean_pose", view(real_mean_pose, eval::mean_pose_windows(w))},
                              {"motion", view(real_motion, eval::motion_windows(w))}};
      }
    } else {
      j["quality_skipped"] = "the protocol needs at least " + std::to_string(std::max<std::size_t>(4, quality_count)) +
                             " windows of 25 frames on the row's side and 4 real ones (this row " +
                             std::to_string(w.shape()[0]) + ", real " + std::to_string(real.shape()[0]) + ")";
    }
    if (!r.note.empty()) j["note"] = r.note;
    report["rows"].push_back(j);
    tick(r.name);
  }
  bar.close();
  report["notes"] = {
      "LVD: official Batch_LVD on the 49 arm-and-hand points, frames [25, L - 10), L = min(generated, ground truth); "
      "diversity: mean pairwise L1 of the samples on the same points (rows of one sequence have none)",
      "BeatAlign: speed minima (+-3 frames) of shoulders, elbows and wrists against the speech onsets, sigma 0.1 s",
      "FGD (" + std::string(eval::fgd_protocol_name) + "): autoencoder trained on the training split's real windows; "
      "real side: the split's ground-truth windows every 5 frames; the row's side: its windows every 25 frames",
      "quality (" + std::string(eval::quality_at_count_protocol_name) + "): mean P(real) on held-out windows of the "
      "row, classifier trained against the training split's real windows, at the ground truth's window count (" +
      std::to_string(quality_count) + " windows drawn from the row, " + std::to_string(s.quality_repeats) +
      " repeats, mean); the rows of real motion (random real window, ground truth) show what real motion scores. "
      "The JSON report also has the " + std::string(eval::quality_protocol_name) + " score on all the row's windows"};
  const std::string text = ext == ".json" ? report.dump(2) + "\n" : markdown(report);
  io::write_file_atomically(s.output, text);
  const auto lvd_of = [&](const std::string& method) {
    for (const auto& r : report["rows"])
      if (r["method"] == method) return fmt(r["lvd"]);
    return std::string("–");
  };
  std::cout << "wrote " << s.output << ": " << clips.size() << " clips, " << rows.size() << " rows; FreeMo LVD "
            << lvd_of("FreeMo") << ", Mean Velocity LVD " << lvd_of("Mean Velocity") << "\n";
  return 0;
}

}  // namespace eval_cli

inline Command add_eval(CLI::App& app) {
  auto s = std::make_shared<eval_cli::Settings>();
  CLI::App* cmd = app.add_subcommand("eval", "Evaluate a trained model on a manifest's split against its ground truth "
                                             "and the baselines (LVD, diversity, BeatAlign, FGD, quality)");
  cmd->add_option("--model", s->model, "A model file from `freemo train`")->required();
  cmd->add_option("--manifest", s->manifest, "Manifest with the split to evaluate and training clips")->required();
  cmd->add_option("--split", s->split, "The split to evaluate: test, val or train");
  cmd->add_option("--samples", s->samples, "Sequences generated per clip (official 64)")->check(whole_number(1));
  cmd->add_option("--seed", s->seed, "Seed of the generation: the latent draws (as freemo generate --seed)")
      ->check(whole_number());
  cmd->add_option("--metric-seed", s->metric_seed, "Seed of the FGD and quality protocols and the random window, "
                                                   "as freemo metrics --metric-seed (keep 1 for comparable numbers)")
      ->check(whole_number());
  cmd->add_option("--ablation-no-rhythm", s->no_rhythm, "A model trained with --no-rhythm-loss: adds its row");
  cmd->add_option("--ablation-no-reg", s->no_reg, "A model trained with --no-reg-loss: adds its row");
  cmd->add_option("--regression", s->regression,
                  "A model trained with --no-vae: adds the deterministic regression baseline's row");
  cmd->add_option("--switch-rate", s->switch_rate,
                  "Clips without a TextGrid: the prosody switch marks this fraction of the chunks (0: its median "
                  "rule, about half)");
  cmd->add_option("--quality-repeats", s->quality_repeats,
                  "Classifier runs averaged in the quality score (freemo-quality-v2: 16; fewer are faster, noisier)")
      ->check(whole_number(1));
  cmd->add_option("--save-fgd-encoder", s->save_fgd_encoder,
                  "Save the FGD autoencoder this run trains (freemo metrics --fgd-encoder takes it)");
  cmd->add_flag("--quality-views", s->quality_views,
                "Also score the windows' mean poses alone and their motion alone (what gives a row away)");
  cmd->add_option("--save-samples", s->save_samples,
                  "Write every row's sequences and the real training windows to this folder as .npy files");
  cmd->add_flag("--smooth-seams", s->smooth_seams,
                "Smooth the seams of every generated row as the official visualisation does (draw_utils smooth)");
  cmd->add_flag("--no-progress", s->no_progress, "No progress bar");
  cmd->add_option("-o,--output", s->output, "The report: REPORT.md (tables) or REPORT.json")->required();
  return {cmd, [s] { return eval_cli::run(*s); }};
}

}  // namespace freemo::cli
