#!/usr/bin/env bash
# Prepares the real ZEGGS take (DATA_DIR/zeggs/067_Speech_2_part1: 50 s of motion capture and speech, docs/data.md) for
# `freemo train` and `freemo eval`: the BVH mapped to FreeMo's 54 points, projected to 2D, at 25 fps
# (`freemo convert`, docs/motion.md), then motion and audio cut into train = [0, 40 s) and val = [40 s, 50 s).
# The capture skeleton has no nose, eyes or ears: the nose is approximated on the head's axis (--approximate-nose),
# since localisation divides by the neck-nose distance; the eyes and ears stay missing (NaN in the .npy files), and
# training and evaluation leave them out.
# Writes OUT_DIR/{train,val}.{npy,wav}, OUT_DIR/manifest.txt (train + val, for training) and
# OUT_DIR/eval_manifest.txt (the same clips, the last 10 s as `test`, for evaluation). Nothing is written into the
# repository: the data's licence (ZEGGS: CC BY-NC-ND 4.0) forbids redistributing it or derivatives.
# Usage: bash examples/zeggs/prepare.sh [DATA_DIR] [OUT_DIR]
#   DATA_DIR  default $FREEMO_DATA, else ../shared/data beside the repository
#   OUT_DIR   default build/zeggs;  FREEMO: the freemo program (default build/bin/freemo)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
data=${1:-${FREEMO_DATA:-$root/../shared/data}}
out=${2:-$root/build/zeggs}
freemo=${FREEMO:-$root/build/bin/freemo}
take=$data/zeggs/067_Speech_2_part1
for f in "$take.bvh" "$take.wav"; do
  [[ -f $f ]] || { echo "prepare.sh: $f not found (set FREEMO_DATA or pass DATA_DIR)" >&2; exit 1; }
done
[[ -x $freemo ]] || { echo "prepare.sh: $freemo not found (build freemo_cli or set FREEMO)" >&2; exit 1; }
command -v sox >/dev/null || { echo "prepare.sh: needs sox" >&2; exit 1; }
mkdir -p "$out"
"$freemo" convert "$take.bvh" -o "$out/full.npy" --skeleton freemo54 --to-2d --fps 25 \
  --approximate-nose
# 25 fps: frames [0, 1000) = [0, 40 s), [1000, 1250) = [40 s, 50 s)
/usr/bin/python3 - "$out" <<'PY'
import sys, numpy as np
out = sys.argv[1]
m = np.load(out + "/full.npy")
if m.ndim == 3:  # (frames, 54, 2) -> (frames, 108), x and y interleaved
    m = m.reshape(m.shape[0], -1)
assert m.ndim == 2 and m.shape[1] == 108 and m.shape[0] >= 1250, m.shape
np.save(out + "/train.npy", m[:1000])
np.save(out + "/val.npy", m[1000:1250])
print("prepare.sh: motion", m.shape, "-> train", m[:1000].shape, "val", m[1000:1250].shape)
PY
sox "$take.wav" "$out/train.wav" trim 0 40
sox "$take.wav" "$out/val.wav" trim 40 10
printf 'train.wav train.npy train\nval.wav val.npy val\n' > "$out/manifest.txt"
printf 'train.wav train.npy train\nval.wav val.npy test\n' > "$out/eval_manifest.txt"
echo "prepare.sh: wrote $out/manifest.txt (train [0, 40 s), val [40 s, 50 s)) and $out/eval_manifest.txt (test [40 s, 50 s))"
