#!/usr/bin/python3
"""How close bf16 training stays to fp32: trains the small preset on the synthetic set (examples/synthetic) in fp32
and in bf16 (`freemo train --precision`), and compares their losses, then generates the bundled speech clip with each
trained model in both precisions. Prints a markdown table (docs/performance.md, "bf16").

  bench/run_precision_accuracy.py [--steps 1000] [--build-dir build] [--reuse] [--seeds 1,2,3,4,5,6]

The runs differ only in --precision: the same seed, data order and noise, so the loss curves start identical and
drift apart only through the products' rounding. As a control, the same pair runs again with --shards 2, which in
fp32 changes nothing but the order of the gradient sums: how far that moves the fp32 curve is the scale against which
the bf16 difference is read. Compared: the median training loss over the last 100 steps, and every validation pass
(fixed batches, the same at each pass). Target: the loss after 1000 steps within 2 % of the fp32 run's. --reuse keeps
the models and logs of an earlier run. --seeds also trains the pair (one shard) from each further seed listed and
prints, per seed, the final validation losses, the mean training loss over the second half of the run and how many
of its steps have a loss above twice that half's median (the excursions): one pair of runs says little where the
runs themselves drift apart. Needs build/bin/freemo and a CPU with AVX512_BF16; 7-16 minutes on 2 cores, about 3
more per further seed.
"""

import argparse
import csv
import os
import statistics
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
    parser.add_argument("--reuse", action="store_true", help="keep the models and logs of an earlier run")
    parser.add_argument("--seeds", default="1",
                        help="comma-separated seeds of fp32/bf16 pairs to compare (seed 1 is the main pair)")
    args = parser.parse_args()
    try:
        seeds = sorted({int(x) for x in args.seeds.split(",") if x.strip()} | {1})
    except ValueError:
        parser.error(f"--seeds takes comma-separated integers, got {args.seeds!r}")
    freemo = os.path.join(args.build_dir, "bin", "freemo")
    work = os.path.join(args.build_dir, "precision-accuracy")
    os.makedirs(work, exist_ok=True)
    data = os.path.join(args.build_dir, "synthetic")
    if not os.path.exists(os.path.join(data, "manifest.txt")):
        run([PEER_PYTHON, os.path.join(REPO, "examples", "synthetic", "make_dataset.py"), data])

    logs, models = {}, {}
    runs = [("fp32", "1", 1), ("bf16", "1", 1), ("fp32", "2", 1), ("bf16", "2", 1)]
    runs += [(precision, "1", seed) for seed in seeds if seed != 1 for precision in ("fp32", "bf16")]
    for precision, shards, seed in runs:
        name = (precision if shards == "1" else f"{precision}-shards{shards}") + (f"-seed{seed}" if seed != 1 else "")
        models[name] = os.path.join(work, f"{name}.freemo")
        logs[name] = os.path.join(work, f"{name}-losses.csv")
        if args.reuse and os.path.exists(models[name]) and os.path.exists(logs[name]):
            continue
        run([freemo, "train", "--manifest", os.path.join(data, "manifest.txt"), "--preset", "small", "--batch", "32",
             "--steps", str(args.steps), "--lr", "5e-4", "--seed", str(seed), "--threads", str(args.threads),
             "--shards", shards, "--validate-every", "250", "--checkpoint-every", "0", "--log", logs[name],
             "--slim", "--no-progress", "--precision", precision, "-o", models[name]])
    curves = {name: read_log(path) for name, path in logs.items()}
    last = sorted(curves["fp32"][0])[-100:]

    def median_last(name):
        return statistics.median(curves[name][0][s] for s in last)

    lines = [f"## bf16 against fp32: {args.steps} training steps of the small preset on the synthetic set", "",
             f"- CPU: {cpu_model()}; `freemo train --preset small --batch 32 --lr 5e-4 --seed 1 --threads "
             f"{args.threads} --shards 1|2 --precision fp32|bf16`", "",
             "| measure | fp32 | bf16 | bf16 vs fp32 | fp32, shards 2 | bf16, shards 2 | fp32 shards 2 vs 1 | "
             "bf16 vs fp32, shards 2 |", "|---|---:|---:|---:|---:|---:|---:|---:|"]

    def row(label, f):
        a, b, c, d = (f(n) for n in ("fp32", "bf16", "fp32-shards2", "bf16-shards2"))
        lines.append(f"| {label} | {a:.4f} | {b:.4f} | {relative(b, a):.1%} | {c:.4f} | {d:.4f} | "
                     f"{relative(c, a):.1%} | {relative(d, c):.1%} |")

    first = min(curves["fp32"][0])
    row("first step's loss", lambda n: curves[n][0][first])
    row(f"median training loss, steps {last[0]}–{last[-1]}", median_last)
    for s in sorted(curves["fp32"][1]):
        if all(s in curves[n][1] for n in curves):
            row(f"validation loss at step {s}", lambda n, s=s: curves[n][1][s])
    final = max(curves["fp32"][1])
    ok = relative(curves["bf16"][1][final], curves["fp32"][1][final]) <= 0.02
    lines += ["", f"target (validation loss after {final} steps within 2 % of fp32's): {'met' if ok else 'missed'}; "
              f"the fp32 control moves by {relative(curves['fp32-shards2'][1][final], curves['fp32'][1][final]):.1%}"]

    if len(seeds) > 1:
        half = [st for st in sorted(curves["fp32"][0]) if st > args.steps // 2]

        def second_half(name):
            values = [curves[name][0][st] for st in half]
            median = statistics.median(values)
            return statistics.mean(values), sum(v > 2 * median for v in values)

        lines += ["", f"### Seeds {', '.join(map(str, seeds))}: the same pair of runs from each seed (one shard)", "",
                  f"| seed | validation loss at step {final}, fp32 | bf16 | bf16 vs fp32 | mean training loss, steps "
                  f"{half[0]}–{half[-1]}, fp32 | bf16 | steps above twice that half's median, fp32 | bf16 |",
                  "|---:|---:|---:|---:|---:|---:|---:|---:|"]
        finals = {"fp32": [], "bf16": []}
        worse = 0
        for seed in seeds:
            f, b = ("fp32", "bf16") if seed == 1 else (f"fp32-seed{seed}", f"bf16-seed{seed}")
            vf, vb = curves[f][1][final], curves[b][1][final]
            (mf, sf), (mb, sb) = second_half(f), second_half(b)
            finals["fp32"].append(vf)
            finals["bf16"].append(vb)
            worse += mb > mf
            lines.append(f"| {seed} | {vf:.4f} | {vb:.4f} | {(vb - vf) / vf:+.1%} | {mf:.4f} | {mb:.4f} | {sf} | {sb} |")
        within = sum(relative(b, f) <= 0.02 for f, b in zip(finals["fp32"], finals["bf16"]))
        mf, mb = statistics.median(finals["fp32"]), statistics.median(finals["bf16"])
        lines += ["", f"over {len(seeds)} seeds: the median validation loss at step {final} fp32 {mf:.4f}, bf16 {mb:.4f} "
                  f"({(mb - mf) / mf:+.1%}); bf16 within 2 % of fp32 in {within} of {len(seeds)} seeds; the bf16 run's "
                  f"second half has the higher mean training loss in {worse} of {len(seeds)}"]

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
