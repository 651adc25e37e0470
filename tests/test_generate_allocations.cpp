// The steady state of generation allocates nothing: after the first chunk has sized the model's workspace, each
// further chunk of model::Generator::next(audio, code, out) makes no heap allocation, in both modes, at batch 1 and
// 64, in fp32 and bf16, for the small and the paper preset. Counted by replacing the global operator new (this
// program only, which is why it is a program of its own and in no test group).
#include <doctest/doctest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "freemo/model/generate.hpp"
#include "freemo/model/presets.hpp"
#include "freemo/nn/precision.hpp"

// The replaced operator delete frees what the replaced operator new took from aligned_alloc, which is right; GCC 12
// at -O1 inlines both into std::make_unique and reports a new/free mismatch it cannot see through.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<long> allocations{0};

void* counted(std::size_t n, std::size_t align) {
  ++allocations;
  const std::size_t a = align < alignof(std::max_align_t) ? alignof(std::max_align_t) : align;
  if (void* p = std::aligned_alloc(a, (n + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t n) { return counted(n ? n : 1, alignof(std::max_align_t)); }
void* operator new[](std::size_t n) { return counted(n ? n : 1, alignof(std::max_align_t)); }
void* operator new(std::size_t n, std::align_val_t a) { return counted(n ? n : 1, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted(n ? n : 1, static_cast<std::size_t>(a)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {
using namespace freemo;

/// Allocations of each chunk after a first one at c = 0, for the chunks of `codes`.
template <class Net>
std::vector<long> steady_allocations(std::size_t batch, nn::Precision precision, std::vector<int> codes) {
  auto params = std::make_unique<model::Parameters<Net>>(Net{}, 3);
  motion::NormStats<float> stats;
  stats.mean = Tensor<float>::from_shape({Net::pose_dim});
  stats.mean.fill(0.1f);
  stats.stddev = Tensor<float>::from_shape({Net::pose_dim});
  stats.stddev.fill(2.0f);
  Tensor<float> initial = Tensor<float>::from_shape({25, Net::pose_dim});
  initial.fill(0.3f);
  model::GenerateOptions options;
  options.samples = batch;
  options.seed = 5;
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
}  // namespace

TEST_CASE("the counter counts: a std::vector of the kit's shapes allocates") {
  const long before = allocations.load();
  Tensor<float> t = Tensor<float>::from_shape({3, 4});
  CHECK(allocations.load() - before >= 1);
  CHECK(t.size() == 12);
}

TEST_CASE("generation allocates nothing after its first chunk: small preset, fp32 and bf16, batch 1 and 64") {
  const std::vector<int> codes{1, 1, 0, 1, 0};  // both modes, each after the other and after itself
  const std::vector<long> none(codes.size(), 0);
  CHECK(steady_allocations<model::SmallFreeMo<float>>(1, nn::Precision::fp32, codes) == none);
  CHECK(steady_allocations<model::SmallFreeMo<float>>(64, nn::Precision::fp32, codes) == none);
  if (nn::bf16_supported()) {
    CHECK(steady_allocations<model::SmallFreeMo<float>>(1, nn::Precision::bf16, codes) == none);
    CHECK(steady_allocations<model::SmallFreeMo<float>>(64, nn::Precision::bf16, codes) == none);
  } else {
    MESSAGE("this CPU has no AVX512_BF16: the bf16 cases are the fp32 fallback's error");
    CHECK_THROWS_AS(nn::require_precision(nn::Precision::bf16), value_error);
  }
}

TEST_CASE("generation allocates nothing after its first chunk: paper preset, batch 1 and 64") {
  // the paper's sizes: its products are past what Eigen packs on the stack
  CHECK(steady_allocations<model::PaperFreeMo<float>>(1, nn::Precision::fp32, {1, 0, 1}) == std::vector<long>(3, 0));
  CHECK(steady_allocations<model::PaperFreeMo<float>>(64, nn::Precision::fp32, {1, 0}) == std::vector<long>(2, 0));
}
