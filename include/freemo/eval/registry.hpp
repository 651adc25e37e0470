// The evaluation metrics by name: one table of the metrics of generated motion, each with its name, a description,
// what it needs besides the generated motion and the function computing it. `freemo metrics` and `freemo eval` take
// their metrics from this table, so a metric added here is one entry, reported by both (docs/evaluation.md).
//
//   scope sequences  of one clip's generated sequences against the clip's ground truth and speech; `freemo eval`
//                    computes these per clip and averages them over the clips
//   scope windows    of 25-frame windows against real windows, with a network trained by a fixed protocol first
//                    (fgd.hpp, quality.hpp); training it is the caller's, the entry scores the windows with it
//
// Metric sources: LVD and diversity as the official code (TheTempAccount/Co-Speech-Motion-Generation b721f97,
// src/evaluation/metrics.py `LVD` / `Batch_LVD` and `diversity`), L1div as BEAT's (scripts/BEAT_2022/utils/metric.py
// `L1div`), PCK and L1 as Speech2Gesture's (common/evaluation.py `compute_pck`), BeatAlign as BEAT's `alignment`,
// FGD after Yoon et al. 2020, quality after the FreeMo paper §4 "Diversity and Quality".
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/beat_align.hpp"
#include "freemo/eval/diversity.hpp"
#include "freemo/eval/fgd.hpp"
#include "freemo/eval/lvd.hpp"
#include "freemo/eval/motion_input.hpp"
#include "freemo/eval/pck.hpp"
#include "freemo/eval/quality.hpp"

namespace freemo::eval {

enum class MetricScope {
  sequences,  ///< one clip's generated sequences against its ground truth and speech
  windows,    ///< 25-frame windows scored with a trained network
};

/// What a metric needs besides the generated motion; flags, combined with |.
enum class MetricNeed : unsigned {
  none = 0,
  ground_truth = 1u << 0,  ///< the clip's real motion
  two_samples = 1u << 1,   ///< at least 2 generated sequences
  speech = 1u << 2,        ///< the speech's beats
  fgd_encoder = 1u << 3,   ///< a trained FGD autoencoder and the windows of the real side
  classifier = 1u << 4,    ///< a trained quality classifier
};

constexpr MetricNeed operator|(MetricNeed a, MetricNeed b) {
  return static_cast<MetricNeed>(static_cast<unsigned>(a) | static_cast<unsigned>(b));
}
constexpr MetricNeed operator&(MetricNeed a, MetricNeed b) {
  return static_cast<MetricNeed>(static_cast<unsigned>(a) & static_cast<unsigned>(b));
}
/// Whether `needs` holds any of the flags of `which`.
constexpr bool has_need(MetricNeed needs, MetricNeed which) { return (needs & which) != MetricNeed::none; }

/// The shoulders, elbows and wrists (FreeMo-54 points 2-7): the points whose speed minima are BeatAlign's motion beats.
inline std::vector<std::size_t> beat_points() { return {2, 3, 4, 5, 6, 7}; }

/// Everything a metric of the table may read; each reads only what its needs name (and `generated`).
struct MetricInputs {
  const Tensor<double>* generated = nullptr;     ///< (samples, frames, 108) or (frames, 108), every point
  const Tensor<double>* ground_truth = nullptr;  ///< (frames, 108)
  std::vector<std::size_t> points = arm_hand_points();  ///< the points LVD, diversity, L1div, PCK and L1 compare
  const std::vector<double>* speech_beats = nullptr;    ///< the speech's onsets in seconds (audio_beats)
  const Tensor<float>* generated_windows = nullptr;     ///< (N, 25, 108) windows of the generated motion
  const Tensor<float>* real_windows = nullptr;          ///< (N, 25, 108) the real side of FGD
  const FgdAutoencoder<>* fgd_encoder = nullptr;
  const QualityClassifier<>* classifier = nullptr;
  LvdOptions lvd{};
  PckOptions pck{};
  BeatAlignOptions beat_align{};
};

/// The flags of `needs` that `in` does not provide.
inline MetricNeed unmet_needs(MetricNeed needs, const MetricInputs& in) {
  MetricNeed unmet = MetricNeed::none;
  const auto lacks = [&](MetricNeed need, bool missing) {
    if (has_need(needs, need) && missing) unmet = unmet | need;
  };
  lacks(MetricNeed::ground_truth, !in.ground_truth);
  lacks(MetricNeed::two_samples, !in.generated || in.generated->dimension() != 3 || in.generated->shape()[0] < 2);
  lacks(MetricNeed::speech, !in.speech_beats);
  lacks(MetricNeed::fgd_encoder, !in.fgd_encoder || !in.real_windows || !in.generated_windows);
  lacks(MetricNeed::classifier, !in.classifier || !in.generated_windows);
  return unmet;
}

struct Metric {
  std::string_view name;         ///< its key in reports, e.g. "lvd"
  std::string_view title;        ///< in tables and lists, e.g. "LVD"
  std::string_view description;  ///< one line: what it measures
  MetricScope scope;
  MetricNeed needs;
  bool lower_is_better;
  bool benchmark;  ///< one of the benchmark's (docs/evaluation.md), which `freemo eval` reports for every method
  bool syncing;    ///< follows the timing of the ground truth or the speech; the model-free baselines get it too
  double (*compute)(const MetricInputs&);  ///< requires every need met (evaluate checks)

  /// The metric of `in`; value_error when `in` lacks something it needs.
  double evaluate(const MetricInputs& in) const {
    if ((scope == MetricScope::sequences && !in.generated) || unmet_needs(needs, in) != MetricNeed::none)
      throw value_error("freemo::eval: the metric " + std::string(name) + " lacks an input it needs");
    return compute(in);
  }
};

namespace detail {

/// The first `frames` frames of (samples, frames, dims) or (frames, dims).
inline Tensor<double> first_frames(const Tensor<double>& x, std::size_t frames) {
  const bool one = x.dimension() == 2;
  const std::size_t n = one ? 1 : x.shape()[0], f = x.shape()[one ? 0 : 1], d = x.shape().back();
  Tensor<double> y = one ? Tensor<double>::from_shape({frames, d}) : Tensor<double>::from_shape({n, frames, d});
  for (std::size_t i = 0; i < n; ++i) std::copy_n(x.data() + i * f * d, frames * d, y.data() + i * frames * d);
  return y;
}

inline std::size_t frames_of(const Tensor<double>& x) { return x.shape()[x.dimension() - 2]; }

/// Generated and ground truth on the compared points, cut to their common length (frame-by-frame metrics).
struct CommonFrames {
  Tensor<double> generated, ground_truth;
  explicit CommonFrames(const MetricInputs& in) {
    const std::size_t len = std::min(frames_of(*in.generated), frames_of(*in.ground_truth));
    generated = first_frames(select_points(*in.generated, in.points), len);
    ground_truth = first_frames(select_points(*in.ground_truth, in.points), len);
  }
};

inline double lvd_metric(const MetricInputs& in) {
  return lvd(select_points(*in.generated, in.points), select_points(*in.ground_truth, in.points), in.lvd);
}
inline double diversity_metric(const MetricInputs& in) { return diversity(select_points(*in.generated, in.points)); }
inline double l1div_metric(const MetricInputs& in) { return l1div(select_points(*in.generated, in.points)); }
inline double pck_metric(const MetricInputs& in) {
  const CommonFrames c(in);
  return pck(c.generated, c.ground_truth, in.pck);
}
inline double l1_metric(const MetricInputs& in) {
  const CommonFrames c(in);
  return l1_distance(c.generated, c.ground_truth);
}
inline double beat_align_metric(const MetricInputs& in) {
  return beat_align(select_points(*in.generated, beat_points()), *in.speech_beats, in.beat_align);
}
inline double fgd_metric(const MetricInputs& in) {
  return in.fgd_encoder->fgd(*in.real_windows, *in.generated_windows);
}
inline double quality_metric(const MetricInputs& in) { return in.classifier->score(*in.generated_windows); }

}  // namespace detail

/// Every metric, in the order reports list them.
inline const std::vector<Metric>& metric_registry() {
  using enum MetricNeed;
  static const std::vector<Metric> table = {
      {.name = "lvd", .title = "LVD",
       .description = "landmark velocity difference to the ground truth, frames [25, L - 10) (official Batch_LVD)",
       .scope = MetricScope::sequences, .needs = ground_truth, .lower_is_better = true, .benchmark = true,
       .syncing = true, .compute = detail::lvd_metric},
      {.name = "diversity", .title = "diversity",
       .description = "mean L1 distance between every two generated samples (official diversity)",
       .scope = MetricScope::sequences, .needs = two_samples, .lower_is_better = false, .benchmark = true,
       .syncing = false, .compute = detail::diversity_metric},
      {.name = "l1div", .title = "L1div",
       .description = "mean absolute deviation of each sample from its mean pose (BEAT L1div)",
       .scope = MetricScope::sequences, .needs = none, .lower_is_better = false, .benchmark = false,
       .syncing = false, .compute = detail::l1div_metric},
      {.name = "pck", .title = "PCK",
       .description = "fraction of points within alpha times the ground truth's box of it, frame by frame (S2G)",
       .scope = MetricScope::sequences, .needs = ground_truth, .lower_is_better = false, .benchmark = false,
       .syncing = false, .compute = detail::pck_metric},
      {.name = "l1", .title = "L1", .description = "mean absolute distance to the ground truth, frame by frame (S2G)",
       .scope = MetricScope::sequences, .needs = ground_truth, .lower_is_better = true, .benchmark = false,
       .syncing = false, .compute = detail::l1_metric},
      {.name = "beat_align", .title = "BeatAlign",
       .description = "speed minima of shoulders, elbows and wrists against the speech onsets (BEAT alignment)",
       .scope = MetricScope::sequences, .needs = speech, .lower_is_better = false, .benchmark = true,
       .syncing = true, .compute = detail::beat_align_metric},
      {.name = "fgd", .title = "FGD",
       .description = "Frechet distance of the windows' autoencoder features to the real windows' (freemo-fgd-v1)",
       .scope = MetricScope::windows, .needs = fgd_encoder, .lower_is_better = true, .benchmark = true,
       .syncing = false, .compute = detail::fgd_metric},
      {.name = "quality", .title = "quality",
       .description = "mean P(real) a real-versus-generated classifier gives the windows (quality.hpp)",
       .scope = MetricScope::windows, .needs = classifier, .lower_is_better = false, .benchmark = true,
       .syncing = false, .compute = detail::quality_metric},
  };
  return table;
}

/// The metric of this name; value_error naming the known ones otherwise.
inline const Metric& find_metric(std::string_view name) {
  std::string known;
  for (const Metric& m : metric_registry()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + std::string(m.name);
  }
  throw value_error("freemo::eval: no metric named '" + std::string(name) + "' (known: " + known + ")");
}

/// The titles of the metrics `keep` selects, in table order, joined by `separator`: "LVD, diversity, ...".
template <class Keep>
std::string metric_titles(Keep keep, std::string_view separator = ", ") {
  std::string out;
  for (const Metric& m : metric_registry())
    if (keep(m)) out += (out.empty() ? "" : std::string(separator)) + std::string(m.title);
  return out;
}

}  // namespace freemo::eval
