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
// every metric (set to 0 on both sides) and listed under "missing_points"; any other NaN is refused. Metrics that do
// not apply are listed under "skipped" with the reason. Bad input is an exception: one line "freemo: <reason>", exit
// status 1.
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

inline void check_units(const Tensor<double>& a, const char* an, const Tensor<double>& b, const char* bn) {
  const double sa = spread(a), sb = spread(b);
  const double r = sa / sb;
  if (!(r >= 0.1 && r <= 10))
    throw value_error(std::string("metrics: the ") + an + " spreads over " + std::to_string(sa) + ", the " + bn +
                      " over " + std::to_string(sb) + " (ratio " + std::to_string(r) +
                      "): they look like different units (normalised against localised?); give both in the same "
                      "units, or pass --no-unit-check");
}

inline Tensor<float> windows_of(const Tensor<double>& x) {
  Tensor<float> f = xt::cast<float>(x);
  return eval::cut_windows(f, 25, 25);
}

inline Tensor<double> first_frames(const Tensor<double>& x, std::size_t frames) {  // of (samples, frames, dims)
  const std::size_t n = x.shape()[0], f = x.shape()[1], d = x.shape()[2];
  Tensor<double> y = Tensor<double>::from_shape({n, frames, d});
  for (std::size_t i = 0; i < n; ++i) std::copy_n(x.data() + i * f * d, frames * d, y.data() + i * frames * d);
  return y;
}

}  // namespace metrics_detail

inline Command add_metrics(CLI::App& app) {
  struct Settings {
    std::string pred, gt, audio, real, fgd_encoder, train_fgd_encoder, classifier, save_classifier, points = "arms_hands",
                fgd_against = "gt";
    double fps = 25, sigma = 0.1, pck_alpha = 0.2;
    std::size_t lvd_begin = 25, lvd_end_trim = 10, beat_order = 3, seed = 1;
    bool signed_velocity = false, baselines = false, no_unit_check = false;
  };
  auto s = std::make_shared<Settings>();
  CLI::App* cmd = app.add_subcommand("metrics", "Evaluate generated motion: LVD, diversity, L1div, PCK, L1, BeatAlign, "
                                                "FGD, quality; one JSON object");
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
  return {cmd, [s] {
            using namespace metrics_detail;
            nlohmann::ordered_json out, skipped = nlohmann::ordered_json::object();
            if (!(s->fps > 0 && std::isfinite(s->fps))) throw value_error("metrics: --fps must be > 0");
            if (s->points != "arms_hands" && s->points != "all")
              throw value_error("metrics: unknown --points '" + s->points + "' (choose arms_hands or all)");
            if (s->fgd_against != "gt" && s->fgd_against != "real")
              throw value_error("metrics: unknown --fgd-against '" + s->fgd_against + "' (choose gt or real)");
            std::optional<Tensor<double>> real;
            if (!s->real.empty()) {
              real = load_motion(s->real, "real motion");
              clear_missing({{&*real, "real motion '" + s->real + "'"}});
            }
            if (!s->train_fgd_encoder.empty() && !real)
              throw value_error("metrics: --train-fgd-encoder needs the real motion to train on: give --real R.npy");

            std::optional<eval::FgdAutoencoder<>> fgd_ae;
            if (!s->fgd_encoder.empty()) fgd_ae = eval::FgdAutoencoder<>::load(s->fgd_encoder);
            auto train_fgd = [&] {
              const Tensor<float> rw = windows_of(*real);
              eval::FgdTrainOptions o;
              o.seed = s->seed;
              fgd_ae = eval::FgdAutoencoder<>::train(rw, o);
              out["fgd_encoder"] = {{"protocol", eval::fgd_protocol_name}, {"windows", rw.shape()[0]},
                                    {"seed", s->seed}, {"steps", o.steps}, {"final_loss", fgd_ae->final_loss()}};
              if (!s->train_fgd_encoder.empty()) {
                fgd_ae->save(s->train_fgd_encoder);
                out["fgd_encoder"]["saved"] = s->train_fgd_encoder;
              }
            };
            if (!s->train_fgd_encoder.empty()) {
              if (fgd_ae) throw value_error("metrics: give --fgd-encoder or --train-fgd-encoder, not both");
              train_fgd();
              if (s->pred.empty() && s->gt.empty()) {
                std::cout << out.dump(2) << "\n";
                return 0;
              }
            }
            if (s->pred.empty() || s->gt.empty())
              throw value_error("metrics: give --pred P.npy and --gt G.npy (or only --real R.npy --train-fgd-encoder "
                                "OUT.freemo to train the FGD autoencoder)");
            Tensor<double> gt = load_motion(s->gt, "ground truth");
            if (gt.dimension() != 2)
              throw shape_error("metrics: the ground truth '" + s->gt + "' has shape " + shape_string(gt.shape()) +
                                ", expected (frames, 108)");
            Tensor<double> pred_file = load_motion(s->pred, "prediction");
            // A point missing throughout either side (NaN) is left out of every metric.
            const std::vector<std::string> missing = clear_missing(
                {{&gt, "ground truth '" + s->gt + "'"}, {&pred_file, "prediction '" + s->pred + "'"}});
            if (!missing.empty()) out["missing_points"] = missing;
            const Tensor<double> pred = eval::as_samples("metrics", "prediction", pred_file);
            if (!s->no_unit_check) {
              check_units(pred, "prediction", gt, "ground truth");
              if (real) check_units(*real, "real motion", gt, "ground truth");
            }
            const std::size_t n = pred.shape()[0], pf = pred.shape()[1], gf = gt.shape()[0];
            const std::size_t len = std::min(pf, gf);
            out["samples"] = n;
            out["frames"] = pf;
            out["gt_frames"] = gf;
            out["fps"] = s->fps;
            out["points"] = s->points;
            const auto pts = s->points == "all" ? eval::all_points(54) : eval::arm_hand_points();
            auto sel = [&](const Tensor<double>& x) { return eval::select_points(x, pts); };
            const Tensor<double> ps = sel(pred), gs = sel(gt);
            const eval::LvdOptions lo{.begin = s->lvd_begin, .end_trim = s->lvd_end_trim,
                                      .signed_velocity = s->signed_velocity};
            out["lvd"] = eval::lvd(ps, gs, lo);  // throws a clear error when too short
            if (n >= 2)
              out["diversity"] = eval::diversity(ps);
            else
              skipped["diversity"] = "needs at least 2 samples";
            out["l1div"] = eval::l1div(ps);
            const Tensor<double> pc = first_frames(ps, len);
            const Tensor<double> gc = Tensor<double>(xt::view(gs, xt::range(0, len), xt::all()));
            out["pck"] = eval::pck(pc, gc, {.alpha = s->pck_alpha});
            out["l1"] = eval::l1_distance(pc, gc);
            if (pf != gf)
              out["notes"].push_back("prediction and ground truth differ in length (" + std::to_string(pf) + ", " +
                                     std::to_string(gf) + "): lvd, pck and l1 use the first " + std::to_string(len) +
                                     " frames");

            const eval::BeatAlignOptions bo{.sigma = s->sigma, .fps = s->fps, .order = s->beat_order};
            std::vector<double> audio_beats;
            if (!s->audio.empty()) {
              const audio::Audio sound = audio::read_audio(s->audio);
              audio_beats = eval::audio_beats<float>(sound.samples);
              const std::vector<std::size_t> arms{2, 3, 4, 5, 6, 7};
              out["audio_beats"] = audio_beats.size();
              out["beat_align"] = eval::beat_align(eval::select_points(pred, arms), audio_beats, bo);
              out["beat_align_gt"] = eval::beat_align(eval::select_points(gt, arms), audio_beats, bo);
            } else {
              skipped["beat_align"] = "needs --audio";
            }

            const Tensor<float> pw = windows_of(pred), gw = windows_of(gt);
            // FGD
            if (!fgd_ae && real) train_fgd();
            if (fgd_ae) {
              const Tensor<float> rw = s->fgd_against == "real" ? windows_of(*real) : gw;
              if (pw.shape()[0] < 2 || rw.shape()[0] < 2)
                skipped["fgd"] = "needs at least 2 windows of 25 frames on each side (prediction " +
                                 std::to_string(pw.shape()[0]) + ", " + s->fgd_against + " " +
                                 std::to_string(rw.shape()[0]) + ")";
              else
                out["fgd"] = fgd_ae->fgd(rw, pw);
            } else {
              skipped["fgd"] = "needs --fgd-encoder AE.freemo or --real R.npy";
            }
            // quality
            if (!s->classifier.empty()) {
              const auto c = eval::QualityClassifier<>::load(s->classifier);
              if (pw.shape()[0] == 0)
                skipped["quality"] = "needs at least one 25-frame window of prediction";
              else
                out["quality"] = {{"score", c.score(pw)}, {"windows", pw.shape()[0]}, {"classifier", s->classifier}};
            } else if (real) {
              const Tensor<float> rw = windows_of(*real);
              if (pw.shape()[0] < 4 || rw.shape()[0] < 4) {
                skipped["quality"] = "the protocol needs at least 4 windows of 25 frames of prediction and of real "
                                     "motion (prediction " + std::to_string(pw.shape()[0]) + ", real " +
                                     std::to_string(rw.shape()[0]) + ")";
              } else {
                eval::QualityTrainOptions qo;
                qo.seed = s->seed;
                eval::QualityClassifier<> trained;
                const auto q = eval::QualityClassifier<>::evaluate(rw, pw, qo, &trained);
                out["quality"] = {{"score", q.score},
                                  {"heldout_accuracy", q.heldout_accuracy},
                                  {"protocol", eval::quality_protocol_name},
                                  {"train_real", q.train_real},
                                  {"train_generated", q.train_generated},
                                  {"heldout_real", q.heldout_real},
                                  {"heldout_generated", q.heldout_generated}};
                if (!s->save_classifier.empty()) {
                  trained.save(s->save_classifier);
                  out["quality"]["saved"] = s->save_classifier;
                }
              }
            } else {
              skipped["quality"] = "needs --classifier C.freemo or --real R.npy";
            }

            if (s->baselines) {
              auto syncing = [&](const Tensor<double>& b) {
                nlohmann::ordered_json j;
                const Tensor<double> bs = sel(b);
                j["lvd"] = eval::lvd(bs, gs, lo);
                if (!audio_beats.empty())
                  j["beat_align"] = eval::beat_align(eval::select_points(b, std::vector<std::size_t>{2, 3, 4, 5, 6, 7}),
                                                     audio_beats, bo);
                return j;
              };
              out["baselines"]["last_step_velocity"] = syncing(eval::last_step_velocity(gt, s->lvd_begin));
              out["baselines"]["mean_velocity"] = syncing(eval::mean_velocity(gt, s->lvd_begin));
              if (real) {
                Rng rng(s->seed);
                const Tensor<double> rw = xt::cast<double>(windows_of(*real));
                out["baselines"]["random_real_window"] = syncing(eval::random_real_window(rw, gf, n, rng));
              } else {
                skipped["baselines.random_real_window"] = "needs --real R.npy";
              }
            }
            if (!skipped.empty()) out["skipped"] = skipped;
            std::cout << out.dump(2) << "\n";
            return 0;
          }};
}

}  // namespace freemo::cli
