cmake_minimum_required(VERSION 3.25)
file(STRINGS include/freemo/version.hpp _freemo_version_lines REGEX "#define FREEMO_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_line IN LISTS _freemo_version_lines)
  string(REGEX MATCH "FREEMO_VERSION_([A-Z]+) ([0-9]+)" _ "${_line}")
  set(_freemo_version_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()
project(freemo VERSION ${_freemo_version_MAJOR}.${_freemo_version_MINOR}.${_freemo_version_PATCH} LANGUAGES CXX
        DESCRIPTION "Header-only C++20 kit for co-speech body motion generation (FreeMo)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FREEMO_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(FREEMO_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(FREEMO_BUILD_EXAMPLES "Build the examples and the freemo command-line program" ${PROJECT_IS_TOP_LEVEL})
option(FREEMO_NATIVE "Compile the project's own programs for this machine's CPU (-march=native)" ON)
option(FREEMO_SANITIZE "Build the project's own programs with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(xtensor REQUIRED)
find_package(FFTW3 REQUIRED)
find_package(SndFile REQUIRED)
find_package(Soxr REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(Cairo)  # optional: only freemo/render/cairo_frame.hpp and video.hpp (video and GIF output) need it

# ---- the kit: one INTERFACE target ------------------------------------------------------------
add_library(freemo INTERFACE)
add_library(freemo::freemo ALIAS freemo)
target_compile_features(freemo INTERFACE cxx_std_20)
target_include_directories(freemo INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(freemo INTERFACE Eigen3::Eigen xtensor FFTW3::fftw3f FFTW3::fftw3 SndFile::sndfile Soxr::soxr
                      nlohmann_json::nlohmann_json Threads::Threads)

install(TARGETS freemo EXPORT freemoTargets)

# freemo::render: the kit plus Cairo, for the renderer's video frames (freemo/render/cairo_frame.hpp, video.hpp).
if(Cairo_FOUND)
  add_library(freemo_render INTERFACE)
  add_library(freemo::render ALIAS freemo_render)
  set_target_properties(freemo_render PROPERTIES EXPORT_NAME render)
  target_link_libraries(freemo_render INTERFACE freemo Cairo::cairo)
  target_compile_definitions(freemo_render INTERFACE FREEMO_RENDER_WITH_CAIRO=1)
  install(TARGETS freemo_render EXPORT freemoTargets)
endif()
set(FREEMO_WITH_CAIRO ${Cairo_FOUND})
install(DIRECTORY include/freemo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(FREEMO_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/freemo)
install(EXPORT freemoTargets NAMESPACE freemo:: DESTINATION ${FREEMO_CMAKE_DIR})
export(EXPORT freemoTargets NAMESPACE freemo:: FILE "${PROJECT_BINARY_DIR}/freemoTargets.cmake")
configure_package_config_file(cmake/freemoConfig.cmake.in "${PROJECT_BINARY_DIR}/freemoConfig.cmake"
  INSTALL_DESTINATION ${FREEMO_CMAKE_DIR})
# Header-only: the package fits any architecture, so the version file must not pin the pointer size.
set(FREEMO_SIZEOF_VOID_P ${CMAKE_SIZEOF_VOID_P})
unset(CMAKE_SIZEOF_VOID_P)
write_basic_package_version_file("${PROJECT_BINARY_DIR}/freemoConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
set(CMAKE_SIZEOF_VOID_P ${FREEMO_SIZEOF_VOID_P})
install(FILES "${PROJECT_BINARY_DIR}/freemoConfig.cmake" "${PROJECT_BINARY_DIR}/freemoConfigVersion.cmake"
              cmake/FindFFTW3.cmake cmake/FindSndFile.cmake cmake/FindSoxr.cmake cmake/FindCairo.cmake DESTINATION ${FREEMO_CMAKE_DIR})

# ---- the project's own programs ---------------------------------------------------------------
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
add_library(freemo_project_flags INTERFACE)
target_compile_options(freemo_project_flags INTERFACE -Wall -Wextra -Wpedantic -Werror)
if(FREEMO_NATIVE)
  target_compile_options(freemo_project_flags INTERFACE -march=native)
  # GCC 12's AVX-512 headers trip its own -Wmaybe-uninitialized inside _mm512_undefined_* (GCC bug 105593, fixed
  # in GCC 13); the warning is in the compiler's header, not in code of ours.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(freemo_project_flags INTERFACE -Wno-maybe-uninitialized)
    if(FREEMO_SANITIZE)  # at -O1 the same header bug is reported as -Wuninitialized
      target_compile_options(freemo_project_flags INTERFACE -Wno-uninitialized)
    endif()
  endif()
endif()
# GCC 12 at -O3 reports a false -Wrestrict inside libstdc++'s `const char* + std::string&&` (GCC bug 105651, fixed in
# GCC 13) when it inlines the layers' type_name() string building; the code is correct.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(freemo_project_flags INTERFACE -Wno-restrict)
endif()
if(FREEMO_SANITIZE)
  # -O1 -g1 (after the build type's flags, so it wins): instrumented Eigen code compiles many times slower at -O2/-O3
  # with full debug info, and -O1 with line tables is what the sanitizers' documentation recommends.
  target_compile_options(freemo_project_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all
                         -fno-omit-frame-pointer -O1 -g1)
  target_link_options(freemo_project_flags INTERFACE -fsanitize=address,undefined)
endif()

if(FREEMO_BUILD_TESTS)
  enable_testing()  # before the examples, which register tests of their own
endif()
if(FREEMO_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(FREEMO_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(FREEMO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
