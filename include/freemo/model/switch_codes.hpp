// Switch codes c_i (FreeMo paper sec. 3.1: c_i = 1 asks for a pose-mode transition in chunk i, 0 keeps the mode):
// what every switch detector shares. One code per 1 s chunk of speech (25 motion frames at 25 fps; official code
// TheTempAccount/Co-Speech-Motion-Generation b721f97, src/nets/utils.py `parse_audio` and src/nets/freeMo_dev.py
// `infer_on_audio`).
//
//   chunks_for_duration(d)   the number of chunks of a recording of d seconds: ceil(d) (a last partial second is
//                            a chunk of its own; the official inference loop generates n_steps = ceil(maxTime)
//                            chunks of the TextGrid, and a TextGrid's maxTime is the recording's duration up to the
//                            aligner's rounding, 10 ms for MFA, so the two counts agree except when the duration is
//                            within that rounding of a whole second).
//   chunk_of_time(t, n)      the chunk a time is assigned to by the official rule: round half to even (np.round),
//                            clamped to [0, n-1].
//   round_half_even(x)       np.round(x) for a double, independent of the floating-point rounding mode.
//   codes_string / parse     "0110..." (one character per chunk) and back.
//   agree(reference, codes)  per-chunk agreement, precision and recall of the 1s (to compare detectors).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::model {

/// np.round(x) (IEEE round half to even) without depending on the current floating-point rounding mode.
inline double round_half_even(double x) {
  const double f = std::floor(x), d = x - f;
  if (d > 0.5) return f + 1;
  if (d < 0.5) return f;
  return std::fmod(f, 2.0) == 0.0 ? f : f + 1;
}

/// ceil(seconds): the number of 1 s chunks; value_error for a negative or non-finite duration.
inline std::size_t chunks_for_duration(double seconds) {
  if (!(std::isfinite(seconds) && seconds >= 0 && seconds < 1e9))
    throw value_error("switch codes: a duration must be finite and >= 0 s, got " + std::to_string(seconds));
  return static_cast<std::size_t>(std::ceil(seconds));
}

/// The chunk the official rule gives an event at time t (seconds) among n chunks: round half to even, then
/// n-1 when that is >= n (official: `if s >= n_steps: code[-1] = 1`); times that round below 0 give chunk 0 (the
/// official Python would index code[-1] there; TextGrids of forced alignments start at 0, so this never differs on
/// them). Requires n >= 1.
inline std::size_t chunk_of_time(double t, std::size_t n) {
  const double r = round_half_even(t);
  if (!(r > 0)) return 0;
  if (r >= static_cast<double>(n)) return n - 1;
  return static_cast<std::size_t>(r);
}

/// "0110...": one character per chunk.
inline std::string codes_string(const std::vector<int>& codes) {
  std::string s(codes.size(), '0');
  for (std::size_t i = 0; i < codes.size(); ++i) s[i] = codes[i] ? '1' : '0';
  return s;
}

/// The codes of a string of '0' and '1'; any other character is a value_error naming it and its position.
inline std::vector<int> parse_codes(std::string_view s) {
  std::vector<int> codes(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '0' && s[i] != '1') {
      const auto c = static_cast<unsigned char>(s[i]);
      const std::string shown = (c >= 0x20 && c < 0x7F) ? std::string("'") + s[i] + "'" : "byte " + std::to_string(c);
      throw value_error("switch codes: character " + std::to_string(i + 1) + " is " + shown +
                        "; a code string holds only 0 and 1");
    }
    codes[i] = s[i] == '1';
  }
  return codes;
}

/// How far `codes` agrees with `reference`, chunk by chunk.
struct SwitchAgreement {
  std::size_t chunks = 0;          ///< compared chunks
  std::size_t same = 0;            ///< chunks where both give the same code
  std::size_t true_positive = 0;   ///< both 1
  std::size_t predicted_ones = 0;  ///< 1s in codes
  std::size_t reference_ones = 0;  ///< 1s in reference
  double agreement() const { return chunks ? double(same) / double(chunks) : 0.0; }
  /// Of the predicted 1s, the fraction that are 1 in the reference (0 when none are predicted).
  double precision() const { return predicted_ones ? double(true_positive) / double(predicted_ones) : 0.0; }
  /// Of the reference's 1s, the fraction predicted (0 when the reference has none).
  double recall() const { return reference_ones ? double(true_positive) / double(reference_ones) : 0.0; }
};

/// Agreement of two code sequences of the same length (shape_error otherwise).
inline SwitchAgreement agree(const std::vector<int>& reference, const std::vector<int>& codes) {
  if (reference.size() != codes.size())
    throw shape_error("switch codes: cannot compare " + std::to_string(codes.size()) + " codes with " +
                      std::to_string(reference.size()) + " reference codes");
  SwitchAgreement a;
  a.chunks = codes.size();
  for (std::size_t i = 0; i < codes.size(); ++i) {
    const bool r = reference[i] != 0, c = codes[i] != 0;
    a.same += r == c;
    a.true_positive += r && c;
    a.predicted_ones += c;
    a.reference_ones += r;
  }
  return a;
}

}  // namespace freemo::model
