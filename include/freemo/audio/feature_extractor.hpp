// The feature-extractor role: speech samples in, the speech features S_i the model reads out, as a (rows,
// coefficients) matrix at a fixed number of rows per second. For an extractor `e` over output scalar T:
//
//   double e.sample_rate()              the rate, in Hz, of the samples it takes (files are read and resampled to it)
//   double e.rows_per_second()          feature rows per second of audio (a whole multiple of the motion frame rate)
//   std::size_t e.coefficients()        values per row (the model's audio_dim)
//   Tensor<T> e.compute(samples)        the features of a whole signal (std::span<const float>, [-1, 1])
//
// The streaming side (StreamingFeatureExtractor), for StreamingGenerator, adds a stream type that takes the audio as
// it arrives and gives the same rows as compute on the whole signal, bit for bit:
//
//   typename E::stream_type             constructible from `const E&` (the extractor outlives its streams)
//   s.push(samples, rows)               appends the rows the new samples complete to a std::vector<T> (row-major)
//   s.flush(rows)                       at the end of the signal: appends the rows left
//
// audio::Mfcc<T, C> is the default (its presets in mfcc_options.hpp, e.g. psf_paper for the paper model, psf_dev for
// the official development model); motion::Dataset::load and model::StreamingGenerator take another.
#pragma once

#include <concepts>
#include <cstddef>
#include <span>
#include <vector>

#include "freemo/core/tensor.hpp"
#include "freemo/core/traits.hpp"

namespace freemo::audio {

template <class E, class T>
concept FeatureExtractor = requires(const E& e, std::span<const float> samples) {
  { e.sample_rate() } -> std::convertible_to<double>;
  { e.rows_per_second() } -> std::convertible_to<double>;
  { e.coefficients() } -> std::convertible_to<std::size_t>;
  { e.compute(samples) } -> std::same_as<Tensor<T>>;
};

template <class E, class T>
concept StreamingFeatureExtractor =
    FeatureExtractor<E, T> && requires { typename E::stream_type; } &&
    std::constructible_from<typename E::stream_type, const E&> &&
    requires(typename E::stream_type& s, std::span<const float> samples, std::vector<T>& rows) {
      s.push(samples, rows);
      s.flush(rows);
    };

/// The first member a feature extractor lacks, in one sentence (a static_assert; nothing else follows it).
template <class E, class T>
consteval bool check_feature_extractor() {
  if constexpr (!requires(const E& e) { { e.sample_rate() } -> std::convertible_to<double>; }) {
    static_assert(always_false<E>, "freemo FeatureExtractor: missing `double sample_rate() const` (the rate, in Hz, "
                                   "of the samples it takes)");
    return false;
  } else if constexpr (!requires(const E& e) { { e.rows_per_second() } -> std::convertible_to<double>; }) {
    static_assert(always_false<E>, "freemo FeatureExtractor: missing `double rows_per_second() const` (feature rows "
                                   "per second of audio)");
    return false;
  } else if constexpr (!requires(const E& e) { { e.coefficients() } -> std::convertible_to<std::size_t>; }) {
    static_assert(always_false<E>,
                  "freemo FeatureExtractor: missing `std::size_t coefficients() const` (values per feature row)");
    return false;
  } else if constexpr (!requires(const E& e, std::span<const float> samples) {
                         { e.compute(samples) } -> std::same_as<Tensor<T>>;
                       }) {
    static_assert(always_false<E>, "freemo FeatureExtractor: missing `Tensor<T> compute(std::span<const float> "
                                   "samples) const` (the (rows, coefficients) features of a whole signal)");
    return false;
  } else {
    return true;
  }
}

/// check_feature_extractor, then the stream type's members, one sentence each.
template <class E, class T>
consteval bool check_streaming_feature_extractor() {
  if constexpr (!check_feature_extractor<E, T>()) {
    return false;
  } else if constexpr (!requires { typename E::stream_type; }) {
    static_assert(always_false<E>, "freemo StreamingFeatureExtractor: missing `using stream_type = ...` (the type "
                                   "that takes the audio as it arrives)");
    return false;
  } else if constexpr (!std::constructible_from<typename E::stream_type, const E&>) {
    static_assert(always_false<E>, "freemo StreamingFeatureExtractor: stream_type is not constructible from `const "
                                   "E&` (the extractor it streams for)");
    return false;
  } else if constexpr (!requires(typename E::stream_type& s, std::span<const float> samples, std::vector<T>& rows) {
                         s.push(samples, rows);
                       }) {
    static_assert(always_false<E>, "freemo StreamingFeatureExtractor: stream_type misses `push(std::span<const "
                                   "float> samples, std::vector<T>& rows)` (appends the rows the samples complete)");
    return false;
  } else if constexpr (!requires(typename E::stream_type& s, std::vector<T>& rows) { s.flush(rows); }) {
    static_assert(always_false<E>, "freemo StreamingFeatureExtractor: stream_type misses `flush(std::vector<T>& "
                                   "rows)` (appends the rows left at the end of the signal)");
    return false;
  } else {
    return true;
  }
}

}  // namespace freemo::audio
