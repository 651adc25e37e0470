#!/usr/bin/env bash
# Trains the small FreeMo on the real ZEGGS take (prepare.sh: its first 40 s for training, the last 10 s for
# validation), logs every step's loss terms to OUT_DIR/losses.csv, prints the time, and draws the loss curves
# (plot_losses.py -> OUT_DIR/zeggs_losses.svg; docs/images/zeggs_losses.svg is one such run).
# Usage: bash examples/zeggs/train.sh [DATA_DIR] [OUT_DIR]    env: STEPS (default 2000), VALIDATE_EVERY (default 100),
#        THREADS (default 2), EXTRA (more `freemo train` options, e.g. "--no-rhythm-loss" or "--label-scale K"),
#        MODEL (default zeggs.freemo). The switch labels use the official auto_label thresholds.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${1:-${FREEMO_DATA:-$root/../shared/data}}
out=${2:-$root/build/zeggs}
freemo=${FREEMO:-$root/build/bin/freemo}
steps=${STEPS:-2000}
every=${VALIDATE_EVERY:-100}
model=${MODEL:-zeggs.freemo}
FREEMO=$freemo bash "$root/examples/zeggs/prepare.sh" "$data" "$out"
start=$(date +%s.%N)
# shellcheck disable=SC2086
"$freemo" train --manifest "$out/manifest.txt" --preset small --batch 16 --steps "$steps" --seed 1 \
  --threads "${THREADS:-2}" --validate-every "$every" --checkpoint-every 0 --log "$out/${model%.freemo}_losses.csv" \
  --no-progress ${EXTRA:-} -o "$out/$model" 2>&1 | tee "$out/${model%.freemo}_train.log"
end=$(date +%s.%N)
echo "train.sh: $steps steps in $(/usr/bin/python3 -c "print(round($end - $start, 1))") s -> $out/$model"
/usr/bin/python3 "$root/examples/zeggs/plot_losses.py" "$out/${model%.freemo}_losses.csv" "$out/${model%.freemo}_losses.svg"
