# freemo_add_generator_benchmark(<target> <source>... [PORTABLE])
#
# A Google Benchmark program of generator benchmarks (freemo/bench/generator_benchmarks.hpp, docs/benchmarking.md):
# the executable <target> from the sources, linked to freemo::bench (the kit's model, training and generation headers
# and Google Benchmark). The package defines it with freemo::bench (find_package(freemo COMPONENTS bench), where the
# kit was installed with Google Benchmark and it is found); the kit's own tree defines it likewise.
#
# Timings need an optimised build for this CPU, so the program gets -march=native (unless PORTABLE, or the compiler
# lacks it; GCC 12 then also gets -Wno-maybe-uninitialized -Wno-uninitialized -Wno-restrict, false positives of its
# AVX-512 headers and libstdc++, GCC bugs 105593 and 105651) and, in a project without a build type, -O3 and NDEBUG.
# A Debug build still builds, with a warning.
include_guard(GLOBAL)
include(CheckCXXCompilerFlag)

function(freemo_add_generator_benchmark target)
  cmake_parse_arguments(PARSE_ARGV 1 _freemo_gb "PORTABLE" "" "")
  if(NOT _freemo_gb_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "freemo_add_generator_benchmark(${target}): give the program's source files")
  endif()
  if(NOT TARGET freemo::bench)
    message(FATAL_ERROR "freemo_add_generator_benchmark(${target}): there is no freemo::bench (it needs Google "
                        "Benchmark; Debian: apt-get install libbenchmark-dev)")
  endif()
  add_executable(${target} ${_freemo_gb_UNPARSED_ARGUMENTS})
  target_link_libraries(${target} PRIVATE freemo::bench)
  if(NOT _freemo_gb_PORTABLE)
    check_cxx_compiler_flag(-march=native FREEMO_BENCH_HAS_MARCH_NATIVE)
    if(FREEMO_BENCH_HAS_MARCH_NATIVE)
      target_compile_options(${target} PRIVATE -march=native)
      if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
        target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized -Wno-uninitialized -Wno-restrict)
      endif()
    endif()
  endif()
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    target_compile_options(${target} PRIVATE -O3)
    target_compile_definitions(${target} PRIVATE NDEBUG)
  elseif(CMAKE_BUILD_TYPE STREQUAL "Debug")
    message(WARNING "freemo_add_generator_benchmark(${target}): a Debug build times unoptimised code; configure with "
                    "-DCMAKE_BUILD_TYPE=Release for numbers worth reading")
  endif()
endfunction()
