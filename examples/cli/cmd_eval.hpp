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
//               the rows of real motion, the random real window and the ground truth, show what real motion scores);
//               the metrics and their order are the benchmark metrics of the kit's registry (eval/registry.hpp),
//               quality scored by its protocol v2 (eval_report.hpp)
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
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>
#include <xtensor/xview.hpp>

#include "cli/command.hpp"
#include "cli/eval_report.hpp"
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
#include "freemo/eval/registry.hpp"
#include "freemo/eval/window_views.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/model/checkpoint.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/seam_smoothing.hpp"
#include "freemo/model/switch_spec.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/text/textgrid.hpp"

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
};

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

/// The metrics of a row's sequences, per clip and averaged over the clips; a metric that does not apply to every
/// clip (diversity of a row of one sequence) gets no average.
inline void add_sequence_metrics(nlohmann::ordered_json& j, const Row& r, const std::vector<ClipInput>& clips,
                                 const eval::BeatAlignOptions& bo) {
  const std::vector<const eval::Metric*> metrics = row_metrics(eval::MetricScope::sequences);
  std::vector<double> sum(metrics.size(), 0.0);
  std::vector<std::size_t> count(metrics.size(), 0);
  j["per_clip"] = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < clips.size(); ++i) {
    eval::MetricInputs in;
    in.generated = &r.motion[i];
    in.ground_truth = &clips[i].gt;
    in.speech_beats = &clips[i].beats;
    in.beat_align = bo;
    nlohmann::ordered_json pc;
    for (std::size_t k = 0; k < metrics.size(); ++k) {
      if (eval::unmet_needs(metrics[k]->needs, in) != eval::MetricNeed::none) continue;
      const double v = metrics[k]->evaluate(in);
      pc[std::string(metrics[k]->name)] = v;
      sum[k] += v;
      ++count[k];
    }
    j["per_clip"].push_back(pc);
  }
  for (std::size_t k = 0; k < metrics.size(); ++k)
    if (count[k] == clips.size()) j[std::string(metrics[k]->name)] = sum[k] / double(clips.size());
}

/// What every row is scored against.
struct Scoring {
  const Tensor<float>& real;     ///< the training split's real windows (25 frames, every 5)
  eval::FgdAutoencoder<> ae;     ///< trained on `real` by the fixed protocol
  Tensor<float> gt_windows;      ///< the split's ground-truth windows, every 5 frames: FGD's real side
  std::size_t quality_count = 0;  ///< the quality protocol's window count: the ground truth's windows every 25
  Tensor<float> real_mean_pose, real_motion;  ///< --quality-views: the two views of `real`
  eval::BeatAlignOptions beat_align;
};

/// The row's windows of 25 frames, every 25 frames, of all the clips.
inline Tensor<float> row_windows(const Row& r) {
  std::vector<Tensor<float>> parts;
  for (const Tensor<double>& m : r.motion) parts.push_back(windows(m, 25));
  return join(parts);
}

/// The metrics of the row's windows (FGD): against the split's ground-truth windows; a distribution needs at least
/// 2 windows on each side.
inline void add_window_metrics(nlohmann::ordered_json& j, const Tensor<float>& w, const Scoring& sc) {
  if (w.shape()[0] < 2 || sc.gt_windows.shape()[0] < 2) return;
  eval::MetricInputs in;
  in.generated_windows = &w;
  in.real_windows = &sc.gt_windows;
  in.fgd_encoder = &sc.ae;
  for (const eval::Metric* m : row_metrics(eval::MetricScope::windows))
    if (eval::unmet_needs(m->needs, in) == eval::MetricNeed::none) j[std::string(m->name)] = m->evaluate(in);
}

/// --quality-views: the quality of the windows' mean poses alone and of their motion alone.
inline nlohmann::ordered_json quality_views(const Tensor<float>& w, const Scoring& sc, const Settings& s,
                                            const eval::QualityTrainOptions& qo) {
  const auto view = [&](const Tensor<float>& r, const Tensor<float>& g) {
    const eval::QualityAtCountResult v =
        eval::QualityClassifier<>::evaluate_at_count(r, g, sc.quality_count, s.quality_repeats, qo);
    return nlohmann::ordered_json{{"score", v.score}, {"score_se", v.score_se}};
  };
  return {{"mean_pose", view(sc.real_mean_pose, eval::mean_pose_windows(w))},
          {"motion", view(sc.real_motion, eval::motion_windows(w))}};
}

/// Quality: v2 (the table), every row at the ground truth's window count, --quality-repeats times; v1 on all the
/// row's windows.
inline void add_quality(nlohmann::ordered_json& j, const Tensor<float>& w, const Scoring& sc, const Settings& s) {
  const std::size_t count = sc.quality_count;
  if (!(w.shape()[0] >= count && count >= 4 && sc.real.shape()[0] >= 4)) {
    j["quality_skipped"] = "the protocol needs at least " + std::to_string(std::max<std::size_t>(4, count)) +
                           " windows of 25 frames on the row's side and 4 real ones (this row " +
                           std::to_string(w.shape()[0]) + ", real " + std::to_string(sc.real.shape()[0]) + ")";
    return;
  }
  eval::QualityTrainOptions qo;
  qo.seed = s.metric_seed;
  const eval::QualityAtCountResult q =
      eval::QualityClassifier<>::evaluate_at_count(sc.real, w, count, s.quality_repeats, qo);
  const eval::QualityResult all = eval::QualityClassifier<>::evaluate(sc.real, w, qo);
  j["quality"] = {{"protocol", eval::quality_at_count_protocol_name}, {"score", q.score},
                  {"score_min", q.score_min}, {"score_max", q.score_max},
                  {"heldout_accuracy", q.heldout_accuracy}, {"windows", q.count}, {"repeats", q.repeats}};
  j["quality"]["score_se"] = q.score_se;
  j["quality_all_windows"] = {{"protocol", eval::quality_protocol_name}, {"score", all.score},
                              {"heldout_accuracy", all.heldout_accuracy},
                              {"heldout_generated", all.heldout_generated}};
  if (s.quality_views) j["quality_views"] = quality_views(w, sc, s, qo);
}

/// One row of the report: its metrics, the motion energy of its windows, its note.
inline nlohmann::ordered_json row_report(const Row& r, const std::vector<ClipInput>& clips, const Scoring& sc,
                                         const Settings& s) {
  nlohmann::ordered_json j;
  j["method"] = r.name;
  add_sequence_metrics(j, r, clips, sc.beat_align);
  const Tensor<float> w = row_windows(r);
  j["windows"] = w.shape()[0];
  if (w.shape()[0] > 0) {
    const eval::MotionEnergy energy = eval::motion_energy(eval::select_points(w, eval::arm_hand_points()));
    j["motion_energy"] = {{"velocity", energy.velocity}, {"acceleration", energy.acceleration}};
  }
  add_window_metrics(j, w, sc);
  add_quality(j, w, sc, s);
  if (!r.note.empty()) j["note"] = r.note;
  return j;
}

inline model::SwitchSource switch_source() { return {.command = "eval", .option = "--switch-rate"}; }

/// The switch codes of clips without a TextGrid: the prosody rule, at --switch-rate when it is > 0.
inline model::SwitchSpec prosody_spec(const Settings& s) {
  return model::prosody_switch_spec(s.switch_rate, switch_source(), /*zero_is_median=*/true);
}

/// The split to evaluate, once the options are checked (before any work).
inline motion::Split checked_options(const Settings& s) {
  const std::string ext = std::filesystem::path(s.output).extension().string();
  if (ext != ".md" && ext != ".json") throw value_error("eval: -o must end in .md or .json, got '" + s.output + "'");
  model::check_sample_count(s.samples, "eval: --samples");
  if (s.quality_repeats == 0) throw value_error("eval: --quality-repeats must be positive");
  prosody_spec(s);  // refuses a --switch-rate outside [0, 1]
  const std::optional<motion::Split> split = motion::parse_split(s.split);
  if (!split) throw value_error("eval: unknown --split '" + s.split + "' (train, val or test)");
  return *split;
}

/// A trained model whose sequences make a row (the ablations of paper Table 5).
struct ExtraModel {
  std::string name, path, note, file;
  io::Checkpoint ckpt;
};

/// The models of the rows besides FreeMo's: the ablations and the deterministic regression baseline.
struct ExtraModels {
  std::vector<ExtraModel> ablations;
  std::optional<io::Checkpoint> regression;
};

inline ExtraModels load_extra_models(const Settings& s) {
  ExtraModels x;
  if (!s.no_rhythm.empty())
    x.ablations.push_back({"FreeMo without L_r (ablation)", s.no_rhythm, "the model of --ablation-no-rhythm",
                           "no_rhythm", {}});
  if (!s.no_reg.empty())
    x.ablations.push_back(
        {"FreeMo without L_reg (ablation)", s.no_reg, "the model of --ablation-no-reg", "no_reg", {}});
  for (ExtraModel& a : x.ablations) a.ckpt = io::load_checkpoint(a.path);
  if (!s.regression.empty()) {
    x.regression = io::load_checkpoint(s.regression);
    if (model::model_card<float>(*x.regression, s.regression).latent)
      throw value_error("eval: --regression '" + s.regression + "' was trained with its VAE; the deterministic "
                        "regression baseline is a model trained with `freemo train --no-vae`");
  }
  return x;
}

/// The points missing in every frame of a clip (confidence 0 throughout).
inline std::vector<std::size_t> missing_throughout(const motion::Clip<float>& c) {
  std::vector<std::size_t> missing;
  const std::size_t frames = c.frames.shape()[0], points = c.frames.shape()[1] / 2;
  for (std::size_t p = 0; p < points; ++p) {
    bool seen = false;
    for (std::size_t f = 0; f < frames && !seen; ++f) seen = c.confidence(f, 2 * p) > 0;
    if (!seen) missing.push_back(p);
  }
  return missing;
}

/// The clip's switch codes: the keyword rule when a .TextGrid lies next to the audio, else `prosody`.
inline void set_switch_codes(ClipInput& in, const audio::Audio& sound, const model::SwitchSpec& prosody) {
  const std::size_t n = model::chunks_for_duration(sound.duration());
  if (n == 0) throw value_error("eval: '" + in.audio.string() + "' holds no samples");
  std::filesystem::path tg = in.audio;
  tg.replace_extension(".TextGrid");
  std::optional<text::TextGrid> words;
  if (std::filesystem::exists(tg)) words = text::read_textgrid(tg);
  const model::SwitchSpec spec = words ? model::default_switch_spec(true) : prosody;
  in.codes = model::switch_codes(spec, {.chunks = n, .speech = &sound, .words = words ? &*words : nullptr},
                                 switch_source());
  in.switch_what = words ? spec.what + " (" + tg.filename().string() + ")" : spec.what;
}

/// One clip of the evaluated split: its ground truth, the points it lacks, its switch codes, its speech's beats.
inline ClipInput clip_input(std::string name, const std::filesystem::path& audio_path, const motion::Clip<float>& c,
                            const Tensor<double>& gt, const audio::MfccOptions& features,
                            const model::SwitchSpec& prosody) {
  ClipInput in;
  in.name = std::move(name);
  in.audio = audio_path;
  in.gt = gt;
  in.missing = missing_throughout(c);
  audio::ReadOptions ro;
  ro.sample_rate = features.sample_rate;
  set_switch_codes(in, audio::read_audio(audio_path, ro), prosody);
  in.beats = eval::audio_beats<float>(audio::read_audio(audio_path).samples);
  return in;
}

/// The evaluated split's clips and the training split's real windows (25 frames, every 5).
struct EvalData {
  std::vector<ClipInput> clips;
  Tensor<float> real;
};

/// The manifest's clips of `split` and of the training split: ground truth in localised units at the model's rate.
inline EvalData load_clips(const Settings& s, motion::Split split, const model::ModelCard<float>& card) {
  const motion::Manifest manifest = motion::load_manifest(s.manifest);
  const std::vector<motion::Split> splits = motion::assign_splits(manifest);
  motion::DatasetOptions dopt;
  dopt.fps = card.fps;
  dopt.features = card.feature_options();
  const audio::Mfcc<float> mfcc(dopt.features, audio::FftRigor::estimate);
  const model::SwitchSpec prosody = prosody_spec(s);
  EvalData d;
  std::vector<Tensor<float>> train_windows;
  for (std::size_t i = 0; i < manifest.clips.size(); ++i) {
    if (splits[i] != split && splits[i] != motion::Split::train) continue;
    const motion::ManifestEntry& e = manifest.clips[i];
    const motion::Clip<float> c = motion::load_clip<float>(e.audio, e.motion, dopt, mfcc, manifest.where(e));
    const Tensor<double> gt = xt::cast<double>(c.frames);
    if (splits[i] == motion::Split::train) {
      if (gt.shape()[0] >= 25) train_windows.push_back(windows(gt, 5));
      if (split != motion::Split::train) continue;
    }
    d.clips.push_back(clip_input(manifest.where(e), e.audio, c, gt, dopt.features, prosody));
  }
  if (d.clips.empty()) throw value_error("eval: '" + s.manifest + "' has no clip in the " + s.split + " split");
  if (train_windows.empty())
    throw value_error("eval: '" + s.manifest + "' has no training clip of 25 frames or more: the FGD autoencoder, the "
                      "quality classifier and the random-window baseline need the real training windows");
  d.real = join(train_windows);
  return d;
}

/// The progress bar over the run's jobs: each clip a model generates, the FGD autoencoder, each row's metrics.
struct Progress {
  ProgressBar bar;
  std::size_t done = 0;
  void tick(const std::string& what) { bar.update(++done, what); }
};

/// A model's sequences of every clip, after checking that the clips lack the points the model never saw.
inline std::vector<Tensor<double>> generate_row(const Settings& s, const io::Checkpoint& c, const std::string& path,
                                                const std::vector<ClipInput>& clips, bool zero_codes, Progress& p) {
  const model::ModelCard<float> k = model::model_card<float>(c, path);
  for (const ClipInput& clip : clips)
    for (std::size_t pt : k.absent_points)
      if (std::find(clip.missing.begin(), clip.missing.end(), pt) == clip.missing.end())
        throw value_error("eval: the model '" + path + "' never saw the point " + motion::freemo54().joints[pt] +
                          " in training, but the ground truth of " + clip.name + " holds it; evaluate the model "
                          "on data that lacks the same points");
  auto m = with_preset(k.preset, [&]<class Net>() { return generate_clips<Net>(c, path, clips, zero_codes, s); });
  p.done += clips.size() - 1;
  p.tick("generated with " + std::filesystem::path(path).filename().string());
  return m;
}

/// The rows of the trained models: FreeMo, the regression baseline, FreeMo with every code 0, the ablations.
inline std::vector<Row> model_rows(const Settings& s, const io::Checkpoint& ckpt, const ExtraModels& x,
                                   const std::vector<ClipInput>& clips, Progress& p) {
  const auto gen = [&](const io::Checkpoint& c, const std::string& path, bool zero) {
    return generate_row(s, c, path, clips, zero, p);
  };
  std::vector<Row> rows;
  rows.push_back({"FreeMo", "the model: " + s.model, "freemo", gen(ckpt, s.model, false)});
  if (x.regression)
    rows.push_back({"Deterministic regression (FreeMo without its VAE)",
                    "the model of --regression, trained with `freemo train --no-vae` (z = 0 at every chunk, no "
                    "L_vae): " + s.regression,
                    "regression", gen(*x.regression, s.regression, false)});
  rows.push_back({"FreeMo, all codes 0 (z = 0)",
                  "the model generated with every switch code 0: z = 0 everywhere, G_r added at every chunk",
                  "all_codes_0", gen(ckpt, s.model, true)});
  for (const ExtraModel& a : x.ablations)
    rows.push_back({a.name, a.note + ": " + a.path, a.file, gen(a.ckpt, a.path, false)});
  return rows;
}

/// The rows without a model: the velocity baselines, a random real window, the ground truth.
inline void add_baseline_rows(std::vector<Row>& rows, const EvalData& d, const Settings& s) {
  Row lsv{"Last-step Velocity", "one sequence per clip", "last_step_velocity", {}};
  Row mv{"Mean Velocity", "one sequence per clip (signed mean velocity)", "mean_velocity", {}};
  Row rr{"Random real window (training split)", "", "random_real_window", {}};
  Row gt{"Ground truth (reference)", "the clips themselves", "ground_truth", {}};
  const Tensor<double> real = xt::cast<double>(d.real);
  Rng rng(s.metric_seed);
  for (const ClipInput& c : d.clips) {
    lsv.motion.push_back(eval::as_samples("eval", "baseline", eval::last_step_velocity(c.gt, 25)));
    mv.motion.push_back(eval::as_samples("eval", "baseline", eval::mean_velocity(c.gt, 25)));
    rr.motion.push_back(eval::random_real_window(real, c.gt.shape()[0], s.samples, rng));
    gt.motion.push_back(eval::as_samples("eval", "ground truth", c.gt));
  }
  rr.note = std::to_string(s.samples) + " sequences per clip from the training split's real windows (Rng(" +
            std::to_string(s.metric_seed) + "))";
  for (Row* r : {&lsv, &mv, &rr, &gt}) rows.push_back(std::move(*r));
}

/// What the rows are scored against: trains FGD's autoencoder on the real windows (the fixed protocol) and saves
/// it with --save-fgd-encoder.
inline Scoring scoring(const Settings& s, const EvalData& d, double fps, Progress& p) {
  eval::FgdTrainOptions fo;
  fo.seed = s.metric_seed;
  Scoring sc{.real = d.real, .ae = eval::FgdAutoencoder<>::train(d.real, fo), .gt_windows = {},
             .quality_count = 0, .real_mean_pose = {}, .real_motion = {},
             .beat_align = {.sigma = 0.1, .fps = fps, .order = 3}};
  if (!s.save_fgd_encoder.empty()) sc.ae.save(s.save_fgd_encoder);  // atomic, like every checkpoint
  p.tick("FGD autoencoder");
  std::vector<Tensor<float>> gt_parts;
  for (const ClipInput& c : d.clips)
    if (c.gt.shape()[0] >= 25) {
      gt_parts.push_back(windows(c.gt, 5));
      sc.quality_count += windows(c.gt, 25).shape()[0];
    }
  sc.gt_windows = join(gt_parts);
  if (s.quality_views) {
    sc.real_mean_pose = eval::mean_pose_windows(d.real);
    sc.real_motion = eval::motion_windows(d.real);
  }
  return sc;
}

/// The report's fields before its rows: the run, the real windows, the FGD autoencoder, the clips.
inline nlohmann::ordered_json report_header(const Settings& s, const EvalData& d, const Scoring& sc) {
  nlohmann::ordered_json report;
  report["model"] = s.model;
  report["manifest"] = s.manifest;
  report["split"] = s.split;
  report["samples"] = s.samples;
  report["seed"] = s.seed;
  report["metric_seed"] = s.metric_seed;
  report["seams_smoothed"] = s.smooth_seams;
  report["real_train_windows"] = d.real.shape()[0];
  const eval::MotionEnergy e = eval::motion_energy(eval::select_points(d.real, eval::arm_hand_points()));
  report["real_train_motion_energy"] = {{"velocity", e.velocity}, {"acceleration", e.acceleration}};
  report["quality_views"] = s.quality_views;
  if (!s.save_samples.empty()) report["samples_saved"] = s.save_samples;
  report["fgd_encoder"] = {{"protocol", eval::fgd_protocol_name}, {"final_loss", sc.ae.final_loss()}};
  if (!s.save_fgd_encoder.empty()) report["fgd_encoder"]["saved"] = s.save_fgd_encoder;
  report["clips"] = nlohmann::ordered_json::array();
  for (const ClipInput& c : d.clips)
    report["clips"].push_back({{"name", c.name}, {"frames", c.gt.shape()[0]}, {"switch", c.switch_what},
                               {"codes", model::codes_string(c.codes)}, {"audio_beats", c.beats.size()}});
  return report;
}

inline nlohmann::ordered_json report_notes(const Settings& s, std::size_t quality_count) {
  return {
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
}

/// Writes the report (.json or .md, atomically) and prints the summary line.
inline void write_report(const Settings& s, const nlohmann::ordered_json& report, std::size_t clips,
                         std::size_t rows) {
  const bool json = std::filesystem::path(s.output).extension() == ".json";
  io::write_file_atomically(s.output, json ? report.dump(2) + "\n" : markdown(report));
  const auto lvd_of = [&](const std::string& method) {
    for (const auto& r : report["rows"])
      if (r["method"] == method) return fmt(r["lvd"]);
    return std::string("–");
  };
  std::cout << "wrote " << s.output << ": " << clips << " clips, " << rows << " rows; FreeMo LVD "
            << lvd_of("FreeMo") << ", Mean Velocity LVD " << lvd_of("Mean Velocity") << "\n";
}

inline int run(const Settings& s) {
  const motion::Split split = checked_options(s);
  if (!s.save_samples.empty()) make_samples_folder(s.save_samples);  // before the long part
  const io::Checkpoint ckpt = io::load_checkpoint(s.model);
  const model::ModelCard<float> card = model::model_card<float>(ckpt, s.model);
  const ExtraModels extra = load_extra_models(s);
  const EvalData data = load_clips(s, split, card);

  const std::size_t models = 2 + extra.ablations.size() + (extra.regression ? 1 : 0);
  const std::size_t jobs = data.clips.size() * models + 5 + models;
  Progress progress{ProgressBar("eval", jobs, "jobs/s", !s.no_progress)};
  std::vector<Row> rows = model_rows(s, ckpt, extra, data.clips, progress);
  add_baseline_rows(rows, data, s);
  if (!s.save_samples.empty()) save_samples(s.save_samples, data.real, rows);

  const Scoring sc = scoring(s, data, card.fps, progress);
  nlohmann::ordered_json report = report_header(s, data, sc);
  report["rows"] = nlohmann::ordered_json::array();
  for (const Row& r : rows) {
    report["rows"].push_back(row_report(r, data.clips, sc, s));
    progress.tick(r.name);
  }
  progress.bar.close();
  report["notes"] = report_notes(s, sc.quality_count);
  write_report(s, report, data.clips.size(), rows.size());
  return 0;
}

}  // namespace eval_cli

inline Command add_eval(CLI::App& app) {
  auto s = std::make_shared<eval_cli::Settings>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Evaluate a trained model on a manifest's split against its ground truth and the baselines (" +
                  eval::metric_titles([](const eval::Metric& m) { return m.benchmark; }) + ")");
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
