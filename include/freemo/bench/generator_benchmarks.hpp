// Micro-benchmarks of any composed FreeMo model with Google Benchmark (CMake target freemo::bench; a program of one's
// own: freemo_add_generator_benchmark(target source), docs/benchmarking.md). One call
//
//   freemo::bench::register_generator<Net>("mine", sizes);
//
// registers for the model type Net (a FreeMo<...> composition, PaperFreeMo, SmallFreeMo, a policy of one's own in
// its slot) the cases of bench/bench_model.cpp, named <model>/<case>:
//
//   mine/Generate/<trans|zero>/B<b>      one generation step (FreeMo::predict) of b sequences, each b of
//                                        sizes.generate (default 1 and 64): the encoder on the previous chunk, z from
//                                        the prior (trans) or zero + G_r(audio) (zero), the decoder's T frames (1 s
//                                        of motion at 25 fps); Dropout off
//   mine/Stream/B1                       one step of streaming generation (model::StreamingGenerator): 1 s of audio
//                                        pushed, its features computed as it streams in, the chunk it completes
//                                        generated; the switch codes alternate 1, 0, 1, ...
//   mine/Objective/<trans|zero>/B<b>     the training objective of b windows (sizes.train_batch, default 64) with its
//                                        backward (parameter gradients; training mode)
//   mine/TrainStep/B<b>+<b>/threads:<n>  one step of model::Trainer on b + b windows with n threads, each n of
//                                        sizes.threads (default 1 and 2): zero the gradients, both objectives, their
//                                        sum, clip_grad_norm, one optimiser step; one shard per mode (the c = 1 and
//                                        c = 0 batches in parallel at n = 2); wall time
//
// Counters of every case: GFLOP/s and FLOP_per_call, the model's own layers' nominal forward FLOPs (nn/flops.hpp),
// counted by an nn::FlopCounter around the case's warm-up call (a case with a backward counts 3 x its forward, as
// bench_model and the layer benchmarks do); RTF, seconds of motion per second (generated, or for training the
// windows' target chunks, b x T / fps per mode); parameters and param_bytes (the parameters in the model's scalar
// type); generation also frames/s and weight_bytes (the weights one step reads in its product precision: 4 or 2
// bytes per parameter, the batch-1 roofline's bytes); a bf16 training case also fp32_FLOP_per_call, the FLOPs of
// the forwards it keeps in fp32 (model/fp32_parts.hpp), which a roofline counts at the fp32 peak.
//
// Steady state, as bench_model: each model is made (seeded) once and shared by its cases; each case makes its inputs,
// outputs, workspaces (and its Trainer) once, and one untimed warm-up call sizes them, before the first repetition;
// the timed loop only calls the model. What a call allocates inside the kit's own functions is part of its cost. One
// model is held at a time (the one whose case runs), so a program may register many paper-sized models.
//
// Peaks for a roofline or a fraction of the machine: register_gemm_peak (Peak/GEMM/<precision>: a 1024^3 product in
// Eigen's kernel, or the kit's bf16 kernel) and register_read_bandwidth (Peak/ReadBandwidth). run(argc, argv) is the
// program's main: the context (Eigen's version, SIMD and threads, bf16), Google Benchmark's flags, every case.
#pragma once

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <typeinfo>
#include <utility>
#include <vector>

#include "freemo/audio/align.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/audio/mfcc_options.hpp"
#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/model/freemo.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/train.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/motion/normalize.hpp"
#include "freemo/nn/bf16_gemm.hpp"
#include "freemo/nn/fp32_gemm.hpp"
#include "freemo/nn/flops.hpp"
#include "freemo/nn/precision.hpp"

namespace freemo::bench {

/// The cases one register_generator call makes and their sizes.
struct Sizes {
  std::vector<std::size_t> generate{1, 64};  ///< batches of the Generate cases (each in both modes)
  bool stream = true;                        ///< the Stream/B1 case
  bool objective = true;                     ///< the Objective cases (both modes) at train_batch
  std::size_t train_batch = 64;              ///< windows of each mode in Objective and TrainStep
  std::vector<std::size_t> threads{1, 2};    ///< the Trainer's thread counts of the TrainStep cases (none: no case)
  std::size_t steps = 0;                     ///< T, frames per chunk; 0: the rhythm generator's `steps`, else 25
  double fps = 25;                           ///< motion frames per second (RTF, the features' rows per chunk)
  /// The model's audio features (their rows per second fix the audio chunk, their coefficients must be the model's
  /// audio_dim); unset: audio::MfccOptions::psf_paper(), or psf_dev() for a model of 64 coefficients.
  std::optional<audio::MfccOptions> features;
  nn::Precision precision = nn::Precision::fp32;  ///< of the layers' matrix products (nn/precision.hpp)
  std::uint64_t seed = 1;                         ///< the model's initialisation
};

namespace detail {

template <class Net>
using rhythm_generator_t = std::remove_cvref_t<decltype(std::declval<const Net&>().rhythm.generator)>;

/// T of the model's cases.
template <class Net>
std::size_t steps_of(const Sizes& s) {
  if (s.steps) return s.steps;
  if constexpr (requires { rhythm_generator_t<Net>::steps; })
    return static_cast<std::size_t>(rhythm_generator_t<Net>::steps);
  else
    return 25;
}

template <class Net>
audio::MfccOptions features_of(const Sizes& s) {
  if (s.features) return *s.features;
  if (Net::audio_dim == 64) return audio::MfccOptions::psf_dev();
  audio::MfccOptions o = audio::MfccOptions::psf_paper();
  if (Net::audio_dim != o.num_coefficients) {
    o.name = "custom";
    o.num_coefficients = Net::audio_dim;
    if (o.num_filters < Net::audio_dim) o.num_filters = Net::audio_dim;
  }
  return o;
}

/// Feature rows of one chunk: T frames at the features' rows per frame.
template <class Net>
std::size_t audio_rows_of(const Sizes& s) {
  return steps_of<Net>(s) * audio::feature_frames_per_motion_frame(features_of<Net>(s), s.fps);
}

template <class T>
Tensor<T> random_tensor(const Shape& shape, std::uint64_t seed, double scale = 1.0) {
  Tensor<T> t = Tensor<T>::from_shape(shape);
  Rng rng(seed);
  for (auto& v : t) v = static_cast<T>(scale * rng.normal());
  return t;
}

template <class Net>
model::Window<typename Net::scalar_type> random_window(const Sizes& s, std::size_t batch, std::uint64_t seed) {
  using T = typename Net::scalar_type;
  const std::size_t steps = steps_of<Net>(s);
  model::Window<T> w;
  w.history = random_tensor<T>({batch, Net::pose_dim, steps}, seed);
  w.future = random_tensor<T>({batch, Net::pose_dim, steps}, seed + 1);
  w.audio = random_tensor<T>({batch, Net::audio_dim, audio_rows_of<Net>(s)}, seed + 2, 10.0);
  return w;  // confidence: all ones; noise: drawn from the call's seed
}

/// The model of the cases that run now, and the state of the one case that runs now (its inputs, workspaces, its
/// FLOP count): the next case of the same model replaces the case state, a case of another model the model.
template <class Net>
struct HeldModel {
  explicit HeldModel(std::uint64_t seed) : model(Net{}, seed) {}
  model::Parameters<Net> model;
  std::string case_name;
  std::shared_ptr<void> case_state;
};

struct Slot {
  std::string key;
  std::shared_ptr<void> held;
};
inline Slot& slot() {
  static Slot s;
  return s;
}

template <class Net>
HeldModel<Net>& held_model(const std::string& name, std::uint64_t seed) {
  Slot& s = slot();
  const std::string key = name + "\n" + typeid(Net).name();
  if (s.key != key || !s.held) {
    s.held.reset();  // the previous model's memory goes first
    s.key.clear();
    s.held = std::make_shared<HeldModel<Net>>(seed);
    s.key = key;
  }
  return *static_cast<HeldModel<Net>*>(s.held.get());
}

/// The state of case `name` of the held model; `fresh` says it was just made (set it up and warm up).
template <class C, class Net>
C& case_state(HeldModel<Net>& h, const std::string& name, bool& fresh) {
  fresh = h.case_name != name || !h.case_state;
  if (fresh) {
    h.case_state.reset();
    h.case_name.clear();
    h.case_state = std::make_shared<C>();
    h.case_name = name;
  }
  return *static_cast<C*>(h.case_state.get());
}

/// What the counters of one case are made of, per call.
struct PerCall {
  double flops = 0;           ///< nominal FLOPs (flops.hpp)
  double fp32_flops = 0;      ///< of a bf16 case: those run with fp32 products (model/fp32_parts.hpp)
  double motion_seconds = 0;  ///< seconds of motion generated or trained on
  double frames = 0;          ///< motion frames generated (generation only)
  double parameters = 0;
  double param_bytes = 0;
  double weight_bytes = 0;  ///< generation only
};

inline void set_counters(benchmark::State& state, const PerCall& c) {
  using benchmark::Counter;
  const auto it = static_cast<double>(state.iterations());
  state.counters["GFLOP/s"] = Counter(c.flops * it * 1e-9, Counter::kIsRate);
  state.counters["FLOP_per_call"] = Counter(c.flops);
  if (c.fp32_flops > 0) state.counters["fp32_FLOP_per_call"] = Counter(c.fp32_flops);
  if (c.motion_seconds > 0) state.counters["RTF"] = Counter(c.motion_seconds * it, Counter::kIsRate);
  if (c.frames > 0) state.counters["frames/s"] = Counter(c.frames * it, Counter::kIsRate);
  state.counters["parameters"] = Counter(c.parameters);
  state.counters["param_bytes"] = Counter(c.param_bytes);
  if (c.weight_bytes > 0) state.counters["weight_bytes"] = Counter(c.weight_bytes);
}

template <class Net>
PerCall per_call(double flops, double motion_seconds, double fp32_flops = 0) {
  PerCall c;
  c.flops = flops;
  c.fp32_flops = fp32_flops;
  c.motion_seconds = motion_seconds;
  c.parameters = static_cast<double>(Net::parameter_count);
  c.param_bytes = c.parameters * static_cast<double>(sizeof(typename Net::scalar_type));
  return c;
}

/// Runs `body`; an exception (a model that does not fit the case's sizes, bf16 on a CPU without it) skips the case
/// with its message instead of ending the program.
template <class F>
void guarded(benchmark::State& state, F&& body) {
  try {
    body();
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
  }
}

// ---- the cases ----------------------------------------------------------------------------------------------------

template <class Net>
struct GenerateState {
  using T = typename Net::scalar_type;
  Tensor<T> previous, audio, motion;
  typename Net::Workspace ws;
  nn::Bf16WeightCache weights_bf16;  // as model::Generator keeps one in bf16
  double flops = 0;
};

template <class Net>
void generate_case(benchmark::State& state, const std::string& model_name, const std::string& case_name,
                   const Sizes& s, model::Mode mode, std::size_t batch) {
  using T = typename Net::scalar_type;
  guarded(state, [&] {
    auto& h = held_model<Net>(model_name, s.seed);
    bool fresh = false;
    auto& c = case_state<GenerateState<Net>>(h, case_name, fresh);
    const nn::ProductPrecision scope(s.precision);
    const nn::UseBf16WeightCache cached(s.precision == nn::Precision::bf16 ? &c.weights_bf16 : nullptr);
    const std::size_t steps = steps_of<Net>(s);
    Rng rng(7);
    if (fresh) {  // inputs and the warm-up, which counts the FLOPs
      c.previous = random_tensor<T>({batch, Net::pose_dim, steps}, 11);
      c.audio = random_tensor<T>({batch, Net::audio_dim, audio_rows_of<Net>(s)}, 12, 10.0);
      const nn::FlopCounter counter;
      h.model.net().predict(h.model.weights(), mode, c.previous, c.audio, steps, rng, c.motion, c.ws);
      c.flops = static_cast<double>(counter.flops());
    }
    for (auto _ : state) {
      h.model.net().predict(h.model.weights(), mode, c.previous, c.audio, steps, rng, c.motion, c.ws);
      benchmark::DoNotOptimize(c.motion.data());
      benchmark::ClobberMemory();
    }
    const double b = static_cast<double>(batch), frames = b * static_cast<double>(steps);
    PerCall pc = per_call<Net>(c.flops, frames / s.fps);
    pc.frames = frames;
    pc.weight_bytes = static_cast<double>(Net::parameter_count) * (s.precision == nn::Precision::bf16 ? 2.0 : 4.0);
    set_counters(state, pc);
  });
}

/// The streaming case's switch codes: 1, 0, 1, 0, ... (a decision per chunk from nothing; no chunk limit).
struct AlternatingCodes {
  void observe(std::span<const float>) {}
  template <class T>
  int decide(std::size_t chunk, std::span<const T>, std::size_t) const {
    return chunk % 2 == 0 ? 1 : 0;
  }
};

template <class Net>
struct StreamState {
  using T = typename Net::scalar_type;
  motion::NormStats<T> stats;
  std::unique_ptr<audio::Mfcc<T, double>> features;
  std::unique_ptr<model::StreamingGenerator<Net, AlternatingCodes, audio::Mfcc<T, double>>> generator;
  std::vector<float> second;  // 1 s of audio, pushed at every call
  double flops = 0;
};

template <class Net>
void stream_case(benchmark::State& state, const std::string& model_name, const std::string& case_name,
                 const Sizes& s) {
  using T = typename Net::scalar_type;
  guarded(state, [&] {
    auto& h = held_model<Net>(model_name, s.seed);
    bool fresh = false;
    auto& c = case_state<StreamState<Net>>(h, case_name, fresh);
    if (fresh) {
      const std::size_t D = Net::pose_dim, steps = steps_of<Net>(s);
      c.stats.mean = Tensor<T>::from_shape({D});
      c.stats.mean.fill(T(0));
      c.stats.stddev = Tensor<T>::from_shape({D});
      c.stats.stddev.fill(T(1));
      c.features = std::make_unique<audio::Mfcc<T, double>>(features_of<Net>(s));
      model::GenerateOptions o;
      o.samples = 1;
      o.seed = 7;
      o.frames_per_chunk = steps;
      o.fps = s.fps;
      o.precision = s.precision;
      c.generator = std::make_unique<model::StreamingGenerator<Net, AlternatingCodes, audio::Mfcc<T, double>>>(
          h.model.net(), h.model.weights(), c.stats, *c.features, AlternatingCodes{},
          random_tensor<T>({steps, D}, 13, 0.5), o);
      Rng rng(14);
      c.second.resize(static_cast<std::size_t>(c.features->sample_rate()));
      for (auto& v : c.second) v = static_cast<float>(std::clamp(0.1 * rng.normal(), -1.0, 1.0));
      c.generator->push(c.second);  // the first second: its features lag a few rows behind, no chunk yet
      const nn::FlopCounter counter;  // two chunks, one of each code: the mean per chunk
      for (int i = 0; i < 2; ++i)
        if (c.generator->push(c.second).size() != 1)
          throw value_error("Stream: one second of audio did not make one chunk (the features' rows per second and "
                            "the model's frames per chunk must make a 1 s chunk)");
      c.flops = static_cast<double>(counter.flops()) / 2;
    }
    for (auto _ : state) {
      auto out = c.generator->push(c.second);
      benchmark::DoNotOptimize(out.data());
      benchmark::ClobberMemory();
    }
    const double frames = static_cast<double>(steps_of<Net>(s));
    PerCall pc = per_call<Net>(c.flops, frames / s.fps);
    pc.frames = frames;
    pc.weight_bytes = static_cast<double>(Net::parameter_count) * (s.precision == nn::Precision::bf16 ? 2.0 : 4.0);
    set_counters(state, pc);
  });
}

inline constexpr std::uint64_t loss_step = 1000;  // the annealed loss weights' step (any value costs the same)

/// Of a bf16 training case's FLOPs (3 x the forward's), those with fp32 products: the forwards its Window keeps in
/// fp32 (model/fp32_parts.hpp; the backward products are all bf16). 0 for an fp32 case.
inline double fp32_flops_of(const Sizes& s, const nn::FlopCounter& forward) {
  return s.precision == nn::Precision::bf16 ? static_cast<double>(forward.fp32_flops()) : 0.0;
}

template <class Net>
struct ObjectiveState {
  using T = typename Net::scalar_type;
  model::Window<T> window;
  model::Outputs<T> out;
  typename Net::Workspace ws;
  double flops = 0, fp32_flops = 0;
};

template <class Net>
void objective_case(benchmark::State& state, const std::string& model_name, const std::string& case_name,
                    const Sizes& s, model::Mode mode) {
  guarded(state, [&] {
    auto& h = held_model<Net>(model_name, s.seed);
    bool fresh = false;
    auto& c = case_state<ObjectiveState<Net>>(h, case_name, fresh);
    const nn::ProductPrecision scope(s.precision);
    const model::LossOptions opt = model::paper_loss_options();
    const nn::Context ctx{true, 99};
    if (fresh) {
      c.window = random_window<Net>(s, s.train_batch, mode == model::Mode::trans ? 21 : 31);
      const nn::FlopCounter counter;  // the forward's layers (the backward adds nothing)
      h.model.train_objective(ctx, mode, c.window, opt, loss_step, c.out, c.ws);
      c.flops = 3.0 * static_cast<double>(counter.flops());
      c.fp32_flops = fp32_flops_of(s, counter);
    }
    for (auto _ : state) {
      h.model.train_objective(ctx, mode, c.window, opt, loss_step, c.out, c.ws);  // gradients accumulate
      benchmark::DoNotOptimize(h.model.gradients().data());
      benchmark::ClobberMemory();
    }
    set_counters(state, per_call<Net>(c.flops, static_cast<double>(s.train_batch * steps_of<Net>(s)) / s.fps,
                                      c.fp32_flops));
  });
}

/// A one-clip dataset gives a Trainer its shapes and statistics (the batches are given to step()).
template <class Net>
motion::Dataset<typename Net::scalar_type> shape_dataset(const Sizes& s) {
  using T = typename Net::scalar_type;
  const audio::MfccOptions features = features_of<Net>(s);
  const std::size_t steps = steps_of<Net>(s), frames = 4 * steps + 20;
  motion::Clip<T> c;
  c.name = "bench";
  c.frames = random_tensor<T>({frames, Net::pose_dim}, 41);
  c.confidence = Tensor<T>::from_shape({frames, Net::pose_dim});
  c.confidence.fill(T(1));
  c.features = random_tensor<T>({frames * audio::feature_frames_per_motion_frame(features, s.fps), Net::audio_dim},
                                42, 10.0);
  motion::DatasetOptions o;
  o.window = steps;
  o.fps = s.fps;
  o.features = features;
  std::vector<motion::Clip<T>> clips{c};
  return motion::Dataset<T>::from_clips(std::move(clips), o);
}

template <class T>
motion::Batch<T> as_batch(const model::Window<T>& w) {
  motion::Batch<T> b;
  b.pre_poses = w.history;
  b.poses = w.future;
  b.conf = Tensor<T>::from_shape(shape_of(w.future));
  b.conf.fill(T(1));
  b.pre_conf = b.conf;
  b.audio = w.audio;
  b.labels.assign(w.history.shape()[0], 1);
  return b;
}

template <class Net>
struct TrainStepState {
  using T = typename Net::scalar_type;
  std::optional<motion::Dataset<T>> data;
  std::unique_ptr<model::Trainer<Net>> trainer;
  motion::Batch<T> trans, zero;
  double flops = 0, fp32_flops = 0;
};

template <class Net>
void train_step_case(benchmark::State& state, const std::string& model_name, const std::string& case_name,
                     const Sizes& s, std::size_t threads, std::size_t shards) {
  guarded(state, [&] {
    auto& h = held_model<Net>(model_name, s.seed);
    bool fresh = false;
    auto& c = case_state<TrainStepState<Net>>(h, case_name, fresh);
    if (fresh) {
      c.data.emplace(shape_dataset<Net>(s));
      model::TrainOptions o;
      o.batch = s.train_batch;
      o.threads = threads;
      o.shards = shards;
      o.precision = s.precision;
      c.trainer = std::make_unique<model::Trainer<Net>>(h.model, *c.data, o);
      c.trans = as_batch(random_window<Net>(s, s.train_batch, 21));
      c.zero = as_batch(random_window<Net>(s, s.train_batch, 31));
      const nn::FlopCounter counter;  // both modes' forwards, on every thread of the step
      c.trainer->step(c.trans, c.zero);
      c.flops = 3.0 * static_cast<double>(counter.flops());
      c.fp32_flops = fp32_flops_of(s, counter);
    }
    for (auto _ : state) {
      const model::StepReport r = c.trainer->step(c.trans, c.zero);
      benchmark::DoNotOptimize(r.total);
      benchmark::ClobberMemory();
    }
    set_counters(state, per_call<Net>(c.flops, 2.0 * static_cast<double>(s.train_batch * steps_of<Net>(s)) / s.fps,
                                      c.fp32_flops));
  });
}

inline const char* mode_name(model::Mode m) { return m == model::Mode::trans ? "trans" : "zero"; }

inline void check_model_name(const std::string& name) {
  if (name.empty() || name.find_first_of("/ \t\n") != std::string::npos)
    throw value_error("freemo::bench: a model name must be non-empty without '/' or spaces (it starts the case "
                      "names), not '" + name + "'");
}

}  // namespace detail

// ---- one case at a time, named by the caller (bench_model keeps its own names) ------------------------------------
// `model_name` names the model the case runs on: cases of the same name and type share one model.

/// One generation step of `batch` sequences in `mode`.
template <class Net>
benchmark::internal::Benchmark* register_generate(const std::string& model_name, const std::string& case_name,
                                                  const Sizes& sizes, model::Mode mode, std::size_t batch) {
  return benchmark::RegisterBenchmark(case_name.c_str(),
                                      [=](benchmark::State& st) {
                                        detail::generate_case<Net>(st, model_name, case_name, sizes, mode, batch);
                                      })
      ->Unit(benchmark::kMillisecond);
}

/// One step of streaming generation (1 s of audio in, one chunk out).
template <class Net>
benchmark::internal::Benchmark* register_stream(const std::string& model_name, const std::string& case_name,
                                                const Sizes& sizes) {
  return benchmark::RegisterBenchmark(
             case_name.c_str(),
             [=](benchmark::State& st) { detail::stream_case<Net>(st, model_name, case_name, sizes); })
      ->Unit(benchmark::kMillisecond);
}

/// The objective of sizes.train_batch windows of `mode` with its backward.
template <class Net>
benchmark::internal::Benchmark* register_objective(const std::string& model_name, const std::string& case_name,
                                                   const Sizes& sizes, model::Mode mode) {
  return benchmark::RegisterBenchmark(
             case_name.c_str(),
             [=](benchmark::State& st) { detail::objective_case<Net>(st, model_name, case_name, sizes, mode); })
      ->Unit(benchmark::kMillisecond);
}

/// One Trainer step on sizes.train_batch + sizes.train_batch windows with `threads` threads (wall time), each mode's
/// batch cut into `shards` row ranges (TrainOptions::shards; at two threads and two shards each thread runs half of
/// both modes' batches, so the two modes' different costs no longer leave one thread waiting).
template <class Net>
benchmark::internal::Benchmark* register_train_step(const std::string& model_name, const std::string& case_name,
                                                    const Sizes& sizes, std::size_t threads, std::size_t shards = 1) {
  if (shards == 0) throw value_error("freemo::bench: register_train_step needs at least one shard");
  return benchmark::RegisterBenchmark(case_name.c_str(),
                                      [=](benchmark::State& st) {
                                        detail::train_step_case<Net>(st, model_name, case_name, sizes, threads,
                                                                     shards);
                                      })
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
}

/// The model `model_name` of type Net the cases share (made now when another one is held): for a case of one's own
/// next to the registered ones. Valid until a case of another model runs.
template <class Net>
model::Parameters<Net>& shared_model(const std::string& model_name, std::uint64_t seed = 1) {
  return detail::held_model<Net>(model_name, seed).model;
}

// ---- the one call -------------------------------------------------------------------------------------------------

/// Registers every case of the model type Net under `name` (see the top of this header).
template <class Net>
void register_generator(const std::string& name, const Sizes& sizes = {}) {
  detail::check_model_name(name);
  for (const std::size_t b : sizes.generate)
    for (const model::Mode m : {model::Mode::trans, model::Mode::zero})
      register_generate<Net>(name, name + "/Generate/" + detail::mode_name(m) + "/B" + std::to_string(b), sizes, m,
                             b);
  if (sizes.stream) register_stream<Net>(name, name + "/Stream/B1", sizes);
  const std::string tb = std::to_string(sizes.train_batch);
  if (sizes.objective)
    for (const model::Mode m : {model::Mode::trans, model::Mode::zero})
      register_objective<Net>(name, name + "/Objective/" + detail::mode_name(m) + "/B" + tb, sizes, m);
  for (const std::size_t t : sizes.threads)
    register_train_step<Net>(name, name + "/TrainStep/B" + tb + "+" + tb + "/threads:" + std::to_string(t), sizes, t);
  std::string type = "a model";
  if constexpr (requires { { Net::type_name() } -> std::convertible_to<std::string>; }) type = Net::type_name();
  benchmark::AddCustomContext("model " + name, type + " (" + std::to_string(Net::parameter_count) + " parameters, " +
                                                   nn::precision_name(sizes.precision) + " products)");
}

// ---- this machine's peaks -----------------------------------------------------------------------------------------

/// Peak/GEMM/<precision>: a (1024 x 1024) x (1024 x 1024) product by the kernel the layers' products run, on operands
/// packed beforehand: the kit's fp32 kernel in fp32 (Eigen's, its packing included, on a CPU without AVX-512), the
/// kit's bf16 kernel in bf16. The case's label names the kernel.
inline benchmark::internal::Benchmark* register_gemm_peak(nn::Precision precision) {
  const std::string name = std::string("Peak/GEMM/") + nn::precision_name(precision);
  return benchmark::RegisterBenchmark(name.c_str(), [precision](benchmark::State& state) {
           constexpr std::size_t n = 1024;
           namespace bf = nn::detail::bf16;
           using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
           const auto N = static_cast<Eigen::Index>(n);
           const Mat a = Mat::Random(N, N), b = Mat::Random(N, N);
           Mat c(N, N);
           namespace f32 = nn::detail::f32;
           bf::Buffer a16;
           bf::PanelBuffer b16;
           f32::Buffer a32, b32;
           const bool own_fp32 = precision == nn::Precision::fp32 && f32::fp32_kernel_supported();
           if (precision == nn::Precision::bf16) {  // the kernel alone: operands converted once, outside the timing
             if (!nn::bf16_supported()) {
               state.SkipWithError("bf16 products need AVX512_BF16");
               return;
             }
             bf::pack_rows_operand(a.data(), n, true, n, n, a16);
             bf::pack_panel_operand(b.data(), n, false, n, n, b16);
           } else if (own_fp32) {  // the kit's fp32 kernel alone, as for bf16
             f32::pack_rows_operand(a.data(), n, true, n, n, a32);
             f32::pack_panel_operand(b.data(), n, false, n, n, b32);
           }
           state.SetLabel(precision == nn::Precision::bf16 ? "kit bf16 kernel"
                          : own_fp32                         ? "kit fp32 kernel"
                                                             : "Eigen");
           for (auto _ : state) {
             if (precision == nn::Precision::bf16)
               bf::gemm_packed(n, n, bf::padded_depth(n), a16.data(), b16.data(), c.data(), n, false);
             else if (own_fp32)
               f32::gemm_packed(n, n, n, a32.data(), b32.data(), c.data(), n, false);
             else
               c.noalias() = a * b;
             benchmark::DoNotOptimize(c.data());
             benchmark::ClobberMemory();
           }
           const double flops = 2.0 * static_cast<double>(n * n * n);
           const auto it = static_cast<double>(state.iterations());
           state.counters["GFLOP/s"] = benchmark::Counter(flops * it * 1e-9, benchmark::Counter::kIsRate);
           state.counters["FLOP_per_call"] = benchmark::Counter(flops);
         })
      ->Unit(benchmark::kMillisecond);
}

/// Peak/ReadBandwidth: a sum over 512 MiB of float (counter bytes/s).
inline benchmark::internal::Benchmark* register_read_bandwidth() {
  return benchmark::RegisterBenchmark("Peak/ReadBandwidth", [](benchmark::State& state) {
           const std::size_t n = (std::size_t{512} << 20) / sizeof(float);
           std::vector<float> data(n, 1.0f);
           for (auto _ : state) {
             const Eigen::Map<const Eigen::ArrayXf> m(data.data(), static_cast<Eigen::Index>(n));
             float sum = m.sum();
             benchmark::DoNotOptimize(sum);
           }
           state.counters["bytes/s"] = benchmark::Counter(
               static_cast<double>(n * sizeof(float)) * static_cast<double>(state.iterations()),
               benchmark::Counter::kIsRate);
         })
      ->Unit(benchmark::kMillisecond);
}

/// The context every report carries: Eigen's version, SIMD and threads, and whether bf16 products run here.
inline void add_context() {
  benchmark::AddCustomContext("eigen_version", std::to_string(EIGEN_WORLD_VERSION) + "." +
                                                   std::to_string(EIGEN_MAJOR_VERSION) + "." +
                                                   std::to_string(EIGEN_MINOR_VERSION));
  benchmark::AddCustomContext("eigen_simd", Eigen::SimdInstructionSetsInUse());
  benchmark::AddCustomContext("eigen_threads", std::to_string(Eigen::nbThreads()));
  benchmark::AddCustomContext("bf16", nn::bf16_supported() ? "AVX512_BF16 (bf16 products available)"
                                                           : "not on this CPU (fp32 products only)");
}

/// The program's main after the registrations: add_context(), Google Benchmark's flags (--benchmark_filter, ...),
/// every selected case; 1 for an unknown flag.
inline int run(int argc, char** argv) {
  add_context();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  detail::slot() = {};  // the last model's memory
  return 0;
}

}  // namespace freemo::bench
