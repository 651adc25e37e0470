// A 64-byte aligned allocator for every tensor and parameter buffer. Eigen's vectorised loops and reductions peel
// their first elements up to an alignment boundary that they find at run time, so the rounding of a sum depends on
// where its data happens to start; with every buffer starting on a 64-byte boundary (an AVX-512 vector, a cache
// line) the same computation gives the same bits wherever the allocator put it, which makes training runs
// bitwise reproducible.
#pragma once

#include <cstddef>
#include <limits>
#include <new>

namespace freemo {

template <class T, std::size_t Alignment = 64>
struct AlignedAllocator {
  static_assert(Alignment >= alignof(T) && (Alignment & (Alignment - 1)) == 0, "alignment must be a power of two");
  using value_type = T;
  template <class U>
  struct rebind {
    using other = AlignedAllocator<U, Alignment>;
  };

  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U, Alignment>&) noexcept {}

  [[nodiscard]] T* allocate(std::size_t n) {
    if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{Alignment}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t{Alignment}); }

  template <class U>
  bool operator==(const AlignedAllocator<U, Alignment>&) const noexcept {
    return true;
  }
};

}  // namespace freemo
