#!/usr/bin/python3
"""PyTorch peer of bench_layers: the same layers at the same sizes, on one thread, timed per call.

Run with Debian's interpreter, the one that sees Debian's torch:  /usr/bin/python3 bench/peer_pytorch_layers.py

Cases (names match bench_layers' benchmark names):
  Linear 1024->1024                     x (B, 1024)
  LSTM 108->1024 and 512->1024, T=25    x (T, B, In), time-major (batch_first=False), zero initial state
  Conv1d 128->256, K=7, padding 3       x (B, 128, 50)
each at B = 1 and B = 64, float32, in two modes:
  fwd      y = layer(x) under torch.no_grad()
  fwdbwd   y = layer(x); loss = (y * gy).sum(); loss.backward()   with a preallocated gy, x.requires_grad=True
           (so the input gradient is computed, as in bench_layers), and the parameters' and x's .grad set to None
           before every iteration.

Prints one JSON object: {"torch": ..., "blas_info": ..., "threads": 1, "cases": {name: {"median_s", "min_s",
"count", "wall_median_s", "wall_min_s", "flops"}}}. median_s/min_s are the CPU time of the process per call
(time.process_time; one thread, so it is the thread's time, the clock bench_layers uses too), wall_* the wall-clock
time (time.perf_counter); all after warm-up. With Debian's reference BLAS the batch-64 LSTM calls take seconds each,
so the defaults (1 warm-up call, then calls for `--budget` seconds but at least 3, or at least 2 when the warm-up
call took over 2 s) keep the whole run under about 3 minutes.

Run it in the environment bench/peer_blas.py chooses (the runners do): OpenBLAS with its fastest correct kernels,
OPENBLAS_NUM_THREADS=1; the JSON names the BLAS library the process mapped and the kernel set it was given.
"""

import argparse
import json
import os
import re
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from peer_blas import loaded_blas  # noqa: E402

T_STEPS = 25


def build_cases():
    """(name, module factory, input shape, forward FLOPs) for every case."""
    cases = []
    for b in (1, 64):
        cases.append((f"Linear_1024x1024/B{b}", lambda: torch.nn.Linear(1024, 1024), (b, 1024),
                      2 * b * 1024 * 1024))
    for n_in in (108, 512):
        for b in (1, 64):
            cases.append((f"LSTM_{n_in}x1024_T25/B{b}", lambda n_in=n_in: torch.nn.LSTM(n_in, 1024),
                          (T_STEPS, b, n_in), 2 * T_STEPS * b * 4 * 1024 * (n_in + 1024)))
    for b in (1, 64):
        cases.append((f"Conv1d_128x256_K7_L50/B{b}", lambda: torch.nn.Conv1d(128, 256, 7, padding=3), (b, 128, 50),
                      2 * b * 256 * 50 * 128 * 7))
    return cases


def output_of(module, x):
    y = module(x)
    return y[0] if isinstance(y, tuple) else y  # LSTM returns (output, (h_n, c_n))


def time_calls(fn, budget_s, min_reps, max_reps, warmup, slow_s, slow_min_reps):
    """Runs fn `warmup` times, then repeats it until `budget_s` wall seconds are spent (between min_reps and
    max_reps calls; only slow_min_reps when a warm-up call took longer than slow_s). Returns (cpu seconds, wall
    seconds) per timed call."""
    slowest = 0.0
    for _ in range(warmup):
        w0 = time.perf_counter()
        fn()
        slowest = max(slowest, time.perf_counter() - w0)
    if slowest > slow_s:
        min_reps = min(min_reps, slow_min_reps)
    cpu, wall = [], []
    start = time.perf_counter()
    while len(cpu) < max_reps and (len(cpu) < min_reps or time.perf_counter() - start < budget_s):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        w1, c1 = time.perf_counter(), time.process_time()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
    return cpu, wall


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=float, default=1.0,
                        help="wall seconds of timed calls per case (after warm-up); default 1")
    parser.add_argument("--min-reps", type=int, default=3, help="at least this many timed calls per case")
    parser.add_argument("--max-reps", type=int, default=2000, help="at most this many timed calls per case")
    parser.add_argument("--warmup", type=int, default=1, help="untimed calls before timing")
    parser.add_argument("--slow", type=float, default=2.0,
                        help="a case whose warm-up call takes longer than this many seconds is timed only "
                             "--slow-min-reps times (default 2)")
    parser.add_argument("--slow-min-reps", type=int, default=2, help="timed calls of a slow case (default 2)")
    parser.add_argument("--filter", default="", help="regular expression: run only matching cases")
    parser.add_argument("--out", default="", help="also write the JSON to this file")
    args = parser.parse_args()

    torch.set_num_threads(1)
    torch.manual_seed(0)
    config = torch.__config__.show()
    blas = re.search(r"BLAS_INFO=([^,\s]+)", config)
    result = {
        "torch": torch.__version__,
        "blas_info": blas.group(1) if blas else "unknown",
        "blas_libraries": loaded_blas(),
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
        "mkldnn_enabled": bool(torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled),
        "threads": torch.get_num_threads(),
        "budget_s": args.budget,
        "clock": "process CPU time per call (one thread); wall_* fields: wall-clock time",
        "cases": {},
    }
    pattern = re.compile(args.filter) if args.filter else None
    for name, make, shape, flops in build_cases():
        for mode in ("fwd", "fwdbwd"):
            full = f"{name.split('/')[0]}/{mode}/{name.split('/')[1]}"
            if pattern and not pattern.search(full):
                continue
            module = make().float()
            x = torch.randn(*shape)
            with torch.no_grad():
                gy = torch.randn_like(output_of(module, x))
            if mode == "fwd":
                def step(module=module, x=x):
                    with torch.no_grad():
                        output_of(module, x)
                op_flops = flops
            else:
                xg = x.clone().requires_grad_(True)
                params = list(module.parameters())

                def step(module=module, xg=xg, gy=gy, params=params):
                    for p in params:
                        p.grad = None
                    xg.grad = None
                    (output_of(module, xg) * gy).sum().backward()
                op_flops = 3 * flops
            cpu, wall = time_calls(step, args.budget, args.min_reps, args.max_reps, args.warmup, args.slow,
                                   args.slow_min_reps)
            med = statistics.median(cpu)
            result["cases"][full] = {"median_s": med, "min_s": min(cpu), "count": len(cpu),
                                     "wall_median_s": statistics.median(wall), "wall_min_s": min(wall),
                                     "flops": op_flops, "gflops_median": op_flops / med / 1e9}
            print(f"  peer {full}: median {med * 1e3:.3f} ms CPU ({statistics.median(wall) * 1e3:.3f} ms wall) "
                  f"over {len(cpu)} calls", file=sys.stderr, flush=True)
            del module, x, gy, step
    text = json.dumps(result, indent=2)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
