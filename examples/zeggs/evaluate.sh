#!/usr/bin/env bash
# The ZEGGS evaluation of docs/results.md, end to end: trains FreeMo (small preset) on the first 40 s of the real
# ZEGGS take for 2000 and 4000 steps, the deterministic regression baseline (`--no-vae`) for the same steps, the
# paper's Table 5 ablations (500 steps: full, without L_r, without L_reg), the model and the baseline again with the
# annealed loss weights at strength within the run (--anneal-decay 0.998), and runs `freemo eval` on the last 10 s,
# with and without the official seam smoothing. A model already in OUT_DIR is reused (training is deterministic:
# the same command gives the same file), so an interrupted run can be started again.
# Usage: bash examples/zeggs/evaluate.sh [DATA_DIR] [OUT_DIR]    env: FREEMO (default build/bin/freemo)
# About 23 min on 2 cores (22 min 37 s measured from nothing); the reports: OUT_DIR/eval_*.md, the FGD autoencoder they use: OUT_DIR/fgd_encoder.freemo
# (the fixed protocol freemo-fgd-v1 on the training split's windows, seed 1; the same file every run).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${1:-${FREEMO_DATA:-$root/../shared/data}}
out=${2:-$root/build/zeggs}
freemo=${FREEMO:-$root/build/bin/freemo}
export FREEMO=$freemo  # for prepare.sh
bash "$root/examples/zeggs/prepare.sh" "$data" "$out"

# train NAME STEPS [freemo train options...]: OUT_DIR/NAME.freemo, the recipe of train.sh (batch 16, seed 1, the
# official switch-label thresholds).
train() {
  local name=$1 steps=$2
  shift 2
  local model=$out/$name.freemo
  if [[ -f $model ]]; then echo "evaluate.sh: $model exists, reused"; return; fi
  local start
  start=$(date +%s)
  "$freemo" train --manifest "$out/manifest.txt" --preset small --batch 16 --steps "$steps" --seed 1 --threads 1 \
    --validate-every 500 --checkpoint-every 0 --log "$out/${name}_losses.csv" --no-progress \
    "$@" -o "$model.part" > "$out/${name}_train.log" 2>&1
  mv "$model.part" "$model"
  echo "evaluate.sh: $name ($steps steps) in $(( $(date +%s) - start )) s"
}
# resume NAME FROM STEPS: NAME.freemo = FROM.freemo continued to STEPS (equal to an uninterrupted run, bit for bit)
resume() {
  local name=$1 from=$2 steps=$3 model=$out/$1.freemo
  if [[ -f $model ]]; then echo "evaluate.sh: $model exists, reused"; return; fi
  cp "$out/$from.freemo" "$model.part"
  "$freemo" train --resume --steps "$steps" --threads 1 --validate-every 500 --checkpoint-every 0 --no-progress \
    -o "$model.part" > "$out/${name}_train.log" 2>&1
  mv "$model.part" "$model"
  echo "evaluate.sh: $name (resumed to $steps steps)"
}

# Two runs at a time, one thread each (the two cores).
train zeggs2000 2000 & train novae2000 2000 --no-vae & wait
resume zeggs4000 zeggs2000 4000 & resume novae4000 novae2000 4000 & wait
# The same recipe with the annealed loss weights (KL and velocity) at strength within the run: --anneal-decay 0.998
# gives 86 % of them at step 1000, where the paper-era schedule (0.99995, made for 50000 steps) gives 5 %.
train zeggs_a998_2000 2000 --anneal-decay 0.998 & train novae_a998_2000 2000 --no-vae --anneal-decay 0.998 & wait
resume zeggs_a998_4000 zeggs_a998_2000 4000 & resume novae_a998_4000 novae_a998_2000 4000 & wait
train abl500 500 & train abl500_no_rhythm 500 --no-rhythm-loss & wait
train abl500_no_reg 500 --no-reg-loss

cd "$out"
for steps in 2000 4000; do
  "$freemo" eval --model "zeggs$steps.freemo" --regression "novae$steps.freemo" --manifest eval_manifest.txt \
    --split test --samples 64 --save-fgd-encoder fgd_encoder.freemo --no-progress -o "eval_$steps.md"
  "$freemo" eval --model "zeggs$steps.freemo" --regression "novae$steps.freemo" --manifest eval_manifest.txt \
    --split test --samples 64 --smooth-seams --no-progress -o "eval_${steps}_smoothed.md"
  # The prosody switch at the training windows' c = 1 rate (508 of the 726 labelled) instead of its median rule.
  "$freemo" eval --model "zeggs$steps.freemo" --regression "novae$steps.freemo" --manifest eval_manifest.txt \
    --split test --samples 64 --switch-rate 0.6997 --smooth-seams --no-progress -o "eval_${steps}_rate_smoothed.md"
done
for steps in 2000 4000; do
  "$freemo" eval --model "zeggs_a998_$steps.freemo" --regression "novae_a998_$steps.freemo" \
    --manifest eval_manifest.txt --split test --samples 64 --no-progress -o "eval_a998_$steps.md"
  "$freemo" eval --model "zeggs_a998_$steps.freemo" --regression "novae_a998_$steps.freemo" \
    --manifest eval_manifest.txt --split test --samples 64 --smooth-seams --quality-views --no-progress \
    -o "eval_a998_${steps}_smoothed.md"
done
# What the classifier tells the model's windows by (--quality-views), the rows' sequences kept as .npy files, and
# the model on its own training clip (--split train: the audio it was fitted to).
"$freemo" eval --model zeggs4000.freemo --regression novae4000.freemo --manifest eval_manifest.txt \
  --split test --samples 64 --smooth-seams --quality-views --save-samples samples_4000_smoothed --no-progress \
  -o eval_4000_views.md
"$freemo" eval --model zeggs4000.freemo --regression novae4000.freemo --manifest eval_manifest.txt \
  --split train --samples 64 --smooth-seams --quality-views --no-progress -o eval_4000_train_clip.md
"$freemo" eval --model abl500.freemo --ablation-no-rhythm abl500_no_rhythm.freemo --ablation-no-reg abl500_no_reg.freemo \
  --manifest eval_manifest.txt --split test --samples 64 --no-progress -o eval_ablations_500.md
echo "evaluate.sh: reports in $out: eval_{2000,4000}{,_smoothed,_rate_smoothed}.md" \
  "eval_a998_{2000,4000}{,_smoothed}.md eval_4000_views.md eval_4000_train_clip.md eval_ablations_500.md"
