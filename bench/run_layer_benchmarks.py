#!/usr/bin/python3
"""Runs the layer benchmarks (bench_layers) and their PyTorch peer, and prints the comparison as a markdown table.

  bench/run_layer_benchmarks.py            full run: 5 repetitions of every C++ case, the whole peer (~5 minutes)
  bench/run_layer_benchmarks.py --quick    short run (~1 minute): fewer, shorter repetitions; the peer skips its
                                           seconds-long batch-64 LSTM cases (--no-peer skips it altogether)

bench_layers is taken from <build-dir>/bin (default <repo>/build); when it is missing, the script configures and
builds that one target there. Raw results (Google Benchmark JSON, peer JSON) and the table are written to
<build-dir>/bench-results/. Only medians are quoted. Times are CPU time per call of the one thread on both sides.

Targets: batch 1 at least 5x faster than PyTorch (same machine, one thread); batch 64 at least 50% of this machine's
GEMM peak (Eigen, square float GEMM, best of the measured sizes, measured in the same program).

The peer runs as a user would run it (bench/peer_blas.py): on OpenBLAS with its fastest kernel set whose float32
product agrees with a float64 one, one thread; the table's header names them and warns on the reference BLAS.
"""

import argparse
import datetime
import json
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import PEER_PYTHON, REPO, cpu_model, ensure_benchmark, load_average, log, run_cpp  # noqa: E402
from peer_blas import choose_environment, describe  # noqa: E402

PEER = os.path.join(REPO, "bench", "peer_pytorch_layers.py")

BATCH1_SPEEDUP_TARGET = 5.0
BATCH64_PEAK_TARGET = 0.5








def run_peer(out_json, quick, peer_filter):
    if not os.path.exists(PEER_PYTHON):
        log(f"{PEER_PYTHON} not found: skipping the PyTorch peer")
        return None
    env, blas = choose_environment(log)
    cmd = [PEER_PYTHON, PEER, "--out", out_json]
    if quick:
        # The batch-64 LSTM cases take the longest: leave them to the full run.
        cmd += ["--budget", "0.2", "--min-reps", "2", "--filter", peer_filter or r"^(?!LSTM.*/B64$)"]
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
    """{case name: {"time_s", "gflops"}} from the median aggregates of the Google Benchmark JSON."""
    out = {}
    for b in cpp.get("benchmarks", []):
        if b.get("run_type") != "aggregate" or b.get("aggregate_name") != "median":
            continue
        name = b["run_name"]
        out[name] = {"time_s": b["cpu_time"] * UNIT_SECONDS[b.get("time_unit", "ns")],
                     "gflops": b.get("GFLOP/s", float("nan")),
                     "repetitions": b.get("repetitions", 0)}
    return out


def fmt_time(s):
    if s is None:
        return "n/a"
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.2f} ms"
    return f"{s * 1e6:.1f} µs"


def table(cpp, peer, quick):
    med = medians(cpp)
    gemm = {int(k.split("/")[1]): v for k, v in med.items() if k.startswith("GemmPeak/")}
    peak = max((v["gflops"] for v in gemm.values()), default=float("nan"))
    peak_size = max(gemm, key=lambda n: gemm[n]["gflops"]) if gemm else 0
    peer_cases = (peer or {}).get("cases", {})
    ctx = cpp.get("context", {})

    lines = []
    lines.append(f"## freemo layer benchmarks ({'quick' if quick else 'full'} run), one thread, float32")
    lines.append("")
    lines.append(f"- date: {ctx.get('date') or datetime.datetime.now().astimezone().isoformat(timespec='minutes')}")
    lines.append(f"- CPU: {cpu_model()} ({os.cpu_count()} logical CPUs; "
                 f"load average at the start {ctx.get('load_avg_start', 'unknown')})")
    lines.append(f"- Eigen {ctx.get('eigen_version', '?')}, SIMD: {ctx.get('eigen_simd', '?')}; "
                 f"{ctx.get('library_build_type', '?')} build of Google Benchmark")
    if gemm:
        sizes = ", ".join(f"{n}³ {gemm[n]['gflops']:.1f}" for n in sorted(gemm))
        lines.append(f"- GEMM peak (Eigen, square row-major float, median GFLOP/s): {sizes}; "
                     f"**peak = {peak:.1f} GFLOP/s** ({peak_size}³)")
    if peer:
        lines.append(f"- PyTorch peer: torch {peer.get('torch')}, {describe(peer.get('blas_report'))}; mapped "
                     f"{', '.join(peer.get('blas_libraries', [])) or 'no BLAS library'}; oneDNN enabled: "
                     f"{peer.get('mkldnn_enabled')}; torch.set_num_threads({peer.get('threads')}); float32")
    else:
        lines.append("- PyTorch peer: not run")
    reps = {v["repetitions"] for v in med.values()}
    lines.append(f"- medians of {'/'.join(str(r) for r in sorted(reps))} repetitions (C++) and of every timed call "
                 f"(peer); CPU time per call")
    lines.append("")
    lines.append("| case | freemo median | GFLOP/s | PyTorch median | speed-up | of GEMM peak | target |")
    lines.append("|---|---:|---:|---:|---:|---:|---|")
    met = missed = 0
    for name, v in med.items():
        if name.startswith("GemmPeak/"):
            continue
        p = peer_cases.get(name)
        pt = p["median_s"] if p else None
        speedup = pt / v["time_s"] if pt else None
        frac = v["gflops"] / peak if peak == peak and peak > 0 else float("nan")
        batch = int(re.search(r"/B(\d+)$", name).group(1))
        if batch == 1:
            if speedup is None:
                verdict = "≥5× PyTorch: not measured"
            elif speedup >= BATCH1_SPEEDUP_TARGET:
                verdict = f"≥5× PyTorch: met"
                met += 1
            else:
                verdict = f"≥5× PyTorch: **missed** ({speedup:.1f}×)"
                missed += 1
        else:
            if frac >= BATCH64_PEAK_TARGET:
                verdict = "≥50% peak: met"
                met += 1
            else:
                verdict = f"≥50% peak: **missed** ({frac * 100:.0f}%)"
                missed += 1
        lines.append(f"| {name} | {fmt_time(v['time_s'])} | {v['gflops']:.1f} | {fmt_time(pt)} | "
                     f"{f'{speedup:.1f}×' if speedup else 'n/a'} | {frac * 100:.0f}% | {verdict} |")
    lines.append("")
    lines.append(f"targets met: {met}, missed: {missed}"
                 + ("" if peer or not quick else " (batch-1 targets need the peer)"))
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="short run (about a minute)")
    parser.add_argument("--no-peer", action="store_true", help="do not run the PyTorch peer")
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"), help="build directory (default: build)")
    parser.add_argument("--bench", default="", help="path of bench_layers (default: <build-dir>/bin/bench_layers)")
    parser.add_argument("--repetitions", type=int, default=0, help="repetitions per C++ case (default 5; quick 3)")
    parser.add_argument("--min-time", type=float, default=0.0,
                        help="--benchmark_min_time per repetition in seconds (default 0.5; quick 0.05)")
    parser.add_argument("--filter", default="", help="regular expression selecting cases (C++ and peer)")
    parser.add_argument("--peer-json", default="", help="reuse this saved peer JSON instead of running the peer")
    parser.add_argument("--cpp-json", default="",
                        help="reuse this saved bench_layers JSON instead of running the C++ benchmarks")
    parser.add_argument("--out-dir", default="", help="where results go (default: <build-dir>/bench-results)")
    args = parser.parse_args()

    repetitions = args.repetitions or (3 if args.quick else 5)
    min_time = args.min_time or (0.05 if args.quick else 0.5)
    out_dir = args.out_dir or os.path.join(args.build_dir, "bench-results")
    os.makedirs(out_dir, exist_ok=True)
    load_start = load_average()

    if args.cpp_json:
        with open(args.cpp_json, encoding="utf-8") as f:
            cpp = json.load(f)
    else:
        exe = ensure_benchmark(args.build_dir, "bench_layers", args.bench)
        cpp = run_cpp(exe, os.path.join(out_dir, "bench_layers.json"), repetitions, min_time, args.filter)
        cpp.setdefault("context", {})["load_avg_start"] = load_start
        cpp["context"]["freemo_run"] = "quick" if args.quick else "full"
        with open(os.path.join(out_dir, "bench_layers.json"), "w", encoding="utf-8") as f:
            json.dump(cpp, f, indent=1)
    if args.peer_json:
        with open(args.peer_json, encoding="utf-8") as f:
            peer = json.load(f)
    elif args.no_peer:
        peer = None
    else:
        peer = run_peer(os.path.join(out_dir, "peer_pytorch_layers.json"), args.quick, args.filter)

    md = table(cpp, peer, cpp.get("context", {}).get("freemo_run", "quick" if args.quick else "full") == "quick")
    with open(os.path.join(out_dir, "layer_benchmarks.md"), "w", encoding="utf-8") as f:
        f.write(md)
    print(md, end="")
    log(f"raw results and this table: {out_dir}/")


if __name__ == "__main__":
    main()
