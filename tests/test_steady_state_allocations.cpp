// The steady state of generation and training allocates nothing on the heap: after a first call has sized the
// workspaces (two for a training step, whose output gradients alternate between two sets of buffers), each further
// generation chunk (model::Generator::next(audio, code, out)), each objective with its backward, clip and Adam step,
// each model::Trainer step (one or two shards, one or two threads), and each push of audio to a
// model::StreamingGenerator that hands its chunks to a callback makes no allocation at all: not through
// operator new, and not through malloc (Eigen's own GEMM packing buffers would come from there). Counted by replacing
// the C allocator of this program (glibc's malloc family, forwarded to glibc's own), or, under AddressSanitizer, by
// its allocation hooks; a program of its own, in no test group.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "freemo/audio/align.hpp"
#include "freemo/audio/mfcc.hpp"
#include "freemo/motion/dataset.hpp"
#include "freemo/model/generate.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/model/train.hpp"
#include "freemo/nn/precision.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/clip.hpp"

namespace {
std::atomic<long> allocations{0};
std::vector<int>* kept = nullptr;
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// The sanitizer runtime's allocation hooks (its allocator_interface.h, which GCC 12 does not install).
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void on_malloc(const volatile void*, std::size_t) { ++allocations; }
void on_free(const volatile void*) {}
const bool hooks_installed = (__sanitizer_install_malloc_and_free_hooks(on_malloc, on_free), true);
}  // namespace
#else
// glibc's own entry points: every allocation of the program (operator new included: libstdc++'s calls malloc)
// passes through the replacements below and is counted.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  ++allocations;
  return __libc_malloc(n);
}
void* calloc(std::size_t count, std::size_t n) {
  ++allocations;
  return __libc_calloc(count, n);
}
void* realloc(void* p, std::size_t n) {
  ++allocations;
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) {
  ++allocations;
  return __libc_memalign(alignment, n);
}
void* memalign(std::size_t alignment, std::size_t n) {
  ++allocations;
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** p, std::size_t alignment, std::size_t n) noexcept {
  ++allocations;
  *p = __libc_memalign(alignment, n);
  return *p ? 0 : 12;  // ENOMEM
}
void free(void* p) { __libc_free(p); }
}
namespace {
const bool hooks_installed = true;
}  // namespace
#endif

namespace {
using namespace freemo;

// Under the sanitizers (about 20 times slower) fewer and smaller steps are counted: the same paths run.
#if defined(__SANITIZE_ADDRESS__)
constexpr int kCountedSteps = 1;
constexpr std::size_t kTrainBatch = 8;
#else
constexpr int kCountedSteps = 3;
constexpr std::size_t kTrainBatch = 16;
#endif

// ---- inputs: random windows and a one-clip dataset of the model's sizes -------------------------------------------
constexpr std::size_t kSteps = 25, kFps = 25;

template <class Net>
audio::MfccOptions features_of() {
  return Net::audio_dim == 64 ? audio::MfccOptions::psf_dev() : audio::MfccOptions::psf_paper();
}

Tensor<float> random_tensor(const Shape& shape, std::uint64_t seed, double scale = 1.0) {
  Tensor<float> t = Tensor<float>::from_shape(shape);
  Rng rng(seed);
  for (auto& v : t) v = static_cast<float>(scale * rng.normal());
  return t;
}

template <class Net>
model::Window<float> random_window(std::size_t batch, std::uint64_t seed) {
  static_assert(Net::audio_dim == 13 || Net::audio_dim == 64, "a preset's features: psf_paper or psf_dev");
  const std::size_t rows = kSteps * audio::feature_frames_per_motion_frame(features_of<Net>(), kFps);
  model::Window<float> w;
  w.history = random_tensor({batch, Net::pose_dim, kSteps}, seed);
  w.future = random_tensor({batch, Net::pose_dim, kSteps}, seed + 1);
  w.audio = random_tensor({batch, Net::audio_dim, rows}, seed + 2, 10.0);
  return w;  // confidence: all ones; noise: drawn from the call's seed
}

motion::Batch<float> as_batch(const model::Window<float>& w) {
  motion::Batch<float> b;
  b.pre_poses = w.history;
  b.poses = w.future;
  b.conf = Tensor<float>::from_shape(shape_of(w.future));
  b.conf.fill(1.0f);
  b.pre_conf = b.conf;
  b.audio = w.audio;
  b.labels.assign(w.history.shape()[0], 1);
  return b;
}

template <class Net>
motion::Dataset<float> one_clip_dataset(std::size_t frames) {
  const audio::MfccOptions features = features_of<Net>();
  motion::Clip<float> c;
  c.name = "random";
  // the left hand (points 12-32, x at 2p) 4 units to the right for 37 frames, then back: windows of both labels
  // (motion/auto_label.hpp's distance, angle, offset and position cues vote for a switch across the move)
  static_assert(Net::pose_dim == 108, "the 54-point layout");
  c.frames = random_tensor({frames, Net::pose_dim}, 41, 0.05);
  for (std::size_t t = 0; t < frames; ++t)
    for (std::size_t p = 12; p <= 32; ++p) c.frames.data()[t * Net::pose_dim + 2 * p] += (t / 37) % 2 ? 4.0f : 0.0f;
  c.confidence = Tensor<float>::from_shape({frames, Net::pose_dim});
  c.confidence.fill(1.0f);
  c.features = random_tensor({frames * audio::feature_frames_per_motion_frame(features, kFps), Net::audio_dim}, 42,
                             10.0);
  motion::DatasetOptions o;
  o.window = kSteps;
  o.fps = kFps;
  o.features = features;
  std::vector<motion::Clip<float>> clips{c};
  return motion::Dataset<float>::from_clips(std::move(clips), o);
}

/// A seeded model with constant statistics and initial pose, and generation options for `batch` samples.
template <class Net>
struct GenerationSetup {
  explicit GenerationSetup(std::size_t batch) : params(std::make_unique<model::Parameters<Net>>(Net{}, 3)) {
    stats.mean = Tensor<float>::from_shape({Net::pose_dim});
    stats.mean.fill(0.1f);
    stats.stddev = Tensor<float>::from_shape({Net::pose_dim});
    stats.stddev.fill(2.0f);
    initial = Tensor<float>::from_shape({25, Net::pose_dim});
    initial.fill(0.3f);
    options.samples = batch;
    options.seed = 5;
  }
  std::unique_ptr<model::Parameters<Net>> params;
  motion::NormStats<float> stats;
  Tensor<float> initial;
  model::GenerateOptions options;
};

/// Allocations of each chunk after a first one at c = 0, for the chunks of `codes`.
template <class Net>
std::vector<long> generation_allocations(std::size_t batch, nn::Precision precision, std::vector<int> codes) {
  GenerationSetup<Net> setup(batch);
  auto& [params, stats, initial, options] = setup;
  options.precision = precision;
  model::Generator<Net> g(params->net(), params->weights(), stats, initial, options);
  Tensor<float> audio = Tensor<float>::from_shape({batch, Net::audio_dim, 100});
  for (std::size_t i = 0; i < audio.size(); ++i) audio.data()[i] = static_cast<float>(i % 17) * 0.1f - 0.8f;
  Tensor<float> out;
  g.next(audio, 0, out);  // sizes the workspace and `out`
  std::vector<long> counts;
  for (int code : codes) {
    const long before = allocations.load();
    g.next(audio, code, out);
    counts.push_back(allocations.load() - before);
  }
  // the chunks are real: finite, and not all the same value
  CHECK(out.shape()[0] == batch);
  bool finite = true, varied = false;
  for (std::size_t i = 0; i < out.size(); ++i) {
    finite = finite && std::isfinite(out.data()[i]);
    varied = varied || out.data()[i] != out.data()[0];
  }
  CHECK(finite);
  CHECK(varied);
  return counts;
}

/// Allocations of each of `steps` training steps after two that size everything: zero the gradients, the objective
/// of a c = 1 and a c = 0 batch into one Outputs (each with its own workspace), clip_grad_norm(5), Adam.
template <class Net>
std::vector<long> objective_step_allocations(std::size_t batch, nn::Precision precision, int steps) {
  auto params = std::make_unique<model::Parameters<Net>>(Net{}, 3);
  const nn::ProductPrecision scope(precision);
  const auto trans = random_window<Net>(batch, 21);
  const auto zero = random_window<Net>(batch, 31);
  model::Outputs<float> out;
  typename Net::Workspace ws_trans, ws_zero;
  optim::Adam<float> adam{optim::AdamOptions{1e-4}};
  const model::LossOptions loss = model::paper_loss_options();
  std::vector<long> counts;
  double total = 0;
  for (int step = 0; step < steps + 2; ++step) {
    const long before = allocations.load();
    params->zero_grad();
    const nn::Context ctx{true, 1000ull + static_cast<std::uint64_t>(step)};
    total = params->train_objective(ctx.child(0), model::Mode::trans, trans, loss, 1000, out, ws_trans).total +
            params->train_objective(ctx.child(1), model::Mode::zero, zero, loss, 1000, out, ws_zero).total;
    optim::clip_grad_norm(params->gradients(), 5.0);
    adam.step(*params);
    if (step >= 2) counts.push_back(allocations.load() - before);
  }
  CHECK(std::isfinite(total));
  CHECK(total > 0);
  return counts;
}

/// Allocations of each of `steps` Trainer steps after two, on given batches or (`from_data`) on the dataset's own.
template <class Net>
std::vector<long> trainer_step_allocations(std::size_t batch, nn::Precision precision, std::size_t shards,
                                           std::size_t threads, bool from_data, int steps) {
  auto params = std::make_unique<model::Parameters<Net>>(Net{}, 3);
  const auto data = one_clip_dataset<Net>(kSteps * 40);
  model::TrainOptions o;
  o.batch = batch;
  o.threads = threads;
  o.shards = shards;
  o.precision = precision;
  model::Trainer<Net> trainer(*params, data, o);
  const auto trans = as_batch(random_window<Net>(batch, 21));
  const auto zero = as_batch(random_window<Net>(batch, 31));
  std::vector<long> counts;
  double total = 0;
  for (int step = 0; step < steps + 2; ++step) {
    const long before = allocations.load();
    total = (from_data ? trainer.step() : trainer.step(trans, zero)).total;
    if (step >= 2) counts.push_back(allocations.load() - before);
  }
  CHECK(std::isfinite(total));
  CHECK(trainer.steps_done() == static_cast<std::uint64_t>(steps + 2));
  return counts;
}

/// Allocations of each push of 0.25 s of audio to a StreamingGenerator (chunks handed to a callback) once four
/// chunks have been made, and the number of chunks those pushes made.
template <class Net>
std::pair<std::vector<long>, std::size_t> streaming_allocations(std::size_t batch) {
  GenerationSetup<Net> setup(batch);
  auto& [params, stats, initial, options] = setup;
  const audio::Mfcc<float> mfcc{features_of<Net>()};
  std::vector<int> codes(12);
  for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = static_cast<int>(i % 3 == 1);
  model::StreamingGenerator<Net> stream(params->net(), params->weights(), stats, mfcc, codes, initial, options);
  const std::size_t rate = 16000, piece = rate / 4;
  std::vector<float> samples(12 * rate);
  Rng rng(9);
  for (std::size_t i = 0; i < samples.size(); ++i)
    samples[i] = 0.3f * static_cast<float>(std::sin(0.03 * static_cast<double>(i)) + 0.2 * rng.normal());
  std::vector<long> counts;
  std::size_t chunks = 0, counted_chunks = 0;
  double sum = 0;
  for (std::size_t at = 0; at + piece <= samples.size(); at += piece) {
    const bool counting = chunks >= 4;
    const long before = allocations.load();
    const std::size_t made =
        stream.push(std::span<const float>(samples.data() + at, piece), [&](const Tensor<float>& chunk) {
          sum += static_cast<double>(chunk.data()[0]);
        });
    chunks += made;
    if (counting) {
      counts.push_back(allocations.load() - before);
      counted_chunks += made;
    }
  }
  CHECK(std::isfinite(sum));
  return {counts, counted_chunks};
}

std::vector<nn::Precision> precisions() {
  if (nn::bf16_supported()) return {nn::Precision::fp32, nn::Precision::bf16};
  MESSAGE("this CPU has no AVX512_BF16: bf16 is the fallback's error, and only fp32 is counted");
  CHECK_THROWS_AS(nn::require_precision(nn::Precision::bf16), value_error);
  return {nn::Precision::fp32};
}
}  // namespace

TEST_CASE("the counter counts operator new, malloc and Eigen's own GEMM buffers") {
  REQUIRE(hooks_installed);
  long before = allocations.load();
  kept = new std::vector<int>(100, 1);  // kept in a global, so the compiler cannot leave the allocations out
  CHECK(allocations.load() - before >= 2);
  delete kept;
  before = allocations.load();
  void* volatile block = std::malloc(1000);  // volatile: the pair cannot be left out
  std::free(block);
  CHECK(allocations.load() - before == 1);
  // a plain Eigen product past its 128 KB stack limit takes its packing buffers from the heap
  const RowMatrix<float> a = RowMatrix<float>::Constant(512, 512, 0.5f), b = RowMatrix<float>::Constant(512, 512, 2);
  RowMatrix<float> c(512, 512);
  before = allocations.load();
  c.noalias() = a * b;
  CHECK(allocations.load() - before >= 1);
  CHECK(c(3, 7) == doctest::Approx(512.0f));
}

TEST_CASE("generation allocates nothing after its first chunk: small preset, fp32 and bf16, batch 1 and 64") {
  const std::vector<int> codes{1, 1, 0, 1, 0};  // both modes, each after the other and after itself
  const std::vector<long> none(codes.size(), 0);
  for (nn::Precision p : precisions()) {
    CAPTURE(nn::precision_name(p));
    CHECK(generation_allocations<model::SmallFreeMo<float>>(1, p, codes) == none);
    CHECK(generation_allocations<model::SmallFreeMo<float>>(64, p, codes) == none);
  }
}

TEST_CASE("generation allocates nothing after its first chunk: paper preset, batch 1 and 64") {
  // the paper's sizes: its products are past what Eigen packs on the stack
  CHECK(generation_allocations<model::PaperFreeMo<float>>(1, nn::Precision::fp32, {1, 0, 1}) ==
        std::vector<long>(3, 0));
  CHECK(generation_allocations<model::PaperFreeMo<float>>(64, nn::Precision::fp32, {1, 0}) ==
        std::vector<long>(2, 0));
}

TEST_CASE("a training step allocates nothing once sized: objective + backward, clip and Adam") {
  for (nn::Precision p : precisions()) {
    CAPTURE(nn::precision_name(p));
    CHECK(objective_step_allocations<model::SmallFreeMo<float>>(kTrainBatch, p, kCountedSteps) ==
          std::vector<long>(kCountedSteps, 0));
  }
  CHECK(objective_step_allocations<model::PaperFreeMo<float>>(2, nn::Precision::fp32, 1) == std::vector<long>(1, 0));
}

TEST_CASE("a Trainer step allocates nothing once sized: one or two shards, one or two threads, given or drawn batches") {
  using Net = model::SmallFreeMo<float>;
  for (nn::Precision p : precisions()) {
    CAPTURE(nn::precision_name(p));
    const std::vector<long> none(kCountedSteps, 0);
    CHECK(trainer_step_allocations<Net>(kTrainBatch, p, 1, 1, false, kCountedSteps) == none);
    CHECK(trainer_step_allocations<Net>(kTrainBatch, p, 2, 1, false, kCountedSteps) == none);
    CHECK(trainer_step_allocations<Net>(kTrainBatch, p, 2, 2, false, kCountedSteps) == none);
  }
  CHECK(trainer_step_allocations<Net>(4, nn::Precision::fp32, 1, 1, true, kCountedSteps) ==
        std::vector<long>(kCountedSteps, 0));
}

TEST_CASE("streaming generation allocates nothing once its buffers are sized: chunks to a callback") {
  for (std::size_t batch : {std::size_t{1}, std::size_t{8}}) {
    CAPTURE(batch);
    const auto [counts, chunks] = streaming_allocations<model::SmallFreeMo<float>>(batch);
    CHECK(chunks >= 6);  // the pushes counted made chunks, not only buffered audio
    CHECK(counts == std::vector<long>(counts.size(), 0));
  }
}
