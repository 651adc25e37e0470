// Sample-rate conversion of a mono signal with libsoxr (the resampler of SoX), one call for a whole signal.
//
// Default quality SOXR_HQ (20-bit precision, pass band to 0.913 of the lower Nyquist, linear phase): the
// conversion audio::read_audio applies to every file not already at the configured rate. The output has
// round(n * out_rate / in_rate) samples and the same scale as the input.
#pragma once

#include <soxr.h>

#include <cmath>
#include <cstddef>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::audio {

enum class ResampleQuality {
  quick,      ///< SOXR_QQ (cubic interpolation)
  low,        ///< SOXR_LQ (16-bit)
  medium,     ///< SOXR_MQ (16-bit, wider band)
  high,       ///< SOXR_HQ (20-bit), the default
  very_high   ///< SOXR_VHQ (28-bit)
};

namespace detail {
inline unsigned long soxr_recipe(ResampleQuality q) {
  switch (q) {
    case ResampleQuality::quick: return SOXR_QQ;
    case ResampleQuality::low: return SOXR_LQ;
    case ResampleQuality::medium: return SOXR_MQ;
    case ResampleQuality::high: return SOXR_HQ;
    case ResampleQuality::very_high: return SOXR_VHQ;
  }
  return SOXR_HQ;
}
}  // namespace detail

/// Number of samples resample() returns for n input samples.
inline std::size_t resampled_length(std::size_t n, double in_rate, double out_rate) {
  return static_cast<std::size_t>(std::llround(static_cast<double>(n) * out_rate / in_rate));
}

/// The signal `in` (sampled at in_rate Hz) sampled at out_rate Hz. Equal rates return a copy.
/// value_error for a rate that is not a positive finite number; freemo::error when libsoxr fails.
inline std::vector<float> resample(std::span<const float> in, double in_rate, double out_rate,
                                   ResampleQuality quality = ResampleQuality::high) {
  auto bad = [](double r) { return !(std::isfinite(r) && r > 0); };
  if (bad(in_rate) || bad(out_rate)) {
    std::ostringstream s;
    s << "freemo::audio::resample: sample rates must be positive, got " << in_rate << " Hz -> " << out_rate << " Hz";
    throw value_error(s.str());
  }
  if (in_rate == out_rate || in.empty()) return std::vector<float>(in.begin(), in.end());
  std::vector<float> out(resampled_length(in.size(), in_rate, out_rate));
  if (out.empty()) return out;
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(detail::soxr_recipe(quality), 0);
  std::size_t idone = 0, odone = 0;
  const soxr_error_t err = soxr_oneshot(in_rate, out_rate, 1, in.data(), in.size(), &idone, out.data(), out.size(),
                                        &odone, &io, &q, nullptr);
  if (err) throw error(std::string("freemo::audio::resample: libsoxr failed: ") + err);
  out.resize(odone);
  return out;
}

}  // namespace freemo::audio
