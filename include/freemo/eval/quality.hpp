// Quality: FreeMo's realism score (paper §4 "Diversity and Quality", after Aliakbarian et al. [2]): a binary
// classifier trained to tell real motion windows from generated ones; the score is its mean probability of "real"
// on held-out generated windows (FreeMo reports 0.502, the deterministic baselines 0.16-0.38, no score of real
// motion). What real motion scores depends on the window count: at the 10 windows of a 10 s clip a real clip scores
// about 0.97 under v2 below, not 0.5, because the classifier is trained on 5 of them. The official repository does
// not contain the classifier (TheTempAccount/Co-Speech-Motion-Generation b721f97 has only
// src/evaluation/get_quality_samples.py, which dumps the samples), so the kit fixes its protocol (docs/evaluation.md
// "Quality protocol"):
//
//   input     windows of 25 frames x 108 dims, standardised with the real windows' statistics (window_input.hpp)
//   network   Linear(Frames*Dims, Hidden = 32) - LeakyReLU(0.01) - Linear(Hidden, 1): the logit of "real"
//   split     real and generated windows are each shuffled by freemo::Rng(seed) (eval::permutation) and split:
//             the first floor(N / 2) train, the rest are held out (at least 2 windows of each kind)
//   training  binary cross-entropy with logits, Adam (lr 1e-3), 300 steps, each of 16 real and 16 generated training
//             windows drawn with replacement by the same Rng; weights initialised from seed; seed 1
//   score     mean sigmoid(logit) over the held-out generated windows; also reported: the held-out accuracy
//             (threshold 0.5, real and generated windows weighted equally)
//
// The score depends on how many generated windows there are: the more the classifier is trained on, the better it
// tells them apart (on the ZEGGS take the same real test clip scores 0.98, 0.14 or 0.015 cut into 10, 46 or 226
// windows). Rows of an evaluation are only comparable at one window count, so `evaluate_at_count` (protocol
// freemo-quality-v2, used by `freemo eval`) runs the protocol above `repeats` (16) times on `count` windows drawn
// without replacement from the generated ones (all of them when there are exactly `count`; freemo::Rng(seed + 7919
// + r) draws them), with the classifier seed + r, and averages the scores and held-out accuracies. The repeats
// differ a lot (on ZEGGS the model's 16 scores span 0.2-0.8: which 5 windows are held out matters), so the
// result also carries the standard error of the mean; 64 repeats halve it.
//
// A classifier trained once (train()) can also be saved and applied to other generated windows
// (probability_real()): then every window given is scored. Other sizes are template arguments; QualityClassifier<>
// is the protocol's. A trained classifier is const and may be used from several threads.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/window_input.hpp"
#include "freemo/io/checkpoint.hpp"
#include "freemo/nn/activation.hpp"
#include "freemo/nn/linear.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/nn/sequential.hpp"
#include "freemo/optim/adam.hpp"

namespace freemo::eval {

inline constexpr const char* quality_protocol_name = "freemo-quality-v1";
inline constexpr const char* quality_at_count_protocol_name = "freemo-quality-v2";

struct QualityTrainOptions {
  std::size_t steps = 300;
  std::size_t batch_per_class = 16;
  double lr = 1e-3;
  std::uint64_t seed = 1;
  void validate() const {
    if (steps < 1 || batch_per_class < 1)
      throw value_error("freemo::eval::QualityTrainOptions: steps and batch_per_class must be >= 1");
    if (!(lr > 0)) throw value_error("freemo::eval::QualityTrainOptions: lr must be > 0");
  }
};

/// The protocol's result.
struct QualityResult {
  double score = 0;              ///< mean P(real) on the held-out generated windows
  double heldout_accuracy = 0;   ///< balanced accuracy on the held-out windows
  std::size_t train_real = 0, train_generated = 0, heldout_real = 0, heldout_generated = 0;
};

/// The result of evaluate_at_count (freemo-quality-v2).
struct QualityAtCountResult {
  double score = 0;              ///< mean over the repeats of the v1 score
  double score_min = 0, score_max = 0;
  double score_se = 0;           ///< standard error of that mean: the repeats' sample deviation / sqrt(repeats)
  std::vector<double> scores;    ///< each repeat's v1 score
  double heldout_accuracy = 0;   ///< mean over the repeats
  std::size_t count = 0, repeats = 0;
};

template <std::size_t Frames = 25, std::size_t Dims = 108, std::size_t Hidden = 32, class T = float>
class QualityClassifier {
 public:
  static constexpr std::size_t frames = Frames, dims = Dims, input_size = Frames * Dims;
  using Net = nn::Sequential<nn::Linear<input_size, Hidden, T>, nn::LeakyReLU<T>, nn::Linear<Hidden, 1, T>>;

  /// Trains on all of `real` and `generated` (N, Frames, Dims) (no split: see evaluate for the protocol).
  static QualityClassifier train(const Tensor<T>& real, const Tensor<T>& generated, const QualityTrainOptions& o = {}) {
    std::vector<std::size_t> r(real.shape()[0]), g(generated.shape()[0]);
    for (std::size_t i = 0; i < r.size(); ++i) r[i] = i;
    for (std::size_t i = 0; i < g.size(); ++i) g[i] = i;
    Rng rng(o.seed);
    return train_rows(real, r, generated, g, o, rng);
  }

  /// The protocol at the top of this file: split, train, score on the held-out windows.
  static QualityResult evaluate(const Tensor<T>& real, const Tensor<T>& generated, const QualityTrainOptions& o = {},
                                QualityClassifier* trained = nullptr) {
    const char* who = "freemo::eval::quality";
    require_windows(who, "real windows", real, Frames, Dims, 4);
    require_windows(who, "generated windows", generated, Frames, Dims, 4);
    Rng rng(o.seed);
    const auto pr = permutation(rng, real.shape()[0]), pg = permutation(rng, generated.shape()[0]);
    const std::size_t nr = pr.size() / 2, ng = pg.size() / 2;
    const std::vector<std::size_t> tr(pr.begin(), pr.begin() + nr), hr(pr.begin() + nr, pr.end());
    const std::vector<std::size_t> tg(pg.begin(), pg.begin() + ng), hg(pg.begin() + ng, pg.end());
    QualityClassifier c = train_rows(real, tr, generated, tg, o, rng);
    const auto p_real = c.probabilities(real, hr), p_gen = c.probabilities(generated, hg);
    QualityResult res;
    double acc_r = 0, acc_g = 0;
    for (double p : p_real) acc_r += p >= 0.5;
    for (double p : p_gen) res.score += p, acc_g += p < 0.5;
    res.score /= double(p_gen.size());
    res.heldout_accuracy = 0.5 * (acc_r / double(p_real.size()) + acc_g / double(p_gen.size()));
    res.train_real = tr.size(), res.train_generated = tg.size(), res.heldout_real = hr.size(),
    res.heldout_generated = hg.size();
    if (trained) *trained = std::move(c);
    return res;
  }

  /// freemo-quality-v2 (top of this file): the v1 protocol `repeats` times on `count` of the generated windows.
  static QualityAtCountResult evaluate_at_count(const Tensor<T>& real, const Tensor<T>& generated, std::size_t count,
                                                std::size_t repeats = 16, const QualityTrainOptions& o = {}) {
    const char* who = "freemo::eval::quality (at a window count)";
    require_windows(who, "generated windows", generated, Frames, Dims, 4);
    if (count < 4 || count > generated.shape()[0])
      throw value_error(std::string(who) + ": the count " + std::to_string(count) + " must be >= 4 and at most the " +
                        std::to_string(generated.shape()[0]) + " generated windows");
    if (repeats == 0) throw value_error(std::string(who) + ": repeats must be >= 1");
    QualityAtCountResult res;
    res.count = count;
    res.repeats = repeats;
    res.score_min = 1;
    const std::size_t n = generated.shape()[0], m = Frames * Dims;
    Tensor<T> drawn = Tensor<T>::from_shape({count, Frames, Dims});
    for (std::size_t r = 0; r < repeats; ++r) {
      Rng draw(o.seed + 7919 + r);
      const auto order = permutation(draw, n);
      for (std::size_t i = 0; i < count; ++i)
        std::copy_n(generated.data() + order[i] * m, m, drawn.data() + i * m);
      QualityTrainOptions ro = o;
      ro.seed = o.seed + r;
      const QualityResult q = evaluate(real, drawn, ro);
      res.score += q.score;
      res.scores.push_back(q.score);
      res.heldout_accuracy += q.heldout_accuracy;
      res.score_min = std::min(res.score_min, q.score);
      res.score_max = std::max(res.score_max, q.score);
    }
    res.score /= double(repeats);
    res.heldout_accuracy /= double(repeats);
    if (repeats > 1) {
      double ss = 0;
      for (double v : res.scores) ss += (v - res.score) * (v - res.score);
      res.score_se = std::sqrt(ss / double(repeats - 1) / double(repeats));
    }
    return res;
  }

  /// P(real) of each window of (N, Frames, Dims).
  std::vector<double> probability_real(const Tensor<T>& windows) const {
    require_windows("freemo::eval::QualityClassifier::probability_real", "windows", windows, Frames, Dims);
    std::vector<std::size_t> rows(windows.shape()[0]);
    for (std::size_t i = 0; i < rows.size(); ++i) rows[i] = i;
    return probabilities(windows, rows);
  }

  /// Mean P(real) over all windows given.
  double score(const Tensor<T>& generated) const {
    const auto p = probability_real(generated);
    double s = 0;
    for (double v : p) s += v;
    return s / double(p.size());
  }

  static std::string type_name() { return nn::Model<Net>::type_name(); }

  void save(const std::filesystem::path& path) const {
    std::vector<io::StoredTensor> extra;
    stats_.to_checkpoint(extra);
    io::save(model_, path, {{"protocol", quality_protocol_name}, {"seed", std::to_string(seed_)},
                            {"steps", std::to_string(steps_)}}, std::move(extra));
  }
  static QualityClassifier load(const std::filesystem::path& path) {
    const io::Checkpoint ckpt = io::load_checkpoint(path);
    QualityClassifier c(WindowStats::from_checkpoint(ckpt, Dims, path.string()), 0);
    io::load_into(c.model_, ckpt, path.string());
    return c;
  }

  QualityClassifier() : model_(Net{}, 0) {}

 private:
  QualityClassifier(WindowStats stats, std::uint64_t seed) : model_(Net{}, seed), stats_(std::move(stats)) {}

  static QualityClassifier train_rows(const Tensor<T>& real, const std::vector<std::size_t>& rr,
                                      const Tensor<T>& generated, const std::vector<std::size_t>& gr,
                                      const QualityTrainOptions& o, Rng& rng) {
    o.validate();
    const char* who = "freemo::eval::QualityClassifier::train";
    require_windows(who, "real windows", real, Frames, Dims, 1);
    require_windows(who, "generated windows", generated, Frames, Dims, 1);
    if (rr.empty() || gr.empty()) throw shape_error(std::string(who) + ": needs real and generated training windows");
    // statistics of the real training windows only
    Tensor<T> rt = Tensor<T>::from_shape({rr.size(), Frames, Dims});
    for (std::size_t i = 0; i < rr.size(); ++i)
      std::copy_n(real.data() + rr[i] * input_size, input_size, rt.data() + i * input_size);
    QualityClassifier c(WindowStats::of(rt), o.seed);
    optim::Adam<T> adam({.lr = o.lr});
    typename nn::Model<Net>::workspace_type ws;
    const std::size_t b = o.batch_per_class;
    Tensor<T> x = Tensor<T>::from_shape({2 * b, input_size}), y, gy;
    for (std::size_t step = 1; step <= o.steps; ++step) {
      std::vector<std::size_t> ri = draw_indices(rng, rr.size(), b), gi = draw_indices(rng, gr.size(), b);
      for (auto& i : ri) i = rr[i];
      for (auto& i : gi) i = gr[i];
      const Tensor<T> xr = standardized_batch(real, ri, c.stats_), xg = standardized_batch(generated, gi, c.stats_);
      std::copy_n(xr.data(), xr.size(), x.data());
      std::copy_n(xg.data(), xg.size(), x.data() + xr.size());
      c.model_.train_forward({.training = true, .seed = step}, x, y, ws);
      // binary cross-entropy with logits, mean over the 2b windows; label 1 = real (the first b rows)
      ensure_shape_like(gy, y);
      for (std::size_t i = 0; i < 2 * b; ++i) {
        const double z = y.data()[i], label = i < b ? 1.0 : 0.0;
        gy.data()[i] = static_cast<T>((1 / (1 + std::exp(-z)) - label) / double(2 * b));
      }
      c.model_.zero_grad();
      c.model_.backward(x, y, gy, nullptr, ws);
      adam.step(c.model_);
    }
    c.seed_ = o.seed;
    c.steps_ = o.steps;
    return c;
  }

  std::vector<double> probabilities(const Tensor<T>& windows, std::span<const std::size_t> rows) const {
    typename nn::Model<Net>::workspace_type ws;
    Tensor<T> y;
    model_.forward({}, standardized_batch(windows, rows, stats_), y, ws);
    std::vector<double> p(rows.size());
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = 1 / (1 + std::exp(-double(y.data()[i])));
    return p;
  }

  nn::Model<Net> model_;
  WindowStats stats_;
  std::uint64_t seed_ = 0;
  std::size_t steps_ = 0;
};

}  // namespace freemo::eval
