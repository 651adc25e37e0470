#!/usr/bin/env bash
# The main job: builds bin/freemo, generates body motion for the bundled speech clip with the bundled model, and
# writes a video with the speech and an offline web page to watch it.
# Usage: bash examples/main-job.sh [BUILD_DIR]      (default build; needs the packages of install-deps.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
cmake -S . -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" --target freemo_cli -j "$(nproc)"
out="$build/main-job"
mkdir -p "$out"
speech=examples/bundled/speech.wav
"$build/bin/freemo" generate "$speech" --textgrid examples/bundled/speech.TextGrid --samples 4 --seed 1 \
  -o "$out/motion.npy"
"$build/bin/freemo" render "$out/motion.npy" --audio "$speech" --samples 0,1 -o "$out/motion.mp4"
"$build/bin/freemo" render "$out/motion.npy" --audio "$speech" -o "$out/motion.html"
echo
echo "Watch the generated motion with its speech:"
echo "  video:    $out/motion.mp4"
echo "  web page: $out/motion.html   (works offline; play, pause, scrub, choose a sample)"
echo "  motion:   $out/motion.npy    (4 samples x frames x 108, localised units)"
