#!/usr/bin/env bash
# Builds the libFuzzer programs of tests/fuzz/ in build-fuzz/ (clang, -DFREEMO_BUILD_FUZZERS=ON) and runs each
# harness for SECONDS, then prints one row per harness: executions, executions per second, coverage (libFuzzer's
# final cov: and ft: counts), corpus size (libFuzzer's corp: inputs/bytes), and findings (crash-, leak-, timeout-,
# oom- and slow-unit- files).
#
# Usage: bash tests/fuzz/run_fuzzers.sh SECONDS [harness...]       (default: every harness)
# Environment: FUZZ_JOBS    harnesses run at once (default 1)
#              FUZZ_MAX_LEN libFuzzer's -max_len for every harness (default: max_len below, per harness)
#              FUZZ_FLAGS   further libFuzzer flags
# Each harness grows its working corpus in build-fuzz/corpus/<harness>/ (seeded from tests/fuzz/corpus/<harness>/,
# kept between runs) and leaves findings and its log in build-fuzz/findings/<harness>/. A finding's input goes into
# tests/fuzz/corpus/<harness>/regression-<what> once the parser is fixed, so the replay test keeps covering it.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ $# -lt 1 ] || ! [[ $1 =~ ^[0-9]+$ ]]; then
  echo "usage: bash tests/fuzz/run_fuzzers.sh SECONDS [harness...]" >&2
  exit 2
fi
seconds=$1; shift
all=(audio bvh checkpoint csv json_motion manifest norm_stats npy openpose textgrid torch)
harnesses=("$@")
[ ${#harnesses[@]} -eq 0 ] && harnesses=("${all[@]}")
build=build-fuzz
# Inputs are kept small (bytes) so each harness runs many times a second; every seed's structure fits (a longer seed
# is cut to this length for mutation, and the replay test still reads it whole).
declare -A max_len=([audio]=2048 [bvh]=1024 [checkpoint]=1024 [csv]=512 [json_motion]=2048 [manifest]=512
                    [norm_stats]=512 [npy]=512 [openpose]=2048 [textgrid]=1024 [torch]=4096)
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)

echo "== configure $build (clang, FREEMO_BUILD_FUZZERS=ON)"
mkdir -p "$build"
cmake -S . -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++ \
  -DFREEMO_BUILD_FUZZERS=ON -DFREEMO_BUILD_BENCHMARKS=OFF -DFREEMO_BUILD_EXAMPLES=OFF >"$build/configure.log" 2>&1 ||
  { cat "$build/configure.log"; exit 1; }
echo "== build ${harnesses[*]}"
cmake --build "$build" -j "${FUZZ_BUILD_JOBS:-1}" --target "${harnesses[@]/#/fuzz_}"

run_one() {
  local h=$1 corpus=$build/corpus/$1 out=$build/findings/$1
  mkdir -p "$corpus" "$out"
  cp -n tests/fuzz/corpus/"$h"/* "$corpus"/ 2>/dev/null || true
  local len=(-max_len="${FUZZ_MAX_LEN:-${max_len[$h]:-4096}}")
  # -artifact_prefix: findings land in $out; the corpus folder receives the new interesting inputs.
  # shellcheck disable=SC2086
  (cd "$out" && nice -n 10 "../../bin/fuzz_$h" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
    -print_final_stats=1 -artifact_prefix=./ "${len[@]}" ${FUZZ_FLAGS:-} "../../corpus/$h" >"run.log" 2>&1) || true
}

# libsndfile's own leak on malformed Ogg Vorbis streams is not a finding of the kit (lsan-libsndfile.supp).
suppressions="suppressions=$PWD/tests/fuzz/lsan-libsndfile.supp:print_suppressions=0"
export LSAN_OPTIONS="$suppressions${LSAN_OPTIONS:+:$LSAN_OPTIONS}"

pids=()
for h in "${harnesses[@]}"; do
  run_one "$h" &
  pids+=($!)
  while [ "$(jobs -rp | wc -l)" -ge "${FUZZ_JOBS:-1}" ]; do wait -n || true; done
done
wait

printf '\n%-12s %12s %9s %7s %8s %12s  %s\n' harness executions exec/s cov ft corpus findings
for h in "${harnesses[@]}"; do
  log=$build/findings/$h/run.log
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | grep -E ' cov: ' | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  size=$(sed -n 's/.* corp: \([0-9]*\/[0-9A-Za-z]*\).*/\1/p' <<<"$last")  # inputs kept / their bytes
  findings=$(find "$build/findings/$h" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o \
    -name 'oom-*' -o -name 'slow-unit-*' \) | wc -l)
  printf '%-12s %12s %9s %7s %8s %12s  %s\n' "$h" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "$size" "$findings"
done
