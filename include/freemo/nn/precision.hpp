// The precision of the matrix products of Linear, LSTM, GRU and Conv1d (float models only), chosen at run time:
//   fp32  float operands, float accumulation (Eigen's kernels): the default, and what every parity test checks;
//   bf16  operands rounded to bfloat16 (round to nearest even), products accumulated in float by AVX512_BF16's
//         VDPBF16PS (bf16_gemm.hpp). Parameters, gradients, activations and optimiser state stay float (fp32 master
//         weights): only the operands of the products are rounded, as PyTorch's CPU autocast does for its matmuls.
//
// The choice is a per-thread setting, like torch.autocast's: a `ProductPrecision` object sets it for the thread that
// makes it, until it goes out of scope. The layer contract is unchanged, so a user's layer runs as before under bf16
// (its products stay whatever it computes). The trainer's and generator's worker threads take their caller's setting.
// A double model ignores it (its products stay double).
#pragma once

#include <string>
#include <string_view>

#include "freemo/core/error.hpp"

namespace freemo::nn {

enum class Precision { fp32, bf16 };

inline const char* precision_name(Precision p) { return p == Precision::bf16 ? "bf16" : "fp32"; }

/// "fp32" or "bf16" (as the command line's --precision takes them); anything else is a value_error.
inline Precision parse_precision(std::string_view text) {
  if (text == "fp32") return Precision::fp32;
  if (text == "bf16") return Precision::bf16;
  throw value_error("precision '" + std::string(text) + "' is not one of fp32, bf16");
}

/// Whether this CPU runs the bf16 products: AVX-512 (F, BW, VL) with the BF16 extension (VDPBF16PS, VCVTNE2PS2BF16),
/// e.g. Intel Cooper Lake and Sapphire Rapids, AMD Zen 4. Checked once, at the first call.
inline bool bf16_supported() {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
  static const bool supported = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bf16");
  }();
  return supported;
#else
  return false;
#endif
}

/// Throws a value_error saying why when `p` cannot run on this CPU (bf16 without AVX512_BF16).
inline void require_precision(Precision p) {
  if (p == Precision::bf16 && !bf16_supported())
    throw value_error("bf16 products need a CPU with AVX512_BF16 (Intel Cooper Lake or Sapphire Rapids, AMD Zen 4 "
                      "or later); this one has not: use fp32");
}

namespace detail {
inline Precision& product_precision_slot() {
  thread_local Precision precision = Precision::fp32;
  return precision;
}
}  // namespace detail

/// The product precision of the calling thread (fp32 unless a ProductPrecision object of this thread says else).
inline Precision product_precision() { return detail::product_precision_slot(); }

/// Sets the calling thread's product precision for this object's lifetime, then restores the previous one.
/// bf16 on a CPU without AVX512_BF16 throws (require_precision), so nothing silently runs in another precision.
class ProductPrecision {
 public:
  explicit ProductPrecision(Precision p) : previous_(detail::product_precision_slot()) {
    require_precision(p);
    detail::product_precision_slot() = p;
  }
  ~ProductPrecision() { detail::product_precision_slot() = previous_; }
  ProductPrecision(const ProductPrecision&) = delete;
  ProductPrecision& operator=(const ProductPrecision&) = delete;

 private:
  Precision previous_;
};

}  // namespace freemo::nn
