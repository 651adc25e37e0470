#!/usr/bin/python3
"""How close bf16 training stays to fp32: trains the small preset on the synthetic set (examples/synthetic) in fp32
and in bf16 (`freemo train --precision`), and compares their losses, then generates the bundled speech clip with each
trained model in both precisions. Prints a markdown table (docs/performance.md, "bf16").

  bench/run_precision_accuracy.py [--steps 1000] [--build-dir build] [--reuse] [--seeds 1,2,3,4,5,6]
                                  [--fp32-forward encoder,posterior] [--also-none]

The runs differ only in --precision: the same seed, data order and noise, so the loss curves start identical and
drift apart only through the products' rounding. The bf16 runs keep the forwards of --fp32-forward in fp32 (the
`freemo train` default, encoder and posterior, when the option is left out; model/fp32_parts.hpp says why);
--also-none trains every bf16 run a second time with every product in bf16 (`--fp32-forward none`), for comparison.
As a control, the seed-1 pair runs again with --shards 2, which in fp32 changes nothing but the order of the
gradient sums: how far that moves the fp32 curve is the scale against which the bf16 difference is read. Compared:
the median training loss over the last 100 steps (the loss at the end of the run, robust to a single step's
excursion), and every validation pass (fixed batches, the same at each pass). Target: the loss after 1000 steps
within 2 % of the fp32 run's, judged for the seed-1 pair and, with several seeds, on the median over the seeds. --reuse keeps the models and logs of an earlier run (a run's files are named by its
precision and kept forwards, so runs of other settings are not mistaken for them). --seeds also trains the pairs (one
shard) from each further seed listed and prints, per seed, the final validation losses, the end-of-run training
losses, the mean training loss over the second half of the run and how many of its steps have a loss above twice
that half's median (the excursions), then the medians over the seeds: one pair of runs says little where the runs
themselves drift apart. Needs build/bin/freemo and a CPU with AVX512_BF16; 7-16 minutes on 2 cores, about 3 more per
further seed and configuration.
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import PEER_PYTHON, REPO, cpu_model, log  # noqa: E402

PARTS = ("encoder", "posterior", "latent_decoder", "decoder", "rhythm")
DEFAULT_KEPT = "encoder,posterior"  # freemo train's --fp32-forward default (model::default_fp32_forward)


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


def kept_parts(text):
    """The --fp32-forward list in the kit's order ("none" for none); SystemExit on an unknown part."""
    if text == "none":
        return "none"
    names = text.split(",")
    unknown = [n for n in names if n not in PARTS]
    if unknown or not names:
        raise SystemExit(f"--fp32-forward: {unknown or text!r} not among {', '.join(PARTS)} (or none)")
    return ",".join(p for p in PARTS if p in names)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--reuse", action="store_true", help="keep the models and logs of an earlier run")
    parser.add_argument("--seeds", default="1",
                        help="comma-separated seeds of fp32/bf16 pairs to compare (seed 1 is the main pair)")
    parser.add_argument("--fp32-forward", default=DEFAULT_KEPT,
                        help="the bf16 runs' forwards kept in fp32 (freemo train --fp32-forward)")
    parser.add_argument("--also-none", action="store_true",
                        help="also train every bf16 run with every product in bf16 (--fp32-forward none)")
    args = parser.parse_args()
    try:
        seeds = sorted({int(x) for x in args.seeds.split(",") if x.strip()} | {1})
    except ValueError:
        parser.error(f"--seeds takes comma-separated integers, got {args.seeds!r}")
    kept = kept_parts(args.fp32_forward)
    freemo = os.path.join(args.build_dir, "bin", "freemo")
    work = os.path.join(args.build_dir, "precision-accuracy")
    os.makedirs(work, exist_ok=True)
    data = os.path.join(args.build_dir, "synthetic")
    if not os.path.exists(os.path.join(data, "manifest.txt")):
        run([PEER_PYTHON, os.path.join(REPO, "examples", "synthetic", "make_dataset.py"), data])

    # Configurations: fp32, bf16 keeping `kept`, and with --also-none bf16 keeping nothing.
    configs = {"fp32": ("fp32", None), "bf16": ("bf16", kept)}
    if args.also_none and kept != "none":
        configs["bf16, none kept"] = ("bf16", "none")

    def name_of(config, shards, seed):
        precision, keep = configs[config]
        base = precision if keep is None else f"bf16-keep-{keep.replace(',', '+')}"
        return base + (f"-shards{shards}" if shards != 1 else "") + (f"-seed{seed}" if seed != 1 else "")

    logs, models = {}, {}
    runs = [(c, s, 1) for s in (1, 2) for c in ("fp32", "bf16")]
    runs += [(c, 1, seed) for seed in seeds if seed != 1 for c in configs]
    runs += [(c, 1, 1) for c in configs if c not in ("fp32", "bf16")]
    for config, shards, seed in runs:
        precision, keep = configs[config]
        name = name_of(config, shards, seed)
        models[config, shards, seed] = os.path.join(work, f"{name}.freemo")
        logs[config, shards, seed] = os.path.join(work, f"{name}-losses.csv")
        if args.reuse and os.path.exists(models[config, shards, seed]) and os.path.exists(logs[config, shards, seed]):
            continue
        cmd = [freemo, "train", "--manifest", os.path.join(data, "manifest.txt"), "--preset", "small", "--batch",
               "32", "--steps", str(args.steps), "--lr", "5e-4", "--seed", str(seed), "--threads", str(args.threads),
               "--shards", str(shards), "--validate-every", "250", "--checkpoint-every", "0", "--log",
               logs[config, shards, seed], "--slim", "--no-progress", "--precision", precision,
               "-o", models[config, shards, seed]]
        if keep is not None:
            cmd[-2:-2] = ["--fp32-forward", keep]
        run(cmd)
    curves = {key: read_log(path) for key, path in logs.items()}
    last = sorted(curves["fp32", 1, 1][0])[-100:]

    def end_loss(key):
        return statistics.median(curves[key][0][s] for s in last)

    main_keys = [("fp32", 1, 1), ("bf16", 1, 1), ("fp32", 2, 1), ("bf16", 2, 1)]
    lines = [f"## bf16 against fp32: {args.steps} training steps of the small preset on the synthetic set", "",
             f"- CPU: {cpu_model()}; `freemo train --preset small --batch 32 --lr 5e-4 --seed 1 --threads "
             f"{args.threads} --shards 1|2 --precision fp32|bf16`; the bf16 runs keep the forwards of "
             f"`{kept}` in fp32 (`--fp32-forward {kept}`)", "",
             "| measure | fp32 | bf16 | bf16 vs fp32 | fp32, shards 2 | bf16, shards 2 | fp32 shards 2 vs 1 | "
             "bf16 vs fp32, shards 2 |", "|---|---:|---:|---:|---:|---:|---:|---:|"]

    def row(label, f):
        a, b, c, d = (f(k) for k in main_keys)
        lines.append(f"| {label} | {a:.4f} | {b:.4f} | {relative(b, a):.1%} | {c:.4f} | {d:.4f} | "
                     f"{relative(c, a):.1%} | {relative(d, c):.1%} |")

    first = min(curves["fp32", 1, 1][0])
    row("first step's loss", lambda k: curves[k][0][first])
    row(f"median training loss, steps {last[0]}–{last[-1]}", end_loss)
    for s in sorted(curves["fp32", 1, 1][1]):
        if all(s in curves[k][1] for k in main_keys):
            row(f"validation loss at step {s}", lambda k, s=s: curves[k][1][s])
    final = max(curves["fp32", 1, 1][1])
    ok = relative(end_loss(("bf16", 1, 1)), end_loss(("fp32", 1, 1))) <= 0.02
    lines += ["", f"target (the loss after {final} steps, the median training loss over steps {last[0]}–{last[-1]}, "
              f"within 2 % of fp32's): {'met' if ok else 'missed'} by this pair; the fp32 control moves it by "
              f"{relative(end_loss(('fp32', 2, 1)), end_loss(('fp32', 1, 1))):.1%}"]

    if len(seeds) > 1:
        half = [st for st in sorted(curves["fp32", 1, 1][0]) if st > args.steps // 2]

        def second_half(key):
            values = [curves[key][0][st] for st in half]
            median = statistics.median(values)
            return statistics.mean(values), sum(v > 2 * median for v in values)

        others = [c for c in configs if c != "fp32"]
        verdict_by_seeds = ""
        head = " | ".join(others)
        lines += ["", f"### Seeds {', '.join(map(str, seeds))}: the same runs from each seed (one shard)", "",
                  f"Columns per measure: fp32 | {head}. End-of-run loss: the median training loss over steps "
                  f"{last[0]}–{last[-1]}; excursions: steps of steps {half[0]}–{half[-1]} above twice their median.",
                  "",
                  f"| seed | validation loss at step {final} | end-of-run loss | mean training loss, steps "
                  f"{half[0]}–{half[-1]} | excursions |", "|---:|---:|---:|---:|---:|"]
        per = {c: {"val": [], "end": [], "half": [], "exc": []} for c in configs}
        for seed in seeds:
            cells = {"val": [], "end": [], "half": [], "exc": []}
            for c in configs:
                key = (c, 1, seed)
                v, e = curves[key][1][final], end_loss(key)
                m, n = second_half(key)
                for k, x in (("val", v), ("end", e), ("half", m), ("exc", n)):
                    per[c][k].append(x)
                cells["val"].append(f"{v:.4f}")
                cells["end"].append(f"{e:.4f}")
                cells["half"].append(f"{m:.4f}")
                cells["exc"].append(str(n))
            lines.append(f"| {seed} | " + " | ".join(" / ".join(cells[k]) for k in ("val", "end", "half", "exc"))
                         + " |")
        lines.append("")
        for c in others:
            for k, label in (("val", f"validation loss at step {final}"), ("end", "end-of-run loss"),
                             ("half", f"mean training loss, steps {half[0]}–{half[-1]}")):
                mf, mb = statistics.median(per["fp32"][k]), statistics.median(per[c][k])
                within = sum(relative(b, f) <= 0.02 for f, b in zip(per["fp32"][k], per[c][k]))
                worse = sum(b > f for f, b in zip(per["fp32"][k], per[c][k]))
                if c == "bf16" and k == "end":
                    verdict_by_seeds = (f"target, on the median over the {len(seeds)} seeds of the end-of-run loss: "
                                        f"{'met' if relative(mb, mf) <= 0.02 else 'missed'} ({(mb - mf) / mf:+.1%})")
                lines.append(f"- {c}, {label}: median over the seeds fp32 {mf:.4f}, {c} {mb:.4f} ({(mb - mf) / mf:+.1%}"
                             f"{', within 2 %' if relative(mb, mf) <= 0.02 else ''}); within 2 % of fp32 in {within} "
                             f"of {len(seeds)} seeds, above fp32 in {worse}")
            lines.append(f"- {c}, excursions: {sum(per[c]['exc'])} over the seeds (fp32 {sum(per['fp32']['exc'])})")
        lines += ["", verdict_by_seeds + " (one pair of runs is within the spread that the fp32 control shows; the "
                  "median over the seeds is the verdict)"]

    # Each trained model generates the bundled clip in both precisions (the same seed and codes).
    wav = os.path.join(REPO, "examples", "bundled", "speech.wav")
    outs = {}
    for trained in ("fp32", "bf16"):
        for precision in ("fp32", "bf16"):
            out = os.path.join(work, f"{name_of(trained, 1, 1)}-model-{precision}.npy")
            run([freemo, "generate", wav, "--model", models[trained, 1, 1], "--samples", "8", "--seed", "3",
                 "--switch", "manual:" + "100" * 20, "--precision", precision, "-o", out])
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
