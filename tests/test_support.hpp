// Shared by the test programs: where the repository and the real recordings are; a relative error of two arrays.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <filesystem>

#ifndef FREEMO_SOURCE_DIR
#error "tests are compiled with FREEMO_SOURCE_DIR (tests/CMakeLists.txt defines it)"
#endif

namespace freemo::test {

/// The repository root (fixtures live under tests/fixtures, goldens under tests/golden).
inline std::filesystem::path source_dir() { return FREEMO_SOURCE_DIR; }

/// The folder of real recordings (docs/data.md): FREEMO_DATA when it is set, else ../shared/data beside the
/// repository. It may not exist: tests that use it check for their files and, when absent, say so and skip.
inline std::filesystem::path data_dir() {
  if (const char* env = std::getenv("FREEMO_DATA"); env && *env) return env;
  return source_dir().parent_path() / "shared" / "data";
}

/// |a - b| / |b| over n values (Frobenius norms, in double; |b| = 0 counts as 1).
template <class T>
double relative_error(const T* a, const T* b, std::size_t n) {
  double num = 0, den = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    num += d * d;
    den += static_cast<double>(b[i]) * static_cast<double>(b[i]);
  }
  return std::sqrt(num / (den > 0 ? den : 1));
}

}  // namespace freemo::test
