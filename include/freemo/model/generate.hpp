// Generating motion from speech with a trained FreeMo (official TheTempAccount/Co-Speech-Motion-Generation: the
// Oct-2021 release 5641b54 generate_on_audio.py `evaluate`, and b721f97 src/nets/freeMo_dev.py `infer_on_audio`
// L834-916): sequentially over 1 s chunks, from an initial pose chunk; chunk s takes the previous chunk (all T
// frames of the last prediction, rhythm included), its switch code c_s (1: z from the Prior, fresh per sample; 0:
// z = 0 and G_r of the chunk's audio added), and predicts T new frames. No overlap, no blending: the chunks are
// concatenated. N samples run as one batch; the output is denormalised (localised units: neck at the origin, units
// of the neck-nose distance, as the training data). The points a model never saw in training
// (GenerateOptions::absent_points, from its card) are NaN in the output: missing.
//
// The audio of chunk s is the features' rows of motion frames [sT, (s+1)T), zero-padded past the end of the signal
// (the paper model's generate_on_audio.py pads each chunk to 100 MFCC frames with zeros; audio/align.hpp).
//
// Randomness: one Rng seeded by GenerateOptions::seed draws z for each c = 1 chunk in order, so a seed fixes the
// result; StreamingGenerator makes the same draws in the same order and gives the offline result bit for bit.
#pragma once

#include <algorithm>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/audio/align.hpp"
#include "freemo/audio/feature_extractor.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/streaming.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/model/freemo.hpp"
#include "freemo/model/trained.hpp"
#include "freemo/model/streaming_switch.hpp"
#include "freemo/motion/normalize.hpp"
#include "freemo/nn/bf16_gemm.hpp"
#include "freemo/nn/precision.hpp"

namespace freemo::model {

/// Bounds of generation: sequences at once (a batch of 1024 paper-model sequences needs about 1 GB of workspace), and
/// values of one generated array (2^28: 1 GiB of float, e.g. 64 sequences of 1.5 hours).
inline constexpr std::size_t max_generate_samples = 1024, max_generate_values = std::size_t{1} << 28;

/// value_error unless 1 <= samples <= max_generate_samples; `what` names the value in the message.
inline void check_sample_count(std::size_t samples, const std::string& what) {
  if (samples == 0 || samples > max_generate_samples)
    throw value_error(what + " must be 1 to " + std::to_string(max_generate_samples) + ", not " +
                      std::to_string(samples));
}

struct GenerateOptions {
  std::size_t samples = 64;   ///< sequences generated at once (official batch 64; at most max_generate_samples)
  std::uint64_t seed = 0;     ///< seeds the prior's draws
  std::size_t frames_per_chunk = 25;  ///< T: frames of one chunk (1 s at 25 fps)
  double fps = 25;            ///< motion frame rate (the features must have a whole number of rows per frame)
  bool latent = true;         ///< false: z = 0 at c = 1 too (a model trained without its VAE, TrainOptions::latent)
  /// Points (indices into the pose's points, D / 2 of them) the model never saw in training (ModelCard::
  /// absent_points): they enter every chunk at the mean (normalised 0), as the training windows held them, and come
  /// out as NaN (missing).
  std::vector<std::size_t> absent_points;
  /// The precision of the layers' matrix products (nn/precision.hpp): a model trained in either precision runs in
  /// either.
  nn::Precision precision = nn::Precision::fp32;
};

/// The options a trained model's card fixes (frame rate, chunk length, z = 0 for a model trained without its VAE),
/// with the caller's sample count and seed.
template <class T>
GenerateOptions generate_options(const ModelCard<T>& card, std::size_t samples, std::uint64_t seed) {
  GenerateOptions o;
  o.samples = samples;
  o.seed = seed;
  o.fps = card.fps;
  o.frames_per_chunk = card.frames_per_chunk;
  o.latent = card.latent;
  o.absent_points = card.absent_points;
  return o;
}

namespace generate_detail {

/// The initial chunk (B, D, T), normalised, from `initial` in localised units: (T, D) for every sample, (S, T, D) with
/// S == B (one per sample) or S == 1.
template <class T>
Tensor<T> initial_chunk(const Tensor<T>& initial, const motion::NormStats<T>& stats, std::size_t B, std::size_t D,
                        std::size_t steps) {
  const std::string who = "generate: the initial pose";
  std::size_t S = 1;
  if (initial.dimension() == 3) {
    S = initial.shape()[0];
    if ((S != 1 && S != B) || initial.shape()[1] != steps || initial.shape()[2] != D)
      throw shape_error(who + " has shape " + shape_string(initial.shape()) + "; expected (" + std::to_string(steps) +
                        ", " + std::to_string(D) + "), (1, " + std::to_string(steps) + ", " + std::to_string(D) +
                        ") or (" + std::to_string(B) + ", " + std::to_string(steps) + ", " + std::to_string(D) + ")");
  } else if (initial.dimension() != 2 || initial.shape()[0] != steps || initial.shape()[1] != D) {
    throw shape_error(who + " has shape " + shape_string(initial.shape()) + "; expected (" + std::to_string(steps) +
                      ", " + std::to_string(D) + ") frames x dimensions");
  }
  for (auto v : initial)
    if (!std::isfinite(static_cast<double>(v))) throw value_error(who + " holds a NaN or infinite value");
  Tensor<T> out = Tensor<T>::from_shape({B, D, steps});
  for (std::size_t b = 0; b < B; ++b) {
    const T* src = initial.data() + (S == 1 ? 0 : b) * steps * D;
    for (std::size_t t = 0; t < steps; ++t)
      for (std::size_t d = 0; d < D; ++d)
        out.data()[(b * D + d) * steps + t] = (src[t * D + d] - stats.mean(d)) / stats.stddev(d);
  }
  return out;
}

/// The audio input of chunk s: rows [s A, (s + 1) A) of `rows` (have x C, time-major; the row index of rows[0]
/// is `first`), zeros past `have` (past the end of the signal), as (B, C, A) for the rhythm generator.
template <class T>
void audio_chunk_into(const T* rows, std::size_t first, std::size_t have, std::size_t C, std::size_t s,
                      std::size_t A, std::size_t B, Tensor<T>& out) {
  ensure_shape(out, {B, C, A});
  out.fill(T(0));
  for (std::size_t a = 0; a < A; ++a) {
    const std::size_t r = s * A + a;
    if (r >= first + have) break;
    for (std::size_t c = 0; c < C; ++c) out.data()[c * A + a] = rows[(r - first) * C + c];
  }
  for (std::size_t b = 1; b < B; ++b) std::copy(out.data(), out.data() + C * A, out.data() + b * C * A);
}

template <class T>
Tensor<T> audio_chunk(const T* rows, std::size_t first, std::size_t have, std::size_t C, std::size_t s,
                      std::size_t A, std::size_t B) {
  Tensor<T> out;
  audio_chunk_into(rows, first, have, C, s, A, B, out);
  return out;
}

}  // namespace generate_detail

/// An initial pose as a caller gives it (a file, an array) for `generate` and `Generator`: the first `frames` frames
/// of (F >= frames, dims), or (1|N, frames, dims) as it is (generate checks it). `what` names it in the shape_error.
template <class T>
Tensor<T> initial_pose_frames(Tensor<T> x, std::size_t frames, std::size_t dims, std::string_view what) {
  if (x.dimension() == 2 && x.shape()[1] == dims && x.shape()[0] >= frames) {
    Tensor<T> y = Tensor<T>::from_shape({frames, dims});
    std::copy(x.data(), x.data() + frames * dims, y.data());
    return y;
  }
  if (x.dimension() == 3) return x;
  throw shape_error("generate: " + std::string(what) + " has shape " + shape_string(x.shape()) + "; expected (F >= " +
                    std::to_string(frames) + ", " + std::to_string(dims) + ") or (1|N, " + std::to_string(frames) +
                    ", " + std::to_string(dims) + ")");
}

/// The chunk-by-chunk state of a generation: the previous chunk, the prior's Rng, one workspace. The model's
/// parameters are const and shared (several Generators may run on several threads over one model).
template <class Net>
class Generator {
 public:
  using T = typename Net::scalar_type;
  static constexpr std::size_t D = Net::pose_dim;

  /// `initial` in localised units: (T, D), (1, T, D) or (samples, T, D); T = options.frames_per_chunk.
  Generator(const Net& net, Weights<T> w, const motion::NormStats<T>& stats, const Tensor<T>& initial,
            const GenerateOptions& options = {})
      : net_(&net), w_(w), stats_(&stats), opt_(options), rng_(options.seed) {
    check_sample_count(opt_.samples, "generate: samples");
    nn::require_precision(opt_.precision);
    if (opt_.frames_per_chunk == 0 || opt_.frames_per_chunk > 100000)
      throw value_error("generate: frames_per_chunk must be 1 to 100000, not " +
                        std::to_string(opt_.frames_per_chunk));
    if (stats.dims() != D)
      throw shape_error("generate: the normalisation statistics have " + std::to_string(stats.dims()) +
                        " dimensions, the model " + std::to_string(D));
    for (std::size_t p : opt_.absent_points)
      if (2 * p + 1 >= D)
        throw value_error("generate: absent point " + std::to_string(p) + " is outside the model's " +
                          std::to_string(D / 2) + " points");
    if (opt_.absent_points.empty()) {
      prev_ = generate_detail::initial_chunk(initial, stats, opt_.samples, D, opt_.frames_per_chunk);
    } else {  // an initial pose may hold the absent points as missing (NaN), as generation writes them
      Tensor<T> held = initial;
      if (held.dimension() > 0 && held.shape().back() == D)
        for (std::size_t r = 0; r < held.size() / D; ++r)
          for (std::size_t p : opt_.absent_points) held.data()[r * D + 2 * p] = held.data()[r * D + 2 * p + 1] = T(0);
      prev_ = generate_detail::initial_chunk(held, stats, opt_.samples, D, opt_.frames_per_chunk);
      hold_absent_at_mean(prev_);
    }
  }

  [[nodiscard]] std::size_t chunks_done() const { return done_; }
  [[nodiscard]] const GenerateOptions& options() const { return opt_; }
  /// Weights held converted to bf16 (a bf16 generation converts each one at its first use; 0 in fp32).
  [[nodiscard]] std::size_t converted_weights() const { return weights_bf16_.size(); }

  /// The next chunk from its audio, (samples, C, A) as the rhythm generator takes it (used in zero mode only), and
  /// its switch code; returns (samples, T, D) in localised units.
  Tensor<T> next(const Tensor<T>& audio, int code) {
    Tensor<T> out;
    next(audio, code, out);
    return out;
  }
  /// The same into `out`, which is given the shape (samples, T, D): once the first chunk has sized the model's
  /// workspace and `out`, a chunk of the paper model's policies allocates nothing (test_generate_allocations).
  void next(const Tensor<T>& audio, int code, Tensor<T>& out) {
    if (code != 0 && code != 1) throw value_error("generate: switch code " + std::to_string(code) + " (not 0 or 1)");
    const Mode mode = code ? Mode::trans : Mode::zero;
    const nn::ProductPrecision precision(opt_.precision);
    const nn::detail::bf16::UseWeightCache cached(opt_.precision == nn::Precision::bf16 ? &weights_bf16_ : nullptr);
    net_->predict(w_, mode, prev_, audio, opt_.frames_per_chunk, rng_, motion_, ws_, opt_.latent);
    std::swap(prev_, motion_);  // the new chunk is the next one's history; its old buffer takes the chunk after
    hold_absent_at_mean(prev_);
    const Tensor<T>& motion = prev_;
    ++done_;
    const std::size_t B = opt_.samples, L = opt_.frames_per_chunk;
    ensure_shape(out, {B, L, D});
    for (std::size_t b = 0; b < B; ++b)
      for (std::size_t d = 0; d < D; ++d) {
        const T m = stats_->mean(d), sd = stats_->stddev(d);
        const T* src = motion.data() + (b * D + d) * L;
        for (std::size_t t = 0; t < L; ++t) out.data()[(b * L + t) * D + d] = src[t] * sd + m;
      }
    for (std::size_t p : opt_.absent_points)
      for (std::size_t r = 0; r < B * L; ++r)
        out.data()[r * D + 2 * p] = out.data()[r * D + 2 * p + 1] = std::numeric_limits<T>::quiet_NaN();
  }

 private:
  /// The absent points of a normalised chunk (B, D, T) at normalised 0, as the training windows hold them.
  void hold_absent_at_mean(Tensor<T>& chunk) const {
    const std::size_t B = chunk.shape()[0], L = chunk.shape()[2];
    for (std::size_t p : opt_.absent_points)
      for (std::size_t b = 0; b < B; ++b)
        for (std::size_t d : {2 * p, 2 * p + 1}) std::fill_n(chunk.data() + (b * D + d) * L, L, T(0));
  }

  const Net* net_;
  Weights<T> w_;
  const motion::NormStats<T>* stats_;
  GenerateOptions opt_;
  Rng rng_;
  Tensor<T> prev_, motion_;
  typename Net::Workspace ws_;
  nn::detail::bf16::WeightCache weights_bf16_;  ///< bf16: each weight converted once, at its first chunk
  std::size_t done_ = 0;
};

/// Offline generation: `codes.size()` chunks of speech whose features (F, C) (time-major, `rows_per_frame` rows
/// per motion frame: 4 for psf_paper at 25 fps) are given, from `initial` (localised units). Returns
/// (samples, codes.size() * T, D) in localised units.
template <class Net>
Tensor<typename Net::scalar_type> generate(const Net& net, Weights<typename Net::scalar_type> w,
                                           const motion::NormStats<typename Net::scalar_type>& stats,
                                           const Tensor<typename Net::scalar_type>& features,
                                           std::size_t rows_per_frame, const std::vector<int>& codes,
                                           const Tensor<typename Net::scalar_type>& initial,
                                           const GenerateOptions& options = {}) {
  using T = typename Net::scalar_type;
  if (features.dimension() != 2 || features.shape()[1] != Net::audio_dim)
    throw shape_error("generate: features have shape " + shape_string(features.shape()) + ", the model takes (F, " +
                      std::to_string(Net::audio_dim) + ")");
  for (auto v : features)
    if (!std::isfinite(static_cast<double>(v))) throw value_error("generate: the features hold a NaN or infinity");
  const double values = static_cast<double>(options.samples) * static_cast<double>(codes.size()) *
                        static_cast<double>(options.frames_per_chunk) * static_cast<double>(Net::pose_dim);
  if (values > static_cast<double>(max_generate_values))
    throw value_error("generate: " + std::to_string(options.samples) + " samples of " + std::to_string(codes.size()) +
                      " chunks make " + std::to_string(static_cast<std::uint64_t>(values)) +
                      " values, over the limit of " + std::to_string(max_generate_values) +
                      " (fewer samples, or the speech in parts)");
  Generator<Net> g(net, w, stats, initial, options);
  const std::size_t B = options.samples, L = options.frames_per_chunk, D = Net::pose_dim, n = codes.size();
  Tensor<T> out = Tensor<T>::from_shape({B, n * L, D});
  for (std::size_t s = 0; s < n; ++s) {
    const Tensor<T> chunk = g.next(generate_detail::audio_chunk(features.data(), 0, features.shape()[0],
                                                                Net::audio_dim, s, L * rows_per_frame, B),
                                   codes[s]);
    for (std::size_t b = 0; b < B; ++b)
      std::copy(chunk.data() + b * L * D, chunk.data() + (b + 1) * L * D, out.data() + (b * n + s) * L * D);
  }
  return out;
}

/// Streaming generation: audio in, one second (T frames) of motion out as soon as its features are complete, the
/// same numbers as `generate` on the whole signal (the features come from the extractor's stream, which matches its
/// compute bit for bit: audio::MfccStream for audio::Mfcc, the default). The switch codes come from `Detector`
/// (streaming_switch.hpp): codes given ahead (FixedCodes: a transcript, a manual string, Bernoulli draws; a
/// std::vector<int> converts to it), or a detector of one's own that decides each chunk from the audio received so
/// far. `Features` is any audio::StreamingFeatureExtractor (audio/feature_extractor.hpp).
template <class Net, class Detector = FixedCodes, class Features = audio::Mfcc<typename Net::scalar_type, double>>
class StreamingGenerator {
  static_assert(check_streaming_switch_detector<Detector, typename Net::scalar_type>(),
                "StreamingGenerator<Net, Detector>: see the message above");
  static_assert(audio::check_streaming_feature_extractor<Features, typename Net::scalar_type>(),
                "StreamingGenerator<Net, Detector, Features>: see the message above");

 public:
  using T = typename Net::scalar_type;
  using Extractor = Features;

  /// `features` computes the model's features (for the kit's models, audio::Mfcc of the model's training preset); it
  /// and the model must outlive this.
  StreamingGenerator(const Net& net, Weights<T> w, const motion::NormStats<T>& stats, const Extractor& features,
                     Detector detector, const Tensor<T>& initial, const GenerateOptions& options = {})
      : gen_(net, w, stats, initial, options), stream_(features), detector_(std::move(detector)),
        coeffs_(static_cast<std::size_t>(features.coefficients())),
        rows_per_frame_(audio::feature_rows_per_motion_frame(features.rows_per_second(), options.fps)) {
    if (coeffs_ != Net::audio_dim)
      throw shape_error("StreamingGenerator: the features have " + std::to_string(coeffs_) +
                        " coefficients, the model takes " + std::to_string(Net::audio_dim));
  }

  /// Feeds samples ([-1, 1], at the features' rate) and returns the chunks they complete, each (samples, T, D).
  std::vector<Tensor<T>> push(std::span<const float> samples) {
    std::vector<Tensor<T>> out;
    push(samples, [&](const Tensor<T>& chunk) { out.push_back(chunk); });
    return out;
  }
  /// The same, handing each chunk to on_chunk(const Tensor<T>&) as it is made (the tensor is the generator's own
  /// and is overwritten by the next chunk): with a detector and a feature stream that allocate nothing once sized
  /// (FixedCodes and audio::MfccStream), a push allocates nothing once the first chunks have sized the buffers.
  /// Returns the number of chunks.
  template <class OnChunk>
    requires std::invocable<OnChunk&, const Tensor<T>&>
  std::size_t push(std::span<const float> samples, OnChunk&& on_chunk) {
    if (finished_) throw value_error("StreamingGenerator: push after finish");
    detector_.observe(samples);
    stream_.push(samples, rows_);
    return emit(false, on_chunk);
  }
  /// End of the speech: the chunks left (up to the detector's limit, else those the features reach), zero-padded past
  /// the signal's end.
  std::vector<Tensor<T>> finish() {
    std::vector<Tensor<T>> out;
    finish([&](const Tensor<T>& chunk) { out.push_back(chunk); });
    return out;
  }
  /// The same, handing each chunk to on_chunk as push(samples, on_chunk) does.
  template <class OnChunk>
    requires std::invocable<OnChunk&, const Tensor<T>&>
  std::size_t finish(OnChunk&& on_chunk) {
    if (finished_) throw value_error("StreamingGenerator: finish called twice");
    stream_.flush(rows_);
    finished_ = true;
    return emit(true, on_chunk);
  }
  [[nodiscard]] std::size_t chunks_done() const { return gen_.chunks_done(); }
  [[nodiscard]] const Detector& detector() const { return detector_; }

 private:
  template <class OnChunk>
  std::size_t emit(bool final, OnChunk& on_chunk) {
    std::size_t made = 0;
    const std::size_t A = gen_.options().frames_per_chunk * rows_per_frame_;
    const std::optional<std::size_t> limit = chunk_limit_of(detector_);
    while (!limit || gen_.chunks_done() < *limit) {
      const std::size_t s = gen_.chunks_done(), have = rows_.size() / coeffs_;
      if (!final && first_ + have < (s + 1) * A) break;
      if (final && !limit && first_ + have <= s * A) break;  // no feature row left for another chunk
      generate_detail::audio_chunk_into(rows_.data(), first_, have, coeffs_, s, A, gen_.options().samples, audio_);
      const int code = detector_.decide(s, std::span<const T>(audio_.data(), coeffs_ * A), coeffs_);
      gen_.next(audio_, code, chunk_);
      on_chunk(static_cast<const Tensor<T>&>(chunk_));
      ++made;
      // Drop the rows of the chunk just made (later chunks start after them).
      const std::size_t drop = std::min(have, (s + 1) * A - first_);
      rows_.erase(rows_.begin(), rows_.begin() + static_cast<std::ptrdiff_t>(drop * coeffs_));
      first_ += drop;
    }
    return made;
  }

  Generator<Net> gen_;
  typename Features::stream_type stream_;
  Detector detector_;
  std::size_t coeffs_, rows_per_frame_;
  std::vector<T> rows_;      ///< feature rows not yet used, from row first_
  Tensor<T> audio_, chunk_;  ///< the chunk's audio and motion, kept between chunks
  std::size_t first_ = 0;
  bool finished_ = false;
};

}  // namespace freemo::model
