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
# Optional: data-parallel training on MPI (freemo::mpi, `mpirun ... freemo train`); on by default where MPI is found,
# and with -DFREEMO_MPI=ON a configure error where it is not.
find_package(MPI COMPONENTS CXX QUIET)
option(FREEMO_MPI "Build freemo::mpi and the command-line program's data-parallel training on MPI" ${MPI_CXX_FOUND})
if(FREEMO_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "FREEMO_MPI is ON but no MPI for C++ was found (Debian: apt-get install libopenmpi-dev "
                      "openmpi-bin; or configure with -DFREEMO_MPI=OFF)")
endif()

# ---- the kit: INTERFACE targets a consumer picks ----------------------------------------------
# Each target is a set of headers and the libraries they need; it builds on the targets before it and covers their
# headers too. freemo::freemo is everything but Cairo's part of the renderer, the MPI reducer and the benchmarks;
# freemo::render (only where Cairo is found) adds the first, freemo::mpi (only with FREEMO_MPI) the second,
# freemo::bench (only where Google Benchmark is found) the third.
# Headers by target (paths under include/freemo/; a file named in full wins over its folder):
#   freemo::nn      core/ nn/ optim/ io/ text/ model/ freemo.hpp nn.hpp optim.hpp version.hpp
#   freemo::audio   audio/ model/switch.hpp model/switch_prosody.hpp model/switch_spec.hpp
#   freemo::motion  motion/ eval/ render/ model/generate.hpp model/train.hpp model/trained.hpp
#                   model/official_checkpoint.hpp
#   freemo::render  render/cairo_frame.hpp render/video.hpp
#   freemo::mpi     distributed/
#   freemo::bench   bench/
# freemo::nn        Eigen, xtensor, Threads: layers, models, optimisers, checkpoints, .npy, TextGrids and the model
#                   policies (the paper model, its objective, switch codes from labels or keywords).
# freemo::audio     + FFTW, libsndfile, libsoxr: audio files, MFCC, onsets, prosody, the switch detectors on audio.
# freemo::motion    + nlohmann-json: motion files, datasets (which read audio, hence audio below motion), metrics,
#                   training and generation, and the renderer's scenes, panels, web page and ffmpeg process.
# freemo::render    + Cairo (defines FREEMO_RENDER_WITH_CAIRO): video and GIF frames.
# freemo::mpi       freemo::nn + MPI (only with FREEMO_MPI): the trainer's gradient reducer on MPI ranks.
# freemo::bench     freemo::motion + Google Benchmark (only where it is found): micro-benchmarks of composed models
#                   and the CMake function freemo_add_generator_benchmark (cmake/freemoBench.cmake).
# The same table is in cmake/freemoConfig.cmake.in; tests/consumer/check_target_headers.py (test
# package.component_headers) checks both against the include graph and these targets' libraries.
add_library(freemo_nn INTERFACE)
add_library(freemo::nn ALIAS freemo_nn)
set_target_properties(freemo_nn PROPERTIES EXPORT_NAME nn)
target_compile_features(freemo_nn INTERFACE cxx_std_20)
target_include_directories(freemo_nn INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(freemo_nn INTERFACE Eigen3::Eigen xtensor Threads::Threads)

add_library(freemo_audio INTERFACE)
add_library(freemo::audio ALIAS freemo_audio)
set_target_properties(freemo_audio PROPERTIES EXPORT_NAME audio)
target_link_libraries(freemo_audio INTERFACE freemo_nn FFTW3::fftw3f FFTW3::fftw3 SndFile::sndfile Soxr::soxr)

add_library(freemo_motion INTERFACE)
add_library(freemo::motion ALIAS freemo_motion)
set_target_properties(freemo_motion PROPERTIES EXPORT_NAME motion)
target_link_libraries(freemo_motion INTERFACE freemo_audio nlohmann_json::nlohmann_json)

add_library(freemo INTERFACE)
add_library(freemo::freemo ALIAS freemo)
target_link_libraries(freemo INTERFACE freemo_motion)

# One export set per target, so that the package config loads (and finds the libraries of) only what is asked for.
install(TARGETS freemo_nn EXPORT freemoNnTargets)
install(TARGETS freemo_audio EXPORT freemoAudioTargets)
install(TARGETS freemo_motion EXPORT freemoMotionTargets)
install(TARGETS freemo EXPORT freemoTargets)
set(_freemo_export_sets freemoNnTargets freemoAudioTargets freemoMotionTargets freemoTargets)

if(Cairo_FOUND)
  add_library(freemo_render INTERFACE)
  add_library(freemo::render ALIAS freemo_render)
  set_target_properties(freemo_render PROPERTIES EXPORT_NAME render)
  target_link_libraries(freemo_render INTERFACE freemo_motion Cairo::cairo)
  target_compile_definitions(freemo_render INTERFACE FREEMO_RENDER_WITH_CAIRO=1)
  install(TARGETS freemo_render EXPORT freemoRenderTargets)
  list(APPEND _freemo_export_sets freemoRenderTargets)
endif()
set(FREEMO_WITH_CAIRO ${Cairo_FOUND})
if(FREEMO_MPI)
  add_library(freemo_mpi INTERFACE)
  add_library(freemo::mpi ALIAS freemo_mpi)
  set_target_properties(freemo_mpi PROPERTIES EXPORT_NAME mpi)
  target_link_libraries(freemo_mpi INTERFACE freemo_nn MPI::MPI_CXX)
  install(TARGETS freemo_mpi EXPORT freemoMpiTargets)
  list(APPEND _freemo_export_sets freemoMpiTargets)
endif()
set(FREEMO_WITH_MPI ${FREEMO_MPI})
find_package(benchmark QUIET)  # optional: only freemo/bench/ needs it
if(benchmark_FOUND)
  add_library(freemo_bench INTERFACE)
  add_library(freemo::bench ALIAS freemo_bench)
  set_target_properties(freemo_bench PROPERTIES EXPORT_NAME bench)
  target_link_libraries(freemo_bench INTERFACE freemo_motion benchmark::benchmark)
  install(TARGETS freemo_bench EXPORT freemoBenchTargets)
  list(APPEND _freemo_export_sets freemoBenchTargets)
  include(cmake/freemoBench.cmake)  # freemo_add_generator_benchmark, in the kit's tree as in the package
  set(FREEMO_WITH_BENCH TRUE)
else()
  set(FREEMO_WITH_BENCH FALSE)
endif()
install(DIRECTORY include/freemo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(FREEMO_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/freemo)
foreach(_set IN LISTS _freemo_export_sets)
  install(EXPORT ${_set} NAMESPACE freemo:: DESTINATION ${FREEMO_CMAKE_DIR})
  export(EXPORT ${_set} NAMESPACE freemo:: FILE "${PROJECT_BINARY_DIR}/${_set}.cmake")
endforeach()
configure_package_config_file(cmake/freemoConfig.cmake.in "${PROJECT_BINARY_DIR}/freemoConfig.cmake"
  INSTALL_DESTINATION ${FREEMO_CMAKE_DIR})
# Header-only: the package fits any architecture, so the version file must not pin the pointer size.
set(FREEMO_SIZEOF_VOID_P ${CMAKE_SIZEOF_VOID_P})
unset(CMAKE_SIZEOF_VOID_P)
write_basic_package_version_file("${PROJECT_BINARY_DIR}/freemoConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
set(CMAKE_SIZEOF_VOID_P ${FREEMO_SIZEOF_VOID_P})
install(FILES "${PROJECT_BINARY_DIR}/freemoConfig.cmake" "${PROJECT_BINARY_DIR}/freemoConfigVersion.cmake"
              cmake/FindFFTW3.cmake cmake/FindSndFile.cmake cmake/FindSoxr.cmake cmake/FindCairo.cmake
              cmake/freemoBench.cmake DESTINATION ${FREEMO_CMAKE_DIR})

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
  # UBSan without its null, alignment, vptr and pointer-overflow checks: a check on every pointer use and every
  # pointer addition of Eigen's inlined kernels made the instrumented tests compile 1.5x as long (measured on
  # test_generate.cpp: 52 s with them, 35 s without, ASan alone 36 s), and AddressSanitizer already stops at what
  # they would mostly catch (a null dereference, an access outside an object); the kit has no virtual functions in
  # the model path. The other UBSan checks (integer overflow, shifts, bounds of arrays, bool and enum values,
  # division by zero, unreachable code, missing returns) stay.
  target_compile_options(freemo_project_flags INTERFACE -fsanitize=address,undefined
                         -fno-sanitize=null,alignment,vptr,pointer-overflow -fno-sanitize-recover=all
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
