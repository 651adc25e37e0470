// Compile-time helpers shared by the role checks and the composite layers:
//   always_false<T>         a false that depends on T, for the static_assert of an `if constexpr` branch that names
//                           the one member a policy lacks (only that branch is instantiated, so nothing else follows)
//   exclusive_prefix_sums   where each of a list of parts starts in flat memory, given their sizes
#pragma once

#include <array>
#include <cstddef>

namespace freemo {

template <class...>
inline constexpr bool always_false = false;

template <std::size_t N>
constexpr std::array<std::size_t, N> exclusive_prefix_sums(const std::array<std::size_t, N>& sizes) {
  std::array<std::size_t, N> out{};
  std::size_t acc = 0;
  for (std::size_t i = 0; i < N; ++i) {
    out[i] = acc;
    acc += sizes[i];
  }
  return out;
}

}  // namespace freemo
