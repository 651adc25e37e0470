// The kit's version. CMakeLists.txt reads the numbers from this file, so it is the one place to change them.
#pragma once

#define FREEMO_VERSION_MAJOR 0
#define FREEMO_VERSION_MINOR 1
#define FREEMO_VERSION_PATCH 0

namespace freemo {
inline constexpr int version_major = FREEMO_VERSION_MAJOR;
inline constexpr int version_minor = FREEMO_VERSION_MINOR;
inline constexpr int version_patch = FREEMO_VERSION_PATCH;
inline constexpr const char* version_string = "0.1.0";
}  // namespace freemo
