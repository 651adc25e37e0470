#!/usr/bin/env bash
# Builds and runs the whole test suite in two passes, each test in one of them:
#   1. a Release build of everything a user runs (the command-line program and its tests, the examples and their
#      tests, the Python module, the benchmarks, so they are known to compile) with the compile-fail and package
#      tests, and without the unit tests (-DFREEMO_UNIT_TESTS=OFF);
#   2. the kit's unit tests (tests/, with the fuzz corpus replay) built once, under AddressSanitizer +
#      UndefinedBehaviorSanitizer (optimised at -O1, CMakeLists.txt).
# Compiling is nearly all of the command's time; building and running the unit tests a second time, uninstrumented,
# took a quarter of it (the whole command: 51 CPU-minutes with it, 37 without, 2026-12-25), and their Release build
# stays one switch away:
# `cmake -S . -B build -DCMAKE_BUILD_TYPE=Release && cmake --build build && ctest --test-dir build`.
# Build trees: build/ and build-sanitize/.
# Usage: bash tests/run.sh            (from the repository root; needs the packages of install-deps.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)

run_suite() {
  local dir=$1; shift
  mkdir -p "$dir"
  echo "== configure $dir ($*)"
  cmake -S . -B "$dir" "${generator[@]}" "$@" >"$dir/configure.log" 2>&1 || { cat "$dir/configure.log"; exit 1; }
  echo "== build $dir"
  cmake --build "$dir" -j "$jobs"
  echo "== test $dir"
  ctest --test-dir "$dir" --output-on-failure -j "$jobs"
}

# FREEMO_MPI=ON: MPI must be found, so the data-parallel training and its tests (cli.mpi.*) cannot be left out; the
# sanitizer pass configures without MPI, so the kit is also built and tested as a user without MPI has it.
# FREEMO_PYTHON=ON likewise: the Python module and its tests (python.bindings) cannot be left out.
run_suite build -DCMAKE_BUILD_TYPE=Release -DFREEMO_MPI=ON -DFREEMO_PYTHON=ON -DFREEMO_UNIT_TESTS=OFF
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  run_suite build-sanitize -DCMAKE_BUILD_TYPE=Release -DFREEMO_SANITIZE=ON -DFREEMO_MPI=OFF \
  -DFREEMO_BUILD_BENCHMARKS=OFF -DFREEMO_BUILD_EXAMPLES=OFF
echo "== all tests passed: the programs, examples and package in Release, the unit tests under the sanitizers"
