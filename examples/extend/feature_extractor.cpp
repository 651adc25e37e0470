// Extension: speech features of one's own, MFCCs with their first differences,
//   S_r = [c_r, c_r - c_{r-1}]   (psf_paper's 13 coefficients, then their change since the row before; row 0's is 0),
// 26 values per row at 100 rows per second. The difference looks only backwards, so a stream gives each row as soon
// as its MFCC row is complete. It models freemo::audio::StreamingFeatureExtractor (sample_rate, rows_per_second,
// coefficients, compute, and a stream_type with push and flush); the dataset takes it as the fourth argument of
// Dataset::load, StreamingGenerator as its third template argument, and the model reads 26 coefficients a row
// (audio_dim 26 in the preset).
//   build/bin/extend_feature_extractor tests/fixtures/dataset/manifest.txt
#include <algorithm>
#include <cstdio>
#include <exception>
#include <span>
#include <vector>

#include "extension_check.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/streaming.hpp"
#include "freemo/model/presets.hpp"

namespace fm = freemo::model;
using freemo::Tensor;

struct DeltaMfcc {
  freemo::audio::Mfcc<float, double> mfcc{freemo::audio::MfccOptions::psf_paper()};

  [[nodiscard]] double sample_rate() const { return mfcc.sample_rate(); }
  [[nodiscard]] double rows_per_second() const { return mfcc.rows_per_second(); }
  [[nodiscard]] std::size_t coefficients() const { return 2 * mfcc.coefficients(); }

  /// One output row from an MFCC row and the one before it (nullptr for the first).
  static void row(const float* c, const float* before, std::size_t n, float* out) {
    for (std::size_t k = 0; k < n; ++k) {
      out[k] = c[k];
      out[n + k] = before ? c[k] - before[k] : 0.0f;
    }
  }

  [[nodiscard]] Tensor<float> compute(std::span<const float> samples) const {
    const Tensor<float> c = mfcc.compute(samples);
    const std::size_t rows = c.shape()[0], n = c.shape()[1];
    Tensor<float> out = Tensor<float>::from_shape({rows, 2 * n});
    for (std::size_t r = 0; r < rows; ++r)
      row(c.data() + r * n, r ? c.data() + (r - 1) * n : nullptr, n, out.data() + r * 2 * n);
    return out;
  }

  /// The same rows while the audio arrives: MFCC rows from audio::MfccStream, each with the last one kept.
  class Stream {
   public:
    explicit Stream(const DeltaMfcc& e) : mfcc_(e.mfcc), n_(e.mfcc.coefficients()) {}
    void push(std::span<const float> samples, std::vector<float>& out) {
      mfcc_.push(samples, fresh_);
      emit(out);
    }
    void flush(std::vector<float>& out) {
      mfcc_.flush(fresh_);
      emit(out);
    }

   private:
    void emit(std::vector<float>& out) {
      for (std::size_t r = 0; r < fresh_.size() / n_; ++r) {
        const float* c = fresh_.data() + r * n_;
        out.resize(out.size() + 2 * n_);
        row(c, last_.empty() ? nullptr : last_.data(), n_, out.data() + out.size() - 2 * n_);
        last_.assign(c, c + n_);
      }
      fresh_.clear();
    }
    freemo::audio::MfccStream<float, double> mfcc_;
    std::size_t n_;
    std::vector<float> fresh_, last_;  ///< MFCC rows not yet emitted; the last one emitted
  };
  using stream_type = Stream;
};

template <class T>
using DeltaFreeMo = fm::PaperLikeFreeMo<108, 16, 8, 8, 8, 16, 26, 4, 4, 4, 4, 4, 25, T>;  // audio_dim 26
using Net = DeltaFreeMo<float>;

int main(int argc, char** argv) try {
  extension::Checks checks{"feature_extractor"};
  if (argc < 2) throw freemo::value_error("usage: extend_feature_extractor MANIFEST");
  extension::check_gradients<DeltaFreeMo<double>>(checks, 25, 100);

  const DeltaMfcc features;
  const auto manifest = freemo::motion::load_manifest(argv[1]);
  const auto data = freemo::motion::Dataset<float>::load(manifest, freemo::motion::DatasetOptions{},
                                                         freemo::motion::AutoLabeller{}, features);
  checks.expect(data.feature_coefficients() == 26 && data.feature_rows_per_frame() == 4 && data.audio_rows() == 100,
                "dataset: 26 coefficients, 4 rows per motion frame, 100 rows a chunk");

  // The stream's rows equal compute's on the whole signal, for pieces of uneven sizes.
  freemo::audio::ReadOptions ro;
  ro.sample_rate = features.sample_rate();
  const freemo::audio::Audio speech = freemo::audio::read_audio(manifest.clips.front().audio, ro);
  const Tensor<float> whole = features.compute(speech.samples);
  DeltaMfcc::Stream rows_stream(features);
  std::vector<float> streamed;
  for (std::size_t i = 0, piece = 1; i < speech.samples.size(); i += piece, piece = piece * 3 % 2999 + 1)
    rows_stream.push(std::span<const float>(speech.samples).subspan(i, std::min(piece, speech.samples.size() - i)),
                     streamed);
  rows_stream.flush(streamed);
  checks.expect(streamed.size() == whole.size() && std::equal(streamed.begin(), streamed.end(), whole.data()),
                "streamed rows = compute on the whole signal, bit for bit (" + std::to_string(whole.shape()[0]) +
                    " rows)");

  fm::Parameters<Net> model(Net{}, 1);
  fm::Trainer<Net> trainer(model, data, extension::small_run());
  extension::check_training(checks, trainer, model, data, 60);
  extension::check_generation(checks, model, data);

  // Streaming generation with these features equals offline generation, bit for bit.
  const Tensor<float> mean = freemo::motion::mean_frame(data);
  Tensor<float> initial = Tensor<float>::from_shape({25, Net::pose_dim});
  for (std::size_t t = 0; t < 25; ++t)
    for (std::size_t d = 0; d < Net::pose_dim; ++d) initial(t, d) = mean(d);
  fm::GenerateOptions opt;
  opt.samples = 2;
  opt.seed = 4;
  const std::vector<int> codes{1, 0, 1};
  fm::StreamingGenerator<Net, fm::FixedCodes, DeltaMfcc> stream(model.net(), model.weights(), data.stats(), features,
                                                                codes, initial, opt);
  std::vector<Tensor<float>> chunks;
  for (std::size_t i = 0; i < speech.samples.size(); i += 1600)
    for (auto& c : stream.push(std::span<const float>(speech.samples).subspan(i, std::min<std::size_t>(
                                                                                   1600, speech.samples.size() - i))))
      chunks.push_back(std::move(c));
  for (auto& c : stream.finish()) chunks.push_back(std::move(c));
  const Tensor<float> offline = fm::generate(model.net(), model.weights(), data.stats(), whole, 4, codes, initial, opt);
  const std::size_t L = 25 * Net::pose_dim;
  bool same = chunks.size() == codes.size();
  for (std::size_t s = 0; same && s < chunks.size(); ++s)
    for (std::size_t b = 0; b < opt.samples; ++b)
      same = same && std::equal(chunks[s].data() + b * L, chunks[s].data() + (b + 1) * L,
                                offline.data() + (b * chunks.size() + s) * L);
  checks.expect(same, "streamed motion with these features = offline generation, bit for bit (" +
                          std::to_string(chunks.size()) + " chunks)");
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_feature_extractor: %s\n", e.what());
  return 1;
}
