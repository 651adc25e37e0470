// Fp32Parts: which parts of a FreeMo model run their forward products in fp32 while the rest of a training
// objective runs its products in bf16 (nn/precision.hpp), the way a PyTorch model turns autocast off around a
// sensitive block.
//
// Why the default keeps the motion encoder and the posterior in fp32: the posterior reads the transition between two
// encodings, tau = e_i - e_{i-1} (paper eq. 4; official Oct-2021 nets/latent_encoder.py, the difference of the
// style codes, then a LayerNorm), and in c = 0 windows the loss L0 (paper eq. 6) drives its outputs mu and logvar to
// zero. In small-preset models trained 1000 steps on the synthetic set, the c = 0 windows' tau has a root mean
// square of 0.07-0.13 against the style codes' 1.0, and mu has come down to 0.005-0.011; bf16 products in these two
// forwards move mu by 0.0014-0.0036, a quarter to a third of its size: the posterior's own rounding about 0.0012,
// the encoder's 0.0008-0.0033 (carried through tau, which the input LayerNorm divides by its own small spread).
// Over twelve seeds of 1000 steps (docs/performance.md, "bf16"), the median over the seeds of the end-of-run loss
// (the median training loss of the last 100 steps) is 2.8 % above fp32's with every product in bf16 and 0.2 % with
// these two forwards in fp32 (their FLOPs are about a tenth of a training step's); the mean training loss over the
// second half of the run 11.2 % and 7.2 % above. With every forward in fp32 (six seeds) that mean is still 6.4 %
// above: the backward products stay bf16, as they are two thirds of a step's FLOPs and keeping the other forwards
// too buys less per FLOP.
//
// The selection applies to FreeMo::forward_pass only when the calling thread's product precision is bf16; in fp32
// it changes nothing. Generation (FreeMo::predict) forms no tau and keeps every product in the thread's precision.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>

#include "freemo/core/error.hpp"

namespace freemo::model {

/// The parts of a FreeMo model, in the order of its forward.
enum class ModelPart : std::uint8_t { encoder, posterior, latent_decoder, decoder, rhythm };

/// The parts' names as the command line takes them (`freemo train --fp32-forward encoder,posterior`).
inline constexpr std::array<std::string_view, 5> part_names{"encoder", "posterior", "latent_decoder", "decoder",
                                                            "rhythm"};

/// A set of parts (a bit per ModelPart).
class Fp32Parts {
 public:
  constexpr Fp32Parts() = default;
  constexpr Fp32Parts(std::initializer_list<ModelPart> parts) {
    for (ModelPart p : parts) bits_ |= bit(p);
  }
  [[nodiscard]] constexpr bool contains(ModelPart p) const { return (bits_ & bit(p)) != 0; }
  [[nodiscard]] constexpr bool empty() const { return bits_ == 0; }
  constexpr bool operator==(const Fp32Parts&) const = default;

  /// "encoder,posterior" (the parts in forward order), or "none".
  [[nodiscard]] std::string names() const {
    std::string out;
    for (std::size_t i = 0; i < part_names.size(); ++i)
      if (contains(static_cast<ModelPart>(i))) out += (out.empty() ? "" : ",") + std::string(part_names[i]);
    return out.empty() ? "none" : out;
  }

  /// Parses names() output: comma-separated part names in any order, or "none"; anything else is a value_error
  /// that lists the names.
  static Fp32Parts parse(std::string_view text) {
    Fp32Parts set;
    if (text == "none") return set;
    std::size_t start = 0;
    while (start <= text.size()) {
      const std::size_t end = std::min(text.find(',', start), text.size());
      const std::string_view name = text.substr(start, end - start);
      std::size_t i = 0;
      while (i < part_names.size() && part_names[i] != name) ++i;
      if (i == part_names.size())
        throw value_error("fp32 parts: '" + std::string(name) + "' in '" + std::string(text) +
                          "' is not a part (encoder, posterior, latent_decoder, decoder, rhythm; comma-separated, or "
                          "none)");
      set.bits_ |= bit(static_cast<ModelPart>(i));
      start = end + 1;
    }
    return set;
  }

 private:
  static constexpr std::uint8_t bit(ModelPart p) { return static_cast<std::uint8_t>(1u << static_cast<unsigned>(p)); }
  std::uint8_t bits_ = 0;
};

/// What a bf16 training objective keeps in fp32 unless told otherwise: the two forwards that form and read tau.
inline constexpr Fp32Parts default_fp32_forward{ModelPart::encoder, ModelPart::posterior};

}  // namespace freemo::model
