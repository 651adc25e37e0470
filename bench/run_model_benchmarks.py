#!/usr/bin/python3
"""Runs the model benchmarks (bench_model) and their PyTorch peer in the same run, and prints the comparison as a
markdown table: case, ours (ms), PyTorch (ms), ratio, then GFLOP/s, the real-time factor, the peer's calls, the
target and whether it is met. Every case name ends in its precision (fp32, bf16); a ratio compares the same
precision on both sides.

The peer runs as a user would run it (bench/peer_blas.py): on OpenBLAS with its fastest kernel set whose float32
product agrees with a float64 one, one thread; the table's header names the BLAS, the kernel set and its measured
SGEMM speed, and warns when PyTorch runs on the reference BLAS.

  bench/run_model_benchmarks.py            full run: 5 repetitions of every C++ case; the peer times every case,
                                           3 calls of each slow one (the PyTorch training step takes minutes)
  bench/run_model_benchmarks.py --quick    short run: 3 repetitions (C++); the peer skips its Objective cases, does
                                           no warm-up call of the slow cases and times them once (--no-peer skips it)
  bench/run_model_benchmarks.py --rounds 3 three full runs of both sides in turn: each time is the median over the
                                           rounds, each ratio the median of the rounds' own ratios (for a machine
                                           whose speed drifts between the C++ half of a run and the peer's)

bench_model is taken from <build-dir>/bin (default <repo>/build); when it is missing, the script configures and builds
that one target there. Raw results (Google Benchmark JSON, peer JSON) and the table are written to
<build-dir>/bench-results/. Only medians are quoted. Times are CPU time per call of the one thread on both sides.

Targets (same machine, one thread each, PyTorch in the same precision): fp32 generation at least 8x PyTorch fp32 at
batch 1 and 1.5x at batch 64, an fp32 training step on 64 + 64 windows 1.5x; bf16 generation 2.5x PyTorch bf16 at
batch 1 and 1.25x at batch 64 (and within 1.2x of the bf16 roofline), a bf16 training step 2.5x PyTorch's best working
precision (bf16 autocast where the installed PyTorch can train with it, else fp32, which the table says) and within
1.3x of the bf16 roofline; the 2-thread Trainer at least 1.8x its 1-thread step.

Rooflines: a case's FLOPs (its FLOP_per_call counter) at the peak of its precision, Peak/GEMM/<p> of the same
bench_model run; at batch 1 also its weights' bytes (fp32: 4 per parameter, bf16: 2) at the measured read bandwidth
(Peak/ReadBandwidth), whichever is longer. The column "× roofline" is ours / roofline (1 is the roofline itself).
A bf16 training case counts every FLOP at the bf16 peak there, the forwards it keeps in fp32 too; a note under the
table gives its roofline with those FLOPs (its fp32_FLOP_per_call counter) at the fp32 peak instead.
"""

import argparse
import datetime
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import PEER_PYTHON, REPO, cpu_model, ensure_benchmark, load_average, log, run_cpp  # noqa: E402
from peer_blas import choose_environment, describe  # noqa: E402

PEER = os.path.join(REPO, "bench", "peer_pytorch_model.py")

TARGETS = [  # (case name, needed speed-up over PyTorch in the same precision)
    ("Generate/trans/B1/fp32", 8.0), ("Generate/zero/B1/fp32", 8.0),
    ("Generate/trans/B64/fp32", 1.5), ("Generate/zero/B64/fp32", 1.5),
    ("TrainStep/B64+64/fp32", 1.5),
    ("Generate/trans/B1/bf16", 2.5), ("Generate/zero/B1/bf16", 2.5),
    ("Generate/trans/B64/bf16", 1.25), ("Generate/zero/B64/bf16", 1.25),
    ("TrainStep/B64+64/bf16", 2.5),
]
ROOFLINE_TARGETS = {  # case name: at most this many times its roofline
    "Generate/trans/B64/bf16": 1.2, "Generate/zero/B64/bf16": 1.2, "TrainStep/B64+64/bf16": 1.3,
}
THREAD_TARGET = 1.8  # TrainerStep .../threads:2 (and .../threads:2/shards:2) against .../threads:1, each precision












def run_peer(out_json, quick, peer_filter):
    if not os.path.exists(PEER_PYTHON):
        log(f"{PEER_PYTHON} not found: skipping the PyTorch peer")
        return None
    env, blas = choose_environment(log)
    cmd = [PEER_PYTHON, PEER, "--out", out_json]
    if quick:
        # Slow cases (batch-64 generation, training): no warm-up call, one timed call; no Objective cases.
        cmd += ["--budget", "0.5", "--min-reps", "3", "--slow", "3", "--slow-reps", "1", "--slow-warmup", "0",
                "--filter", peer_filter or r"^(Generate|TrainStep)/"]
    elif peer_filter:
        cmd += ["--filter", peer_filter]
    log("$ " + " ".join(cmd))
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, env=env)
    if proc.returncode != 0:
        log("the PyTorch peer failed (is torch installed for /usr/bin/python3?): continuing without it")
        return None
    with open(out_json, encoding="utf-8") as f:
        peer = json.load(f)
    peer["blas_report"] = blas
    with open(out_json, "w", encoding="utf-8") as f:
        json.dump(peer, f, indent=2)
    return peer


UNIT_SECONDS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def medians(cpp):
    """{case name: {"time_s", "wall_s", "gflops", "rtf", "repetitions"}} from the median aggregates."""
    out = {}
    for b in cpp.get("benchmarks", []):
        if b.get("run_type") != "aggregate" or b.get("aggregate_name") != "median":
            continue
        unit = UNIT_SECONDS[b.get("time_unit", "ns")]
        # Cases timed in wall time carry "/real_time" in their run name; the table names them without it.
        out[b["run_name"].removesuffix("/real_time")] = {"time_s": b["cpu_time"] * unit, "wall_s": b["real_time"] * unit,
                              "gflops": b.get("GFLOP/s", float("nan")), "rtf": b.get("RTF"),
                              "flops": b.get("FLOP_per_call"), "fp32_flops": b.get("fp32_FLOP_per_call"),
                              "weight_bytes": b.get("weight_bytes"),
                              "bytes_per_s": b.get("bytes/s"), "repetitions": b.get("repetitions", 0)}
    return out


def fmt_ms(s):
    return "n/a" if s is None else f"{s * 1e3:.1f}"


def precision_of(name):
    parts = name.split("/")
    return next((p for p in parts if p in ("fp32", "bf16")), None)


def roofline_s(name, v, med):
    """The case's roofline in seconds (None when the peaks were not measured)."""
    p = precision_of(name)
    peak = med.get(f"Peak/GEMM/{p}")
    if not v or not v.get("flops") or not peak or not peak.get("gflops"):
        return None
    t = v["flops"] / (peak["gflops"] * 1e9)
    bw = med.get("Peak/ReadBandwidth", {}).get("bytes_per_s")
    if "/B1/" in name and v.get("weight_bytes") and bw:
        t = max(t, v["weight_bytes"] / bw)
    return t


def row_values(name, med, peer_cases):
    """One case's numbers from one run of both sides: ours, PyTorch's, their ratio, the roofline, the thread speed-up."""
    v = med.get(name)
    p = peer_cases.get(name)
    pt = p.get("median_s") if p and "error" not in p else None
    peer_cell = f"fails: {p['error']}" if p and "error" in p else None
    peer_note = ""
    if name.startswith("TrainStep/") and name.endswith("/bf16") and pt is None:
        # PyTorch's best working precision for training: fp32 when its bf16 autocast cannot train.
        fp = peer_cases.get(name[: -len("bf16")] + "fp32")
        if fp and "error" not in fp:
            pt = fp.get("median_s")
            peer_cell, peer_note = None, " (fp32: bf16 fails)"
    ours = (v["wall_s"] if name.startswith("TrainerStep/") else v["time_s"]) if v else None
    roof = roofline_s(name, v, med)
    speedup = None
    if thread_baseline(name):
        one = med.get(thread_baseline(name))
        speedup = one["wall_s"] / ours if one and ours else None
    return {"ours": ours, "pt": pt, "peer_cell": peer_cell, "peer_note": peer_note,
            "ratio": pt / ours if pt and ours else None, "roof": roof,
            "over": ours / roof if ours and roof else None, "speedup": speedup,
            "gflops": v["gflops"] if v else None, "rtf": v.get("rtf") if v else None,
            "count": p.get("count", "") if p else ""}


def mixed_roofline_s(name, med):
    """A bf16 case's roofline with its fp32 products (fp32_FLOP_per_call: the forwards a bf16 training run keeps in
    fp32) at the fp32 peak and the rest at the bf16 peak; None where the case has none or a peak is missing."""
    v = med.get(name)
    if not v or not name.endswith("/bf16") or not v.get("flops") or not v.get("fp32_flops"):
        return None
    bf16_peak = med.get("Peak/GEMM/bf16", {}).get("gflops")
    fp32_peak = med.get("Peak/GEMM/fp32", {}).get("gflops")
    if not bf16_peak or not fp32_peak:
        return None
    kept = v["fp32_flops"]
    return (v["flops"] - kept) / (bf16_peak * 1e9) + kept / (fp32_peak * 1e9)


def thread_baseline(name):
    """The 1-thread case a 2-thread TrainerStep case is judged against (TrainerStep/.../threads:2[/shards:2] against
    TrainerStep/.../threads:1, one shard per mode); None for other cases."""
    if not name.startswith("TrainerStep/"):
        return None
    for tail in ("/threads:2", "/threads:2/shards:2"):
        if name.endswith(tail):
            return name[: -len(tail)] + "/threads:1"
    return None


def median_of(values):
    """The median of the values that are not None (None when none is)."""
    xs = sorted(x for x in values if x is not None)
    if not xs:
        return None
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def table(runs, quick):
    """The table of one run, or of several rounds of both sides (runs: [(cpp, peer)], alternating in time): then each
    time is the median over the rounds, and the ratio, × roofline and thread speed-up are the medians of each round's
    own (each round's two sides measured minutes apart, not a whole run apart)."""
    cpp, peer = runs[-1]
    meds = [medians(c) for c, _ in runs]
    med = meds[-1]
    peer_cases = (peer or {}).get("cases", {})
    ctx = cpp.get("context", {})
    targets = dict(TARGETS)
    rounds = len(runs)
    lines = [f"## freemo model benchmarks, paper preset ({'quick' if quick else 'full'} run"
             f"{f', {rounds} rounds' if rounds > 1 else ''}), one thread", ""]
    lines.append(f"- date: {ctx.get('date') or datetime.datetime.now().astimezone().isoformat(timespec='minutes')}")
    lines.append(f"- CPU: {cpu_model()} ({os.cpu_count()} logical CPUs); load average at the start "
                 f"{runs[0][0].get('context', {}).get('load_avg_start', 'unknown')}, at the end "
                 f"{ctx.get('load_avg_end', 'unknown')}")

    def peak_text(m):
        peaks = ", ".join(f"{p} {m[f'Peak/GEMM/{p}']['gflops']:.0f} GFLOP/s" for p in ("fp32", "bf16")
                          if f"Peak/GEMM/{p}" in m)
        bw = m.get("Peak/ReadBandwidth", {}).get("bytes_per_s")
        return (f"{peaks or 'not measured'}; read bandwidth {f'{bw / 1e9:.1f} GB/s' if bw else 'not measured'}")

    lines.append(f"- {ctx.get('model', 'PaperFreeMo<float>')}; Eigen {ctx.get('eigen_version', '?')}, "
                 f"SIMD: {ctx.get('eigen_simd', '?')}, Eigen threads {ctx.get('eigen_threads', '?')}; bf16: "
                 f"{ctx.get('bf16', '?')}; peaks (1024³ product) "
                 + ("of this run: " + peak_text(med) if rounds == 1 else
                    "by round: " + " | ".join(peak_text(m) for m in meds)))
    if peer:
        r = peer.get("reps", {})
        if rounds > 1:  # each round checks the kernel sets again: which one it chose, at what speed
            by_round = []
            for _, p in runs:
                rep = (p or {}).get("blas_report") or {}
                by_round.append(f"{rep.get('coretype') or rep.get('blas', 'unchecked')}"
                                + (f" {rep['sgemm_gflops']:.0f} GFLOP/s" if rep.get("sgemm_gflops") else ""))
            lines.append(f"- the peer's OpenBLAS kernel set by round (its 1024³ SGEMM): {' | '.join(by_round)}; the "
                         f"next line is the last round's check")
        lines.append(f"- PyTorch peer: torch {peer.get('torch')}, {describe(peer.get('blas_report'))}; mapped "
                     f"{', '.join(peer.get('blas_libraries', [])) or 'no BLAS library'}; oneDNN "
                     f"{peer.get('mkldnn_enabled')}; torch.set_num_threads({peer.get('threads')}); "
                     f"{peer.get('parameters')} parameters; bf16: the model converted with .bfloat16() for "
                     f"generation, torch.autocast('cpu', dtype=torch.bfloat16) for training; calls per case in the "
                     f"table; cases slower than {r.get('slow_s')} s: {r.get('slow_warmup', r.get('warmup'))} warm-up, "
                     f"{r.get('slow_reps')} timed call(s)")
    else:
        lines.append("- PyTorch peer: not run")
    reps = sorted({v["repetitions"] for v in med.values()})
    lines.append(f"- C++: medians of {'/'.join(map(str, reps))} repetitions; CPU time per call on both sides "
                 f"(wall time in the JSON files; the TrainerStep cases are wall time)")
    if rounds > 1:
        lines.append(f"- {rounds} rounds, each bench_model then the peer: times are medians over the rounds; ratio, "
                     f"× roofline and the thread speed-up are the medians of the rounds' own, and the column "
                     f"'ratio by round' lists them")
    lines.append("")
    extra = " ratio by round |" if rounds > 1 else ""
    lines.append("| case | ours (ms) | PyTorch (ms) | ratio |" + extra + " GFLOP/s | roofline (ms) | × roofline | RTF | "
                 "PyTorch calls | target | |")
    lines.append("|---|---:|---:|---:|" + ("---|" if rounds > 1 else "") + "---:|---:|---:|---:|---:|---|---|")
    met = missed = 0

    def verdict(ok):
        nonlocal met, missed
        if ok is None:
            return "not measured"
        met += ok
        missed += not ok
        return "met" if ok else "**missed**"

    names = list(med) + [n for n in peer_cases if n not in med]
    for name in names:
        per_round = [row_values(name, m, (pr or {}).get("cases", {})) for m, (_, pr) in zip(meds, runs)]
        last = per_round[-1]
        ours = median_of(x["ours"] for x in per_round)
        pt = median_of(x["pt"] for x in per_round)
        ratio = median_of(x["ratio"] for x in per_round)
        roof = median_of(x["roof"] for x in per_round)
        over = median_of(x["over"] for x in per_round)
        speedup = median_of(x["speedup"] for x in per_round)
        gflops = median_of(x["gflops"] for x in per_round)
        rtf = median_of(x["rtf"] for x in per_round)
        peer_cell = last["peer_cell"] or (fmt_ms(pt) + last["peer_note"] if pt else "n/a")
        goals, verdicts = [], []
        if name in targets:
            goals.append(f"≥{targets[name]:g}× PyTorch")
            verdicts.append(verdict(None if ratio is None else ratio >= targets[name]))
        if name in ROOFLINE_TARGETS:
            goals.append(f"≤{ROOFLINE_TARGETS[name]:g}× roofline")
            verdicts.append(verdict(None if over is None else over <= ROOFLINE_TARGETS[name]))
        if thread_baseline(name):
            goals.append(f"≥{THREAD_TARGET:g}× threads:1")
            verdicts.append(verdict(None if speedup is None else speedup >= THREAD_TARGET) +
                            (f" ({speedup:.2f}×)" if speedup else ""))
        by_round = ""
        if rounds > 1:
            values = [x["ratio"] if x["ratio"] is not None else x["speedup"] for x in per_round]
            shown = " / ".join(f"{x:.2f}" if x is not None else "n/a" for x in values)
            by_round = (" " + shown if any(x is not None for x in values) else "") + " |"
        lines.append(f"| {name} | {fmt_ms(ours) if ours else 'n/a'} | {peer_cell} | "
                     f"{f'{ratio:.2f}×' if ratio else 'n/a'} |{by_round} {f'{gflops:.1f}' if gflops else ''} | "
                     f"{fmt_ms(roof) if roof else ''} | {f'{over:.2f}' if over else ''} | "
                     f"{f'{rtf:.1f}' if rtf else ''} | {last['count']} | {'; '.join(goals)} | "
                     f"{'; '.join(verdicts)} |")
    lines.append("")
    lines.append(f"targets met: {met}, missed: {missed}")
    for name in sorted(med):
        mixed = [mixed_roofline_s(name, m) for m in meds]
        overs = [m[name]["time_s"] / r for m, r in zip(meds, mixed) if r and m.get(name, {}).get("time_s")]
        if overs:
            lines.append("")
            lines.append(f"{name} keeps {med[name]['fp32_flops'] / med[name]['flops']:.1%} of its FLOPs in fp32 (the "
                         f"forwards of model/fp32_parts.hpp); with those at the fp32 peak its roofline is "
                         f"{fmt_ms(median_of(mixed))} ms, {median_of(overs):.2f}× (the table counts them at the bf16 "
                         f"peak)")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short run")
    parser.add_argument("--no-peer", action="store_true", help="do not run the PyTorch peer")
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"), help="build directory (default: build)")
    parser.add_argument("--bench", default="", help="path of bench_model (default: <build-dir>/bin/bench_model)")
    parser.add_argument("--repetitions", type=int, default=0, help="repetitions per C++ case (default 5; quick 3)")
    parser.add_argument("--min-time", type=float, default=0.0,
                        help="--benchmark_min_time per repetition in seconds (default 0.5; quick 0.1)")
    parser.add_argument("--filter", default="", help="regular expression selecting cases (C++ and peer)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="run bench_model and the peer this many times, alternating, and report medians over "
                             "the rounds (on a machine whose speed drifts; default 1)")
    parser.add_argument("--peer-json", action="append", default=[],
                        help="reuse this saved peer JSON instead of running the peer (once per round)")
    parser.add_argument("--cpp-json", action="append", default=[],
                        help="reuse this saved bench_model JSON instead of running it (once per round)")
    parser.add_argument("--out-dir", default="", help="where results go (default: <build-dir>/bench-results)")
    args = parser.parse_args()

    repetitions = args.repetitions or (3 if args.quick else 5)
    min_time = args.min_time or (0.1 if args.quick else 0.5)
    out_dir = args.out_dir or os.path.join(args.build_dir, "bench-results")
    os.makedirs(out_dir, exist_ok=True)
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    if (args.cpp_json or args.peer_json) and args.rounds > 1:
        parser.error("--rounds runs the programs; to print a table again, give each round's --cpp-json and "
                     "--peer-json instead")
    if args.peer_json and args.cpp_json and len(args.peer_json) != len(args.cpp_json):
        parser.error("give as many --peer-json files as --cpp-json files (one of each per round)")

    rounds = len(args.cpp_json) if args.cpp_json else len(args.peer_json) if args.peer_json else args.rounds

    def saved(kind, r):  # where round r's results go
        return os.path.join(out_dir, f"{kind}.json" if rounds == 1 else f"{kind}.round{r + 1}.json")

    exe = None if args.cpp_json else ensure_benchmark(args.build_dir, "bench_model", args.bench)
    runs = []
    for r in range(rounds):
        if rounds > 1:
            log(f"== round {r + 1} of {rounds}")
        if args.cpp_json:
            with open(args.cpp_json[r], encoding="utf-8") as f:
                cpp = json.load(f)
        else:
            load_start = load_average()
            cpp = run_cpp(exe, saved("bench_model", r), repetitions, min_time, args.filter)
            cpp.setdefault("context", {})["load_avg_start"] = load_start
            cpp["context"]["freemo_run"] = "quick" if args.quick else "full"
        if args.peer_json:
            with open(args.peer_json[r], encoding="utf-8") as f:
                peer = json.load(f)
        elif args.no_peer:
            peer = None
        else:
            peer = run_peer(saved("peer_pytorch_model", r), args.quick, args.filter)
        if not args.cpp_json:
            cpp["context"]["load_avg_end"] = load_average()
            with open(saved("bench_model", r), "w", encoding="utf-8") as f:
                json.dump(cpp, f, indent=1)
        runs.append((cpp, peer))

    md = table(runs, runs[-1][0].get("context", {}).get("freemo_run", "quick" if args.quick else "full") == "quick")
    with open(os.path.join(out_dir, "model_benchmarks.md"), "w", encoding="utf-8") as f:
        f.write(md)
    print(md, end="")
    log(f"raw results and this table: {out_dir}/")


if __name__ == "__main__":
    main()
