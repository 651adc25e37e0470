# Google Benchmark programs; each lands in <build>/bin. bench/run_layer_benchmarks.py runs them with the PyTorch peer.
find_package(benchmark REQUIRED)

add_executable(bench_layers bench_layers.cpp)
target_link_libraries(bench_layers PRIVATE freemo::freemo benchmark::benchmark freemo_project_flags)
# GCC 12 at -O3 reports a false -Wrestrict inside libstdc++'s `const char* + std::string&&` (GCC bug 105651, fixed
# in GCC 13) when it inlines the layers' type_name() string building; the code is correct.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(bench_layers PRIVATE -Wno-restrict)
endif()

# MFCC front end (bench/run_mfcc_benchmarks.py runs it with its peers).
add_executable(bench_mfcc bench_mfcc.cpp)
target_link_libraries(bench_mfcc PRIVATE freemo::freemo benchmark::benchmark freemo_project_flags)

# The paper model end to end: generation steps and a training step (bench/run_model_benchmarks.py runs it with the
# PyTorch peer bench/peer_pytorch_model.py).
add_executable(bench_model bench_model.cpp)
target_link_libraries(bench_model PRIVATE freemo::bench freemo_project_flags)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(bench_model PRIVATE -Wno-restrict)
endif()

# Generators side by side: the paper and small presets and the extensions of examples/extend/ at the paper's sizes,
# each case of freemo/bench/generator_benchmarks.hpp (bench/run_generator_benchmarks.py prints the table,
# docs/benchmarking.md). Built as a user builds such a program: freemo_add_generator_benchmark
# (cmake/freemoBench.cmake).
if(FREEMO_NATIVE)
  freemo_add_generator_benchmark(bench_generators bench_generators.cpp)
else()
  freemo_add_generator_benchmark(bench_generators bench_generators.cpp PORTABLE)
endif()
target_link_libraries(bench_generators PRIVATE freemo_project_flags)
target_include_directories(bench_generators PRIVATE "${PROJECT_SOURCE_DIR}/examples/extend")
