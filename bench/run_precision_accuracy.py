#!/usr/bin/python3
"""How close bf16 training stays to fp32: trains the small preset on the synthetic set (examples/synthetic) twice,
the same run in fp32 and in bf16 (`freemo train --precision`), and compares their losses, then generates the bundled
speech clip with each trained model in both precisions. Prints a markdown table (docs/performance.md, "bf16").

  bench/run_precision_accuracy.py [--steps 1000] [--build-dir build]

The two runs differ only in --precision: the same seed, data order, noise and shards, so the loss curves start
identical and drift apart only through the products' rounding. Compared: the mean training loss over the last 100
steps, and every validation pass (fixed batches, the same at each pass). Target: the loss after 1000 steps within 2 %
of the fp32 run's. Needs build/bin/freemo and a CPU with AVX512_BF16.
"""

import argparse
import csv
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import PEER_PYTHON, REPO, cpu_model, log  # noqa: E402


def run(cmd):
    log("$ " + " ".join(cmd))
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def read_log(path):
    train, val = {}, {}
    with open(path, encoding="utf-8") as f:
        for row in csv.DictReader(f):
            (train if row["kind"] == "train" else val)[int(row["step"])] = float(row["total"])
    return train, val


def relative(a, b):
    return abs(a - b) / abs(b) if b else float("inf")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"))
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    freemo = os.path.join(args.build_dir, "bin", "freemo")
    work = os.path.join(args.build_dir, "precision-accuracy")
    os.makedirs(work, exist_ok=True)
    data = os.path.join(args.build_dir, "synthetic")
    if not os.path.exists(os.path.join(data, "manifest.txt")):
        run([PEER_PYTHON, os.path.join(REPO, "examples", "synthetic", "make_dataset.py"), data])

    logs, models = {}, {}
    for precision in ("fp32", "bf16"):
        models[precision] = os.path.join(work, f"{precision}.freemo")
        logs[precision] = os.path.join(work, f"{precision}-losses.csv")
        run([freemo, "train", "--manifest", os.path.join(data, "manifest.txt"), "--preset", "small", "--batch", "32",
             "--steps", str(args.steps), "--lr", "5e-4", "--seed", "1", "--threads", str(args.threads),
             "--validate-every", "250", "--checkpoint-every", "0", "--log", logs[precision], "--slim",
             "--no-progress", "--precision", precision, "-o", models[precision]])
    (t32, v32), (t16, v16) = read_log(logs["fp32"]), read_log(logs["bf16"])
    last = sorted(t32)[-100:]
    mean32 = sum(t32[s] for s in last) / len(last)
    mean16 = sum(t16[s] for s in last) / len(last)

    lines = [f"## bf16 against fp32: {args.steps} training steps of the small preset on the synthetic set", "",
             f"- CPU: {cpu_model()}; `freemo train --preset small --batch 32 --lr 5e-4 --seed 1 --threads "
             f"{args.threads} --precision fp32|bf16`", "",
             "| measure | fp32 | bf16 | relative difference |", "|---|---:|---:|---:|",
             f"| first step's loss | {t32[min(t32)]:.4f} | {t16[min(t16)]:.4f} | "
             f"{relative(t16[min(t16)], t32[min(t32)]):.2%} |",
             f"| mean training loss, steps {last[0]}–{last[-1]} | {mean32:.4f} | {mean16:.4f} | "
             f"{relative(mean16, mean32):.2%} |"]
    for s in sorted(v32):
        if s in v16:
            lines.append(f"| validation loss at step {s} | {v32[s]:.4f} | {v16[s]:.4f} | {relative(v16[s], v32[s]):.2%} |")
    final = max(s for s in v32 if s in v16)
    ok = relative(v16[final], v32[final]) <= 0.02
    lines += ["", f"target (validation loss after {final} steps within 2 % of fp32's): {'met' if ok else 'missed'}"]

    # Each trained model generates the bundled clip in both precisions (the same seed and codes).
    wav = os.path.join(REPO, "examples", "bundled", "speech.wav")
    outs = {}
    for trained in ("fp32", "bf16"):
        for precision in ("fp32", "bf16"):
            out = os.path.join(work, f"{trained}-model-{precision}.npy")
            run([freemo, "generate", wav, "--model", models[trained], "--samples", "8", "--seed", "3", "--switch",
                 "manual:" + "100" * 20, "--precision", precision, "-o", out])
            outs[trained, precision] = out
    diff = subprocess.run([PEER_PYTHON, "-c", (
        "import sys, numpy as np\n"
        "a, b = np.load(sys.argv[1]).astype(np.float64), np.load(sys.argv[2]).astype(np.float64)\n"
        "print(np.linalg.norm(a - b) / np.linalg.norm(a), "
        "np.linalg.norm(a[:, :25] - b[:, :25]) / np.linalg.norm(a[:, :25]))\n"), outs["fp32", "fp32"],
        outs["fp32", "bf16"]], check=True, capture_output=True, text=True).stdout.split()
    lines += ["", f"generation of the bundled clip (8 samples) with the fp32-trained model, bf16 against fp32: "
              f"relative error {float(diff[0]):.2%} over the clip, {float(diff[1]):.2%} in its first chunk; the "
              f"bf16-trained model generated in fp32 and in bf16 too (files in {work})"]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
