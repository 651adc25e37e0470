// The switch detector of streaming generation: one that decides c_s for chunk s while the speech arrives, from the
// audio received so far. StreamingGenerator (generate.hpp) calls, for a detector `d`:
//
//   d.observe(samples)                        every push of audio, before any chunk it completes is made
//   int c = d.decide(s, features, coeffs)     once per chunk, in order, when chunk s's features are complete:
//                                             `features` holds them channel-major, coeffs x A values (A rows, the
//                                             rows past the end of the speech zero), and nothing later
//   d.chunk_limit()                           optional: the most chunks to make (codes given ahead have one);
//                                             without it the stream makes ceil(feature rows / A) chunks
//
// FixedCodes, the default, plays codes given ahead (a transcript's, a manual string, Bernoulli draws) and is what
// StreamingGenerator did before detectors: the same numbers bit for bit.
#pragma once

#include <concepts>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/traits.hpp"

namespace freemo::model {

template <class D, class T>
concept StreamingSwitchDetector = requires(D& d, std::span<const float> samples, std::size_t chunk,
                                           std::span<const T> features, std::size_t coeffs) {
  d.observe(samples);
  { d.decide(chunk, features, coeffs) } -> std::convertible_to<int>;
};

/// The first member a streaming detector lacks, in one sentence.
template <class D, class T>
consteval bool check_streaming_switch_detector() {
  if constexpr (!requires(D& d, std::span<const float> samples) { d.observe(samples); }) {
    static_assert(freemo::always_false<D>,
                  "freemo StreamingSwitchDetector: missing `void observe(std::span<const float> samples)`");
    return false;
  } else if constexpr (!requires(D& d, std::size_t chunk, std::span<const T> features, std::size_t coeffs) {
                         { d.decide(chunk, features, coeffs) } -> std::convertible_to<int>;
                       }) {
    static_assert(freemo::always_false<D>,
                  "freemo StreamingSwitchDetector: missing `int decide(std::size_t chunk, std::span<const T> "
                  "features, std::size_t coefficients)`");
    return false;
  } else {
    return true;
  }
}

/// The most chunks detector `d` allows, or nullopt when it names no limit.
template <class D>
std::optional<std::size_t> chunk_limit_of(const D& d) {
  if constexpr (requires { { d.chunk_limit() } -> std::convertible_to<std::optional<std::size_t>>; })
    return d.chunk_limit();
  else
    return std::nullopt;
}

/// Codes given ahead, one per chunk.
struct FixedCodes {
  std::vector<int> codes;

  FixedCodes() = default;
  FixedCodes(std::vector<int> c) : codes(std::move(c)) {}  // NOLINT: implicit, so a vector of codes is a detector
  void observe(std::span<const float>) {}
  template <class T>
  int decide(std::size_t chunk, std::span<const T>, std::size_t) const {
    if (chunk >= codes.size())
      throw value_error("streaming generation: no switch code for chunk " + std::to_string(chunk) + " (" +
                        std::to_string(codes.size()) + " given)");
    return codes[chunk];
  }
  [[nodiscard]] std::optional<std::size_t> chunk_limit() const { return codes.size(); }
};

}  // namespace freemo::model
