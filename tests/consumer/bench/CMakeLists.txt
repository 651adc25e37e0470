# A project outside the kit that benchmarks a model of its own against the installed package: what a user's
# CMakeLists.txt for a generator benchmark looks like (docs/benchmarking.md).
cmake_minimum_required(VERSION 3.25)
project(freemo_consumer_bench LANGUAGES CXX)
find_package(freemo 0.1 CONFIG REQUIRED COMPONENTS bench)
freemo_add_generator_benchmark(consumer_bench main.cpp)
