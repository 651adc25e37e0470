#!/usr/bin/python3
"""Time per training step of `freemo train` in one process and on N MPI ranks of this machine, the bytes each step
exchanges, and the cost model for N machines (docs/distributed.md prints its table).

    bench/run_distributed.py [--freemo build/bin/freemo] [--manifest build/synthetic/manifest.txt]
                             [--presets small,paper] [--ranks 2] [--batch 64] [--steps 2,6] [--repeats 3]

For each preset: one process with --shards N and 1 thread, N ranks (mpirun, loopback) with 1 thread each, and one
process with N threads for comparison. A step's time is the difference of a run of the larger --steps and one of the
smaller, divided by the difference (loading the data and writing the file cancel out); the median of --repeats such
pairs. The bytes are rank 0's own count (its "received ... and sent ... per step" line). The parameters come from
`freemo inspect` of the file written. Needs the synthetic set (examples/synthetic/make_dataset.py build/synthetic)
and a freemo built with FREEMO_MPI.

The cost model for N machines, each running one rank of the step that took T1 here on one machine: a step takes
T1 / N (the batch cut N ways) plus the exchange. The kit's exchange (an all-to-all of the shard gradients, a fold in
the fixed order, an all-gather) moves 3 (N - 1) / N of the gradient's bytes in and out of each rank; a ring
all-reduce moves 2 (N - 1) / N (the lower bound of any all-reduce, shown for comparison). At bandwidth B the exchange
takes bytes / B plus a latency of 2 (N - 1) messages of ALPHA each. Communication is over 10 % of a step when
exchange > (T1 / N + exchange) / 10.
"""
import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ALPHA = 20e-6  # seconds per message: a TCP round on a data-centre network (MPI over RDMA: a few microseconds)


def mpirun(ranks):
    cmd = ["mpirun", "--oversubscribe", "--bind-to", "none", "--mca", "btl", "self,vader,tcp",
           "--mca", "btl_tcp_if_include", "lo", "--mca", "oob_tcp_if_include", "lo"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd + ["-np", str(ranks)]


def train(args, preset, steps, out, shards, threads, ranks=None):
    cmd = ([] if ranks is None else mpirun(ranks)) + [
        args.freemo, "train", "--manifest", args.manifest, "--preset", preset, "--batch", str(args.batch),
        "--steps", str(steps), "--shards", str(shards), "--threads", str(threads), "--validate-every", "0",
        "--checkpoint-every", "0", "--seed", "1", "--no-progress", "-o", str(out)]
    t0 = time.monotonic()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seconds = time.monotonic() - t0
    if r.returncode != 0:
        sys.exit(f"run_distributed: {' '.join(cmd)} failed:\n{r.stdout}")
    return seconds, r.stdout


def per_step(args, preset, work, shards, threads, ranks=None):
    """The median over repeats of (t(long) - t(short)) / (long - short), and the last run's output."""
    short, long_ = args.steps
    values, text = [], ""
    for k in range(args.repeats):
        a, _ = train(args, preset, short, work / f"{preset}-a.freemo", shards, threads, ranks)
        b, text = train(args, preset, long_, work / f"{preset}-b.freemo", shards, threads, ranks)
        values.append((b - a) / (long_ - short))
    return statistics.median(values), values, text


def parameters(args, model):
    r = subprocess.run([args.freemo, "inspect", str(model)], stdout=subprocess.PIPE, text=True, check=True)
    n = 0
    for line in r.stdout.splitlines():
        m = re.match(r"\s+parameter\s+\S+\s+\(([^)]*)\)", line)
        if m:
            size = 1
            for d in m.group(1).split(","):
                if d.strip():
                    size *= int(d)
            n += size
    return n


def exchange_seconds(params, n, bandwidth_bits, factor):
    volume = factor * (n - 1) / n * params * 4  # float32 gradients
    return volume / (bandwidth_bits / 8) + 2 * (n - 1) * ALPHA


def crossover(t1, params, bandwidth_bits, factor, limit):
    """The smallest N at which the exchange takes more than 10 % of a step (None: not up to limit, the batch: a
    rank needs at least one window of each mode)."""
    for n in range(2, limit + 1):
        c = exchange_seconds(params, n, bandwidth_bits, factor)
        if c > 0.1 * (t1 / n + c):
            return n
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--freemo", default=str(ROOT / "build/bin/freemo"))
    ap.add_argument("--manifest", default=str(ROOT / "build/synthetic/manifest.txt"))
    ap.add_argument("--presets", default="small,paper")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--steps", default="2,6")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    args.steps = [int(x) for x in args.steps.split(",")]
    if len(args.steps) != 2 or args.steps[1] <= args.steps[0]:
        sys.exit("run_distributed: --steps SHORT,LONG with LONG > SHORT")
    if shutil.which("mpirun") is None:
        sys.exit("run_distributed: mpirun not found (Debian: openmpi-bin)")
    if not Path(args.manifest).exists():
        sys.exit(f"run_distributed: no {args.manifest} (/usr/bin/python3 examples/synthetic/make_dataset.py "
                 "build/synthetic)")
    n = args.ranks
    print(f"# freemo train, batch {args.batch} + {args.batch}, {os.cpu_count()} cores, medians of {args.repeats} "
          f"(steps {args.steps[1]} minus steps {args.steps[0]})\n")
    print(f"| preset | parameters | 1 process, --shards {n}, 1 thread (s/step) | {n} ranks x 1 thread (s/step) | "
          f"speed-up | 1 process, {n} threads (s/step) | rank 0 sent / received per step (MB) | gradient (MB) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for preset in args.presets.split(","):
            one, one_all, _ = per_step(args, preset, work, n, 1)
            params = parameters(args, work / f"{preset}-b.freemo")
            many, many_all, text = per_step(args, preset, work, n, 1, ranks=n)
            m = re.search(r"rank 0 received ([0-9.]+) MB and sent ([0-9.]+) MB per step", text)
            received, sent = (float(m.group(1)), float(m.group(2))) if m else (float("nan"), float("nan"))
            threads, threads_all, _ = per_step(args, preset, work, n, n)
            print(f"| {preset} | {params:,} | {one:.3f} | {many:.3f} | {one / many:.2f}x | {threads:.3f} | "
                  f"{sent:.2f} / {received:.2f} | {params * 4 / 1e6:.2f} |", flush=True)
            print(f"<!-- {preset}: one process {['%.3f' % v for v in one_all]}, {n} ranks "
                  f"{['%.3f' % v for v in many_all]}, {n} threads {['%.3f' % v for v in threads_all]} -->")
            rows.append((preset, params, one))  # T1: one process, one thread, the whole step

    print(f"\n# Cost model: N machines, one rank each; T1 = the one-thread step above (1 process, all shards); "
          f"latency {ALPHA * 1e6:.0f} us per message\n")
    print("| preset | T1 (s) | network | exchange at N = 8: kit (3(N-1)/N) / ring all-reduce (2(N-1)/N), ms | "
          "N where communication > 10 % of a step: kit / ring |")
    print("|---|---:|---|---:|---:|")
    for preset, params, t1 in rows:
        for gbit in (10, 100):
            b = gbit * 1e9
            kit8 = exchange_seconds(params, 8, b, 3) * 1e3
            ring8 = exchange_seconds(params, 8, b, 2) * 1e3
            def at(factor):
                c = crossover(t1, params, b, factor, args.batch)
                return str(c) if c else f"none up to {args.batch}"
            print(f"| {preset} | {t1:.2f} | {gbit} Gbit/s | {kit8:.1f} / {ring8:.1f} | {at(3)} / {at(2)} |")


if __name__ == "__main__":
    main()
