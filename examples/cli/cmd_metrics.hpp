// `freemo metrics --pred P.npy --gt G.npy [--audio A.wav] [--fps 25] [...]`: every evaluation metric that applies to
// a generated motion, printed as one JSON object on standard output (docs/evaluation.md).
//
//   P.npy  generated motion, (samples, frames, 108) or (frames, 108); G.npy the ground truth, (frames, 108); the
//          same units (a spread that differs by more than 10x in either direction is refused as a units mismatch
//          unless --no-unit-check).
//   always          lvd (frames [25, L-10), needs >= 37 frames), l1div, and, when frames agree, pck and l1 (on the
//                   common length L = min otherwise, as LVD's official rule, with a note)
//   samples >= 2    diversity
//   --audio         beat_align (onsets of the speech against speed minima of shoulders, elbows and wrists)
//   --baselines     the same syncing metrics of the Last-step Velocity and Mean Velocity baselines and of a random
//                   real window (with --real)
//   --fgd-encoder AE.freemo | --real R.npy   fgd (R trains the autoencoder by its fixed protocol first;
//                   --train-fgd-encoder OUT.freemo saves it and needs no --pred)
//   --classifier C.freemo | --real R.npy     quality (R: the fixed split-train-score protocol; --save-classifier)
// Metrics run on the 49 arm-and-hand points (--points arms_hands, the official LVD's) or on all 54 (--points all);
// FGD and quality always see all 108 dims in 25-frame windows (their protocols). A point that is NaN in every frame
// of --pred or --gt (missing throughout: `freemo generate` writes so the points its model never saw) is left out of
// every metric (set to 0 on both sides) and listed under "missing_points"; any other NaN is refused. The metrics,
// their order and what each needs are the kit's registry (eval/registry.hpp); those of the speech are also given of
// the ground truth, for reference (beat_align_gt). Metrics that do not apply are listed under "skipped" with the
// reason. Bad input is an exception: one line "freemo: <reason>", exit status 1.
#pragma once

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>
#include <xtensor/xview.hpp>

#include "cli/command.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/core/error.hpp"
#include "freemo/eval/baselines.hpp"
#include "freemo/eval/beat_align.hpp"
#include "freemo/eval/diversity.hpp"
#include "freemo/eval/fgd.hpp"
#include "freemo/eval/lvd.hpp"
#include "freemo/eval/motion_input.hpp"
#include "freemo/eval/pck.hpp"
#include "freemo/eval/quality.hpp"
#include "freemo/eval/registry.hpp"
#include "freemo/io/npy.hpp"
#include "freemo/motion/skeleton.hpp"

namespace freemo::cli {

namespace metrics_detail {

/// A motion file as the metrics take it, (samples, frames, 108) or (frames, 108); its values are checked by
/// clear_missing.
inline Tensor<double> load_motion(const std::string& path, const char* what) {
  Tensor<double> x = io::load_npy<double>(path);
  // `freemo convert` writes (frames, 54, 2) and (motions, frames, 54, 2): the same values, points unflattened.
  const auto& sh = x.shape();
  if (x.dimension() == 3 && sh[1] == 54 && sh[2] == 2) x.reshape({sh[0], std::size_t{108}});
  else if (x.dimension() == 4 && sh[2] == 54 && sh[3] == 2) x.reshape({sh[0], sh[1], std::size_t{108}});
  if (x.dimension() < 2 || x.dimension() > 3 || x.shape().back() != 108)
    throw shape_error("metrics: " + std::string(what) + " '" + path + "' has shape " + shape_string(x.shape()) +
                      ", expected (samples, frames, 108) or (frames, 108): FreeMo's 54 points, x and y interleaved");
  if (x.size() == 0)
    throw value_error("metrics: " + std::string(what) + " '" + path + "' holds no frames (shape " +
                      shape_string(x.shape()) + ")");
  return x;
}

/// A loaded motion file and how messages name it.
struct MotionInput {
  Tensor<double>* values;
  std::string name;  ///< e.g. "prediction 'P.npy'"
};

/// The points missing throughout any of `inputs` (NaN in every frame: what `freemo generate` writes for the points
/// its model never saw), cleared to 0 in all of them so that such a point adds nothing to any metric; then every
/// value left must be finite (value_error naming the file otherwise). Returns the cleared points' names.
inline std::vector<std::string> clear_missing(std::initializer_list<MotionInput> inputs) {
  std::vector<std::size_t> missing;
  for (const MotionInput& x : inputs)
    if (eval::missing_points(*x.values).size() == motion::freemo54().size())
      throw value_error("metrics: every point of the " + x.name + " is missing (NaN in every frame): nothing to "
                        "measure");
  for (const MotionInput& x : inputs)
    for (std::size_t p : eval::missing_points(*x.values))
      if (std::find(missing.begin(), missing.end(), p) == missing.end()) missing.push_back(p);
  std::sort(missing.begin(), missing.end());
  for (const MotionInput& x : inputs) {
    eval::clear_points(*x.values, missing);
    eval::require_finite("metrics", x.name, *x.values);
  }
  std::vector<std::string> names;
  for (std::size_t p : missing) names.push_back(motion::freemo54().joints[p]);
  return names;
}

inline double spread(const Tensor<double>& x) {
  double m = 0, s = 0;
  for (double v : x) m += v;
  m /= double(x.size());
  for (double v : x) s += (v - m) * (v - m);
  return std::sqrt(s / double(x.size()));
}

/// Refuses inputs `a` and `b` (named as "prediction 'P.npy'") whose spreads differ by more than 10x.
inline void check_units(const Tensor<double>& a, const std::string& an, const Tensor<double>& b,
                        const std::string& bn) {
  const double sa = spread(a), sb = spread(b);
  if (sa == 0 || sb == 0)
    throw value_error("metrics: the " + (sa == 0 ? an : bn) + " holds the same value everywhere (spread 0), so its "
                      "units cannot be compared with the " + (sa == 0 ? bn : an) + "'s; pass --no-unit-check to "
                      "evaluate it anyway");
  const double r = sa / sb;
  if (!(r >= 0.1 && r <= 10))
    throw value_error("metrics: the " + an + " spreads over " + std::to_string(sa) + ", the " + bn +
                      " over " + std::to_string(sb) + " (ratio " + std::to_string(r) +
                      "): they look like different units (normalised against localised?); give both in the same "
                      "units, or pass --no-unit-check");
}

inline Tensor<float> windows_of(const Tensor<double>& x) {
  Tensor<float> f = xt::cast<float>(x);
  return eval::cut_windows(f, 25, 25);
}

/// Why a metric did not apply, in terms of this command's options.
inline std::string needs_message(eval::MetricNeed unmet) {
  using enum eval::MetricNeed;
  if (has_need(unmet, ground_truth)) return "needs --gt G.npy";
  if (has_need(unmet, two_samples)) return "needs at least 2 samples";
  if (has_need(unmet, speech)) return "needs --audio";
  if (has_need(unmet, fgd_encoder)) return "needs --fgd-encoder AE.freemo or --real R.npy";
  return "needs --classifier C.freemo or --real R.npy";
}

struct Settings {
  std::string pred, gt, audio, real, fgd_encoder, train_fgd_encoder, classifier, save_classifier, points = "arms_hands",
              fgd_against = "gt";
  double fps = 25, sigma = 0.1, pck_alpha = 0.2;
  std::size_t lvd_begin = 25, lvd_end_trim = 10, beat_order = 3, seed = 1;
  bool signed_velocity = false, baselines = false, no_unit_check = false;
};

/// The JSON object printed, and the metrics that did not apply with the reason (printed under "skipped").
struct Report {
  nlohmann::ordered_json out;
  nlohmann::ordered_json skipped = nlohmann::ordered_json::object();
};

inline void check_options(const Settings& s) {
  if (!(s.fps > 0 && std::isfinite(s.fps))) throw value_error("metrics: --fps must be > 0");
  if (s.points != "arms_hands" && s.points != "all")
    throw value_error("metrics: unknown --points '" + s.points + "' (choose arms_hands or all)");
  if (s.fgd_against != "gt" && s.fgd_against != "real")
    throw value_error("metrics: unknown --fgd-against '" + s.fgd_against + "' (choose gt or real)");
}

/// --real, its points missing throughout cleared; nullopt without it.
inline std::optional<Tensor<double>> load_real(const Settings& s) {
  if (s.real.empty()) return std::nullopt;
  Tensor<double> real = load_motion(s.real, "real motion");
  clear_missing({{&real, "real motion '" + s.real + "'"}});
  return real;
}

/// The FGD autoencoder trained on the windows of --real by its fixed protocol, recorded in the report (and saved
/// with --train-fgd-encoder).
inline eval::FgdAutoencoder<> train_fgd_encoder(const Settings& s, const Tensor<double>& real, Report& r) {
  const Tensor<float> rw = windows_of(real);
  eval::FgdTrainOptions o;
  o.seed = s.seed;
  eval::FgdAutoencoder<> ae = eval::FgdAutoencoder<>::train(rw, o);
  r.out["fgd_encoder"] = {{"protocol", eval::fgd_protocol_name}, {"windows", rw.shape()[0]},
                          {"seed", s.seed}, {"steps", o.steps}, {"final_loss", ae.final_loss()}};
  if (!s.train_fgd_encoder.empty()) {
    ae.save(s.train_fgd_encoder);
    r.out["fgd_encoder"]["saved"] = s.train_fgd_encoder;
  }
  return ae;
}

/// --pred as (samples, frames, 108) and --gt as (frames, 108), checked; the points missing throughout either are
/// cleared in both (and --real) and listed in the report, as are the shapes.
struct Motions {
  Tensor<double> pred, gt;
};

inline Motions load_motions(const Settings& s, const std::optional<Tensor<double>>& real, Report& r) {
  Tensor<double> gt = load_motion(s.gt, "ground truth");
  if (gt.dimension() != 2)
    throw shape_error("metrics: the ground truth '" + s.gt + "' has shape " + shape_string(gt.shape()) +
                      ", expected (frames, 108)");
  Tensor<double> pred_file = load_motion(s.pred, "prediction");
  // A point missing throughout either side (NaN) is left out of every metric.
  const std::vector<std::string> missing =
      clear_missing({{&gt, "ground truth '" + s.gt + "'"}, {&pred_file, "prediction '" + s.pred + "'"}});
  if (!missing.empty()) r.out["missing_points"] = missing;
  Motions m{eval::as_samples("metrics", "prediction", pred_file), std::move(gt)};
  if (!s.no_unit_check) {
    check_units(m.pred, "prediction '" + s.pred + "'", m.gt, "ground truth '" + s.gt + "'");
    if (real) check_units(*real, "real motion '" + s.real + "'", m.gt, "ground truth '" + s.gt + "'");
  }
  r.out["samples"] = m.pred.shape()[0];
  r.out["frames"] = m.pred.shape()[1];
  r.out["gt_frames"] = m.gt.shape()[0];
  r.out["fps"] = s.fps;
  r.out["points"] = s.points;
  return m;
}

/// The inputs of the registry's metrics as the options set them (no speech and no networks yet).
inline eval::MetricInputs metric_inputs(const Settings& s, const Motions& m) {
  eval::MetricInputs in;
  in.generated = &m.pred;
  in.ground_truth = &m.gt;
  in.points = s.points == "all" ? eval::all_points(54) : eval::arm_hand_points();
  in.lvd = {.begin = s.lvd_begin, .end_trim = s.lvd_end_trim, .signed_velocity = s.signed_velocity};
  in.pck = {.alpha = s.pck_alpha};
  in.beat_align = {.sigma = s.sigma, .fps = s.fps, .order = s.beat_order};
  return in;
}

/// The registry's metrics of the sequences that need no speech: computed, or skipped with the reason.
inline void add_motion_metrics(const eval::MetricInputs& in, Report& r) {
  for (const eval::Metric& m : eval::metric_registry()) {
    if (m.scope != eval::MetricScope::sequences || has_need(m.needs, eval::MetricNeed::speech)) continue;
    const eval::MetricNeed unmet = eval::unmet_needs(m.needs, in);
    if (unmet == eval::MetricNeed::none)
      r.out[std::string(m.name)] = m.evaluate(in);  // LVD throws a clear error when too short
    else
      r.skipped[std::string(m.name)] = needs_message(unmet);
  }
  const std::size_t pf = in.generated->shape()[1], gf = in.ground_truth->shape()[0];
  if (pf != gf)
    r.out["notes"].push_back("prediction and ground truth differ in length (" + std::to_string(pf) + ", " +
                             std::to_string(gf) + "): lvd, pck and l1 use the first " +
                             std::to_string(std::min(pf, gf)) + " frames");
}

/// With --audio: the speech's beats, and the registry's metrics that need them, of the prediction and (as
/// <name>_gt, for reference) of the ground truth; without it they are skipped. Returns the beats.
inline std::vector<double> add_speech_metrics(const Settings& s, const eval::MetricInputs& in, Report& r) {
  std::vector<double> beats;
  if (!s.audio.empty()) {
    beats = eval::audio_beats<float>(audio::read_audio(s.audio).samples);
    r.out["audio_beats"] = beats.size();
  }
  eval::MetricInputs with = in;
  with.speech_beats = s.audio.empty() ? nullptr : &beats;
  eval::MetricInputs of_gt = with;
  of_gt.generated = in.ground_truth;
  for (const eval::Metric& m : eval::metric_registry()) {
    if (m.scope != eval::MetricScope::sequences || !has_need(m.needs, eval::MetricNeed::speech)) continue;
    const std::string name(m.name);
    const eval::MetricNeed unmet = eval::unmet_needs(m.needs, with);
    if (unmet != eval::MetricNeed::none) {
      r.skipped[name] = needs_message(unmet);
      continue;
    }
    r.out[name] = m.evaluate(with);
    r.out[name + "_gt"] = m.evaluate(of_gt);
  }
  return beats;
}

/// FGD: with --fgd-encoder, or with an autoencoder trained on --real; against the windows of --gt or of --real.
inline void add_fgd(const Settings& s, std::optional<eval::FgdAutoencoder<>>& ae,
                    const std::optional<Tensor<double>>& real, const Tensor<float>& pw, const Tensor<float>& gw,
                    Report& r) {
  if (!ae && real) ae = train_fgd_encoder(s, *real, r);
  if (!ae) {
    r.skipped["fgd"] = needs_message(eval::MetricNeed::fgd_encoder);
    return;
  }
  if (s.fgd_against == "real" && !real)
    throw value_error("metrics: --fgd-against real needs the real motion: give --real R.npy");
  const Tensor<float> rw = s.fgd_against == "real" ? windows_of(*real) : gw;
  if (pw.shape()[0] < 2 || rw.shape()[0] < 2) {
    r.skipped["fgd"] = "needs at least 2 windows of 25 frames on each side (prediction " +
                       std::to_string(pw.shape()[0]) + ", " + s.fgd_against + " " + std::to_string(rw.shape()[0]) +
                       ")";
    return;
  }
  eval::MetricInputs in;
  in.generated_windows = &pw;
  in.real_windows = &rw;
  in.fgd_encoder = &*ae;
  r.out["fgd"] = eval::find_metric("fgd").evaluate(in);
}

/// The quality protocol on --real (freemo-quality-v1: split, train, score the held-out windows).
inline void add_quality_protocol(const Settings& s, const Tensor<double>& real, const Tensor<float>& pw, Report& r) {
  const Tensor<float> rw = windows_of(real);
  if (pw.shape()[0] < 4 || rw.shape()[0] < 4) {
    r.skipped["quality"] = "the protocol needs at least 4 windows of 25 frames of prediction and of real "
                           "motion (prediction " + std::to_string(pw.shape()[0]) + ", real " +
                           std::to_string(rw.shape()[0]) + ")";
    return;
  }
  eval::QualityTrainOptions qo;
  qo.seed = s.seed;
  eval::QualityClassifier<> trained;
  const auto q = eval::QualityClassifier<>::evaluate(rw, pw, qo, &trained);
  r.out["quality"] = {{"score", q.score},
                      {"heldout_accuracy", q.heldout_accuracy},
                      {"protocol", eval::quality_protocol_name},
                      {"train_real", q.train_real},
                      {"train_generated", q.train_generated},
                      {"heldout_real", q.heldout_real},
                      {"heldout_generated", q.heldout_generated}};
  if (!s.save_classifier.empty()) {
    trained.save(s.save_classifier);
    r.out["quality"]["saved"] = s.save_classifier;
  }
}

/// Quality: the score of --classifier, or the protocol on --real.
inline void add_quality(const Settings& s, const std::optional<Tensor<double>>& real, const Tensor<float>& pw,
                        Report& r) {
  if (s.classifier.empty()) {
    if (real)
      add_quality_protocol(s, *real, pw, r);
    else
      r.skipped["quality"] = needs_message(eval::MetricNeed::classifier);
    return;
  }
  const auto c = eval::QualityClassifier<>::load(s.classifier);
  if (pw.shape()[0] == 0) {
    r.skipped["quality"] = "needs at least one 25-frame window of prediction";
    return;
  }
  eval::MetricInputs in;
  in.generated_windows = &pw;
  in.classifier = &c;
  r.out["quality"] = {{"score", eval::find_metric("quality").evaluate(in)}, {"windows", pw.shape()[0]},
                      {"classifier", s.classifier}};
}

/// --baselines: the registry's syncing metrics of the Last-step and Mean Velocity baselines and, with --real, of a
/// random real window.
inline void add_baselines(const Settings& s, const eval::MetricInputs& in, const std::vector<double>& beats,
                          const std::optional<Tensor<double>>& real, Report& r) {
  const auto syncing = [&](const Tensor<double>& baseline) {
    eval::MetricInputs b = in;
    b.generated = &baseline;
    b.speech_beats = beats.empty() ? nullptr : &beats;  // a speech without onsets gives the baselines no BeatAlign
    nlohmann::ordered_json j;
    for (const eval::Metric& m : eval::metric_registry())
      if (m.scope == eval::MetricScope::sequences && m.syncing &&
          eval::unmet_needs(m.needs, b) == eval::MetricNeed::none)
        j[std::string(m.name)] = m.evaluate(b);
    return j;
  };
  const Tensor<double>& gt = *in.ground_truth;
  r.out["baselines"]["last_step_velocity"] = syncing(eval::last_step_velocity(gt, s.lvd_begin));
  r.out["baselines"]["mean_velocity"] = syncing(eval::mean_velocity(gt, s.lvd_begin));
  if (real) {
    Rng rng(s.seed);
    const Tensor<double> rw = xt::cast<double>(windows_of(*real));
    r.out["baselines"]["random_real_window"] =
        syncing(eval::random_real_window(rw, gt.shape()[0], in.generated->shape()[0], rng));
  } else {
    r.skipped["baselines.random_real_window"] = "needs --real R.npy";
  }
}

inline void print(Report& r) {
  if (!r.skipped.empty()) r.out["skipped"] = r.skipped;
  std::cout << r.out.dump(2) << "\n";
}

inline int run(const Settings& s) {
  check_options(s);
  Report r;
  const std::optional<Tensor<double>> real = load_real(s);
  if (!s.train_fgd_encoder.empty() && !real)
    throw value_error("metrics: --train-fgd-encoder needs the real motion to train on: give --real R.npy");
  std::optional<eval::FgdAutoencoder<>> fgd_ae;
  if (!s.fgd_encoder.empty()) fgd_ae = eval::FgdAutoencoder<>::load(s.fgd_encoder);
  if (!s.train_fgd_encoder.empty()) {
    if (fgd_ae) throw value_error("metrics: give --fgd-encoder or --train-fgd-encoder, not both");
    fgd_ae = train_fgd_encoder(s, *real, r);
    if (s.pred.empty() && s.gt.empty()) {
      print(r);
      return 0;
    }
  }
  if (s.pred.empty() || s.gt.empty())
    throw value_error("metrics: give --pred P.npy and --gt G.npy (or only --real R.npy --train-fgd-encoder "
                      "OUT.freemo to train the FGD autoencoder)");
  const Motions m = load_motions(s, real, r);
  const eval::MetricInputs in = metric_inputs(s, m);
  add_motion_metrics(in, r);
  const std::vector<double> beats = add_speech_metrics(s, in, r);
  const Tensor<float> pw = windows_of(m.pred), gw = windows_of(m.gt);
  add_fgd(s, fgd_ae, real, pw, gw, r);
  add_quality(s, real, pw, r);
  if (s.baselines) add_baselines(s, in, beats, real, r);
  print(r);
  return 0;
}

}  // namespace metrics_detail

inline Command add_metrics(CLI::App& app) {
  auto s = std::make_shared<metrics_detail::Settings>();
  CLI::App* cmd = app.add_subcommand(
      "metrics", "Evaluate generated motion: " + eval::metric_titles([](const eval::Metric&) { return true; }) +
                     "; one JSON object");
  cmd->add_option("--pred", s->pred, "Generated motion .npy: (samples, frames, 108) or (frames, 108)");
  cmd->add_option("--gt", s->gt, "Ground-truth motion .npy: (frames, 108), the same units as --pred");
  cmd->add_option("--audio", s->audio, "The speech (any audio file): adds beat_align");
  cmd->add_option("--fps", s->fps, "Motion frames per second");
  cmd->add_option("--points", s->points, "arms_hands (the official LVD's 49 points) or all (54)");
  cmd->add_option("--lvd-begin", s->lvd_begin, "First frame LVD keeps")->check(whole_number());
  cmd->add_option("--lvd-end-trim", s->lvd_end_trim, "Frames LVD drops at the end")->check(whole_number());
  cmd->add_flag("--signed-velocity", s->signed_velocity, "LVD on signed instead of absolute per-axis velocities");
  cmd->add_option("--pck-alpha", s->pck_alpha, "PCK radius as a fraction of the GT box's larger side");
  cmd->add_option("--sigma", s->sigma, "BeatAlign sigma in seconds");
  cmd->add_option("--beat-order", s->beat_order, "A motion beat is a speed minimum over +-order frames")
      ->check(whole_number(1));
  cmd->add_option("--real", s->real,
                  "Real training motion .npy ((windows, frames, 108) or (frames, 108)), cut into 25-frame windows: "
                  "trains the FGD autoencoder and the quality classifier by their fixed protocols");
  cmd->add_option("--fgd-encoder", s->fgd_encoder, "A trained FGD autoencoder checkpoint (adds fgd)");
  cmd->add_option("--train-fgd-encoder", s->train_fgd_encoder,
                  "Train the FGD autoencoder on --real by its fixed protocol and save its checkpoint here");
  cmd->add_option("--fgd-against", s->fgd_against, "The real side of FGD: gt (windows of --gt, default) or real");
  cmd->add_option("--classifier", s->classifier, "A trained quality classifier checkpoint (adds quality)");
  cmd->add_option("--save-classifier", s->save_classifier, "Save the classifier the quality protocol trains here");
  cmd->add_option("--metric-seed", s->seed, "Seed of the FGD and quality protocols and the random-window baseline, "
                                            "as freemo eval --metric-seed (keep 1 for comparable numbers)")
      ->check(whole_number());
  // --seed is the generation seed everywhere (generate, eval; train's weights and data order): metrics generates
  // nothing. A hidden --seed says where the protocols' seed went instead of "not expected".
  cmd->add_option_function<std::string>("--seed", [](const std::string&) {
       throw CLI::ValidationError("--seed", "metrics generates nothing; the protocols' seed is --metric-seed");
     })->group("");
  cmd->add_flag("--baselines", s->baselines, "Also evaluate the model-free baselines");
  cmd->add_flag("--no-unit-check", s->no_unit_check, "Do not refuse inputs whose spreads differ by more than 10x");
  return {cmd, [s] { return metrics_detail::run(*s); }};
}

}  // namespace freemo::cli
