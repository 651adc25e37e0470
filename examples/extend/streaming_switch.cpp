// Extension: a switch detector that decides while the speech streams in, driving StreamingGenerator. It looks only
// at the audio received so far: a chunk is a pose-mode transition (c = 1) when its loudness (the mean of the MFCC
// energy coefficient c0 over the chunk's rows) rises `margin` above the running mean of the chunks before it, and
// the first chunk always is. It models freemo::model::StreamingSwitchDetector (observe + decide); it keeps no limit,
// so the stream makes a chunk for every second of speech.
//   build/bin/extend_streaming_switch tests/fixtures/dataset/manifest.txt
#include <algorithm>
#include <cstdio>
#include <exception>
#include <span>
#include <vector>

#include "extension_check.hpp"
#include "freemo/audio/audio_file.hpp"
#include "freemo/model/presets.hpp"

namespace fm = freemo::model;

struct LoudnessRiseSwitch {
  double margin = 0.5;        ///< in units of c0
  std::vector<double> means;  ///< c0 means of the chunks decided so far
  std::size_t samples_seen = 0;
  std::vector<int> codes;                     ///< what it decided, chunk by chunk
  std::vector<std::size_t> seen_at_decision;  ///< samples received when each chunk was decided

  void observe(std::span<const float> samples) { samples_seen += samples.size(); }

  /// features: the chunk's coefficient-major rows (coeffs x A); c0 is the first A values.
  int decide(std::size_t chunk, std::span<const float> features, std::size_t coeffs) {
    const std::size_t rows = features.size() / coeffs;
    double c0 = 0;
    for (std::size_t a = 0; a < rows; ++a) c0 += features[a];
    c0 /= static_cast<double>(rows);
    double before = 0;
    for (double m : means) before += m;
    const int code = chunk == 0 || c0 > before / static_cast<double>(means.size()) + margin ? 1 : 0;
    means.push_back(c0);
    codes.push_back(code);
    seen_at_decision.push_back(samples_seen);
    return code;
  }
};

using Net = fm::PaperLikeFreeMo<108, 16, 8, 8, 8, 16, 13, 4, 4, 4, 4, 4, 25, float>;

int main(int argc, char** argv) try {
  extension::Checks checks{"streaming_switch"};
  const auto data = extension::load_dataset(argc, argv);
  fm::Parameters<Net> model(Net{}, 1);
  fm::Trainer<Net> trainer(model, data, extension::small_run());
  extension::check_training(checks, trainer, model, data, 60);

  // The first clip's speech, pushed a tenth of a second at a time.
  const auto manifest = freemo::motion::load_manifest(argv[1]);
  freemo::audio::ReadOptions ro;
  ro.sample_rate = 16000;
  const freemo::audio::Audio speech = freemo::audio::read_audio(manifest.clips.front().audio, ro);
  const freemo::audio::Mfcc<float, double> mfcc(freemo::audio::MfccOptions::psf_paper());
  const freemo::Tensor<float> mean = freemo::motion::mean_frame(data);
  freemo::Tensor<float> initial = freemo::Tensor<float>::from_shape({25, Net::pose_dim});
  for (std::size_t t = 0; t < 25; ++t)
    for (std::size_t d = 0; d < Net::pose_dim; ++d) initial(t, d) = mean(d);
  fm::GenerateOptions opt;
  opt.samples = 2;
  opt.seed = 9;
  fm::StreamingGenerator<Net, LoudnessRiseSwitch> stream(model.net(), model.weights(), data.stats(), mfcc,
                                                         LoudnessRiseSwitch{}, initial, opt);
  std::vector<freemo::Tensor<float>> chunks;
  const std::size_t piece = 1600;
  for (std::size_t i = 0; i < speech.samples.size(); i += piece) {
    const std::size_t n = std::min(piece, speech.samples.size() - i);
    for (auto& c : stream.push(std::span<const float>(speech.samples.data() + i, n))) chunks.push_back(std::move(c));
  }
  for (auto& c : stream.finish()) chunks.push_back(std::move(c));

  const LoudnessRiseSwitch& d = stream.detector();
  const std::vector<int>& codes = d.codes;
  const std::size_t expected = (speech.samples.size() + 15999) / 16000;
  checks.expect(chunks.size() == expected && codes.size() == expected,
                "one chunk per second of speech: " + std::to_string(chunks.size()) + " of " + std::to_string(expected));
  bool causal = true;
  for (std::size_t s = 0; s + 1 < d.seen_at_decision.size(); ++s)
    causal = causal && d.seen_at_decision[s] >= (s + 1) * 16000 && d.seen_at_decision[s] <= (s + 1) * 16000 + 2 * piece;
  checks.expect(causal, "each chunk decided once its second of audio arrived, within two pushes");
  std::size_t ones = 0;
  for (int c : codes) ones += static_cast<std::size_t>(c);
  checks.expect(ones >= 1 && ones < codes.size(), "codes " + std::to_string(ones) + " x 1 and " +
                                                      std::to_string(codes.size() - ones) + " x 0");

  // The stream's motion equals offline generation with the codes it chose, bit for bit.
  const freemo::Tensor<float> features = mfcc.compute(speech.samples);
  const freemo::Tensor<float> offline =
      fm::generate(model.net(), model.weights(), data.stats(), features, 4, codes, initial, opt);
  bool same = offline.shape()[1] == chunks.size() * 25;
  for (std::size_t s = 0; same && s < chunks.size(); ++s)
    for (std::size_t b = 0; b < opt.samples; ++b)
      for (std::size_t i = 0; i < 25 * Net::pose_dim; ++i)
        same = same && chunks[s].data()[b * 25 * Net::pose_dim + i] ==
                           offline.data()[(b * chunks.size() + s) * 25 * Net::pose_dim + i];
  checks.expect(same, "streamed motion = offline generation with the detector's codes, bit for bit");
  extension::check_generation(checks, model, data);
  return checks.finish();
} catch (const std::exception& e) {
  std::fprintf(stderr, "extend_streaming_switch: %s\n", e.what());
  return 1;
}
