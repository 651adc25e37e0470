#!/usr/bin/env bash
# Builds and runs the whole test suite in a Release build (with the benchmarks and examples, so they are known to
# compile, and the command-line tests), then builds and runs the kit's unit tests (tests/) again under
# AddressSanitizer + UndefinedBehaviorSanitizer. The sanitizer pass leaves out the command-line program and its tests:
# they exercise the same headers the unit tests do, and compiling the program's ten translation units a second time,
# instrumented, would take a third of the whole command. Build trees: build/ and build-sanitize/.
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
run_suite build -DCMAKE_BUILD_TYPE=Release -DFREEMO_MPI=ON -DFREEMO_PYTHON=ON
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  run_suite build-sanitize -DCMAKE_BUILD_TYPE=Release -DFREEMO_SANITIZE=ON -DFREEMO_MPI=OFF \
  -DFREEMO_BUILD_BENCHMARKS=OFF -DFREEMO_BUILD_EXAMPLES=OFF
echo "== all tests passed: the whole suite in Release, the unit tests under the sanitizers"
