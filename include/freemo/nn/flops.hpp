// Counting a model's FLOPs from its own layers: while an nn::FlopCounter lives, every forward call of the built-in
// layers that multiply matrices adds its nominal FLOPs to it. A multiply-add is 2 FLOPs; element-wise work (biases,
// activations, normalisations, pooling, losses) is not counted; the count of a call is what the layer's PyTorch
// counterpart computes for it:
//
//   Linear<In, Out>               2 · rows · In · Out                    (rows: all leading dimensions together)
//   LSTM<In, H>, T steps          2 · T · B · 4H · (In + H)              (forward_repeated as well: its input
//                                                                         projection is computed once but counted
//                                                                         T times, and a first step from a zero
//                                                                         state, whose product is skipped, counts)
//   GRU<In, H>, T steps           2 · T · B · 3H · (In + H)
//   Conv1d<In, Out, K>            2 · B · Out · Lout · In · K
//   MultiheadAttention<E, Heads>  4 · B · L² · E                         (scores and weighted values; the in and out
//                                                                         projections count as the Linear layers
//                                                                         they are)
//
// A composite (Sequential, Residual, the model's policies, a policy of one's own made of the kit's layers) is counted
// through its layers. A layer of one's own that multiplies matrices itself adds its FLOPs with nn::count_flops(n)
// in its forward. Backward calls add nothing: by the same convention a forward with its backward counts 3 × the
// forward (each forward product has two backward products of its size).
//
// The counter is process-wide, so the threads a call starts (the trainer's shards) count into it too; counters nest
// (an inner one adds its count to the one it replaced when it ends) and end in the reverse order of their start.
// Outside a counter a layer call costs one load of a pointer. Each count also records whether the calling thread's
// product precision was fp32 (nn/precision.hpp): a bf16 run whose parts keep fp32 products (model/fp32_parts.hpp)
// then knows how many of its FLOPs ran at which peak.
#pragma once

#include <atomic>
#include <cstdint>

#include "freemo/nn/precision.hpp"

namespace freemo::nn {

namespace detail {
struct FlopTotals {
  std::atomic<std::uint64_t> all{0}, fp32{0};
};
/// The live counter's totals, or null.
inline std::atomic<FlopTotals*> flop_sink{nullptr};
}  // namespace detail

/// Adds `flops` to the live FlopCounter (nothing when there is none). Called by the layers' forward.
inline void count_flops(std::uint64_t flops) noexcept {
  if (auto* sink = detail::flop_sink.load(std::memory_order_acquire)) {
    sink->all.fetch_add(flops, std::memory_order_relaxed);
    if (product_precision() == Precision::fp32) sink->fp32.fetch_add(flops, std::memory_order_relaxed);
  }
}

/// Counts the nominal forward FLOPs of the layer calls made while it lives (see the top of this header).
class FlopCounter {
 public:
  FlopCounter() noexcept : outer_(detail::flop_sink.exchange(&count_, std::memory_order_acq_rel)) {}
  ~FlopCounter() {
    detail::flop_sink.store(outer_, std::memory_order_release);
    if (outer_) {
      outer_->all.fetch_add(flops(), std::memory_order_relaxed);
      outer_->fp32.fetch_add(fp32_flops(), std::memory_order_relaxed);
    }
  }
  FlopCounter(const FlopCounter&) = delete;
  FlopCounter& operator=(const FlopCounter&) = delete;

  /// FLOPs counted so far.
  [[nodiscard]] std::uint64_t flops() const noexcept { return count_.all.load(std::memory_order_relaxed); }
  /// Those of them counted while the calling thread's product precision was fp32 (all of them in an fp32 run; a
  /// double model's too, whose products ignore the setting).
  [[nodiscard]] std::uint64_t fp32_flops() const noexcept { return count_.fp32.load(std::memory_order_relaxed); }

 private:
  detail::FlopTotals count_;
  detail::FlopTotals* outer_;
};

}  // namespace freemo::nn
