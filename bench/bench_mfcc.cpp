// MFCC front-end benchmarks on one thread: offline MFCC of a 20 s speech signal for each preset (psf_paper, psf_dev,
// kaldi; audio/mfcc_options.hpp), in the exact compute precision (C = double, what reproduces python_speech_features
// and Kaldi) and in the fast one (C = float), plus the prosody features (audio/prosody.hpp) for scale.
// bench/run_mfcc_benchmarks.py runs this program with the peers (bench/peer_mfcc.py: the numpy
// python_speech_features algorithm of tests/reference/psf_reference.py and torchaudio.compliance.kaldi.mfcc) and
// prints the comparison; docs/performance.md, section "MFCC front end", has the results.
//
// Counter "RTF": seconds of audio per second of CPU time (real-time factor; higher is faster).
// The signal is the project's fixture tests/fixtures/audio/speech_a.wav (real speech, 16 kHz) repeated to 20 s, the
// same signal the peer script builds. Output, workspace and input are allocated before the timed loop; the loop calls
// Mfcc::compute(samples, out, workspace), which allocates nothing.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <utility>
#include <span>
#include <string>
#include <vector>

#include "freemo/audio/audio_file.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/prosody.hpp"

namespace {

namespace fs = std::filesystem;
using namespace freemo::audio;

constexpr double signal_seconds = 20.0;

/// speech_a.wav at 16 kHz, repeated to signal_seconds.
const std::vector<float>& signal() {
  static const std::vector<float> x = [] {
    const fs::path fixture = fs::path(__FILE__).parent_path().parent_path() / "tests/fixtures/audio/speech_a.wav";
    const Audio a = read_audio(fixture);
    std::vector<float> out(static_cast<std::size_t>(signal_seconds * 16000));
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = a.samples[i % a.samples.size()];
    return out;
  }();
  return x;
}

void set_rtf(benchmark::State& state, std::size_t samples, double sample_rate) {
  state.counters["RTF"] = benchmark::Counter(static_cast<double>(samples) / sample_rate *
                                                 static_cast<double>(state.iterations()),
                                             benchmark::Counter::kIsRate);
  state.counters["audio_s"] = benchmark::Counter(static_cast<double>(samples) / sample_rate);
}

template <class C>
void BM_Mfcc(benchmark::State& state, MfccOptions (*preset)()) {
  const MfccOptions opt = preset();
  const Mfcc<float, C> mfcc(opt);
  const std::vector<float>& x = signal();
  const std::size_t frames = mfcc.num_frames(x.size());
  std::vector<float> out(frames * mfcc.num_coefficients());
  auto ws = mfcc.make_workspace();
  for (auto _ : state) {
    mfcc.compute(std::span<const float>(x), std::span<float>(out), ws);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_rtf(state, x.size(), opt.sample_rate);
  state.counters["frames"] = benchmark::Counter(static_cast<double>(frames));
}

MfccOptions kaldi16k() { return MfccOptions::kaldi(); }

void BM_Prosody(benchmark::State& state) {
  const ProsodyExtractor<float> pe;
  const std::vector<float>& x = signal();
  for (auto _ : state) {
    Prosody<float> p = pe.compute(std::span<const float>(x));
    benchmark::DoNotOptimize(p.log_energy.data());
  }
  set_rtf(state, x.size(), 16000);
}

}  // namespace

int main(int argc, char** argv) {
  // Names: Mfcc/<preset>/<exact|fast>, Prosody.
  const std::pair<const char*, MfccOptions (*)()> presets[] = {
      {"psf_paper", &MfccOptions::psf_paper}, {"psf_dev", &MfccOptions::psf_dev}, {"kaldi", &kaldi16k}};
  for (const auto& [name, preset] : presets) {
    benchmark::RegisterBenchmark((std::string("Mfcc/") + name + "/exact").c_str(), BM_Mfcc<double>, preset)
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("Mfcc/") + name + "/fast").c_str(), BM_Mfcc<float>, preset)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("Prosody", BM_Prosody)->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
