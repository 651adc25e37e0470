#!/usr/bin/python3
"""Runs bench_generators (the paper and small presets and the extensions of examples/extend/ at the paper's sizes,
every case of freemo/bench/generator_benchmarks.hpp) and prints one markdown table of the models side by side: a row
per case, a column per model, each cell the median time, GFLOP/s and the fraction of this machine's GEMM peak
(Peak/GEMM/fp32 of the same run), with the models' parameter counts in the first row.

  bench/run_generator_benchmarks.py                  every model, 5 repetitions of every case (about 10 minutes on
                                                     an idle 2-core machine)
  bench/run_generator_benchmarks.py --quick          3 repetitions of 0.1 s
  bench/run_generator_benchmarks.py --filter '^(paper|gru-encoder)/'   some models (Peak/GEMM always runs)
  bench/run_generator_benchmarks.py --rows           one row per model and case instead, with the time relative to
                                                     the reference model (--reference, default paper) and the RTF

A program of one's own built with freemo_add_generator_benchmark prints the same table with --bench PATH
(docs/benchmarking.md). bench_generators is taken from <build-dir>/bin (default <repo>/build) and built there when
missing. The raw results (Google Benchmark JSON) and the table go to <build-dir>/bench-results/. Only medians are
quoted: CPU time per call of the one thread, except TrainStep on 2 or more threads: wall time.
"""

import argparse
import datetime
import json
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import REPO, cpu_model, ensure_benchmark, load_average, log, run_cpp  # noqa: E402

UNIT_SECONDS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}
PEAK = "Peak/GEMM/fp32"
CASE = re.compile(r"^(?P<model>[^/]+)/(?P<case>(Generate|Stream|Objective|TrainStep)/.+)$")
CASE_ORDER = ["Generate", "Stream", "Objective", "TrainStep"]


def wall_clock(name):
    """Whether a case is read in wall time: a Trainer step on more than one thread (the calling thread's CPU time
    leaves the others out). Every other case, the 1-thread step included, is read in the CPU time of its thread."""
    m = re.search(r"(^|/)TrainStep/.*/threads:(\d+)$", name)
    return bool(m) and int(m.group(2)) > 1


def medians(cpp):
    """{run name without /real_time: {"time_s", "gflops", "rtf", "parameters", "repetitions"}} from the medians;
    GFLOP/s and RTF are recomputed from the time the table shows (FLOP_per_call / time)."""
    out = {}
    for b in cpp.get("benchmarks", []):
        if b.get("run_type") != "aggregate" or b.get("aggregate_name") != "median":
            continue
        unit = UNIT_SECONDS[b.get("time_unit", "ns")]
        name = b["run_name"].removesuffix("/real_time")
        wall = wall_clock(name)
        t = (b["real_time"] if wall else b["cpu_time"]) * unit
        clock = b["real_time"] if b["run_name"].endswith("/real_time") else b["cpu_time"]  # the counters' clock
        scale = clock * unit / t if t else 1.0
        flops = b.get("FLOP_per_call")
        out[name] = {"time_s": t, "wall": wall,
                     "gflops": flops / t * 1e-9 if flops and t else b.get("GFLOP/s"),
                     "rtf": b["RTF"] * scale if b.get("RTF") else None, "parameters": b.get("parameters"),
                     "repetitions": b.get("repetitions", 0)}
    return out


def fmt_time(s):
    if s is None:
        return "n/a"
    if s >= 1:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.1f} ms" if s < 0.1 else f"{s * 1e3:.0f} ms"
    return f"{s * 1e6:.0f} µs"


def fmt_params(n):
    if not n:
        return "n/a"
    return f"{n / 1e6:.2f} M" if n >= 1e5 else f"{int(n):,}"


def case_key(case):
    head = case.split("/")[0]
    return (CASE_ORDER.index(head) if head in CASE_ORDER else len(CASE_ORDER),)


def collect(med):
    """models in run order, cases in the header's order, {(model, case): median}"""
    models, cases, cells = [], [], {}
    for name, v in med.items():
        m = CASE.match(name)
        if not m:
            continue
        if m["model"] not in models:
            models.append(m["model"])
        if m["case"] not in cases:
            cases.append(m["case"])
        cells[(m["model"], m["case"])] = v
    cases.sort(key=case_key)  # stable: the run's order within a kind
    return models, cases, cells


def header(cpp, med, quick, models):
    ctx = cpp.get("context", {})
    peak = med.get(PEAK, {}).get("gflops")
    reps = sorted({v["repetitions"] for v in med.values()})
    lines = [f"## freemo generator benchmarks ({'quick' if quick else 'full'} run), one thread", ""]
    lines.append(f"- date: {ctx.get('date') or datetime.datetime.now().astimezone().isoformat(timespec='minutes')}")
    lines.append(f"- CPU: {cpu_model()} ({os.cpu_count()} logical CPUs); load average at the start "
                 f"{ctx.get('load_avg_start', 'unknown')}, at the end {ctx.get('load_avg_end', 'unknown')}")
    lines.append(f"- Eigen {ctx.get('eigen_version', '?')}, SIMD: {ctx.get('eigen_simd', '?')}, Eigen threads "
                 f"{ctx.get('eigen_threads', '?')}; GEMM peak of this run ({PEAK}, 1024³ product): "
                 f"{f'{peak:.1f} GFLOP/s' if peak else 'not measured'}")
    for m in models:  # the models of the table, as the program describes them
        if f"model {m}" in ctx:
            lines.append(f"- {m}: {ctx[f'model {m}']}")
    lines.append(f"- medians of {'/'.join(map(str, reps)) or '?'} repetitions; CPU time per call of the one thread "
                 f"(TrainStep on 2 or more threads: wall time, its GFLOP/s too, so its fraction of the one-core peak "
                 f"may pass 100 %); GFLOP/s from the layers' nominal FLOPs (nn/flops.hpp; 3 × forward with a "
                 f"backward; nominal counts include work the kit skips, so a large batch may pass 100 % too)")
    lines.append("")
    return lines, peak


def side_by_side(cpp, quick):
    med = medians(cpp)
    models, cases, cells = collect(med)
    lines, peak = header(cpp, med, quick, models)
    lines.append("| case | " + " | ".join(models) + " |")
    lines.append("|---|" + "---:|" * len(models))
    params = [fmt_params(next((cells[(m, c)]["parameters"] for c in cases if (m, c) in cells), None)) for m in models]
    lines.append("| parameters | " + " | ".join(params) + " |")
    for c in cases:
        row = []
        for m in models:
            v = cells.get((m, c))
            if not v:
                row.append("")
                continue
            g = v["gflops"]
            frac = f" · {g / peak:.0%}" if g and peak else ""
            row.append(f"{fmt_time(v['time_s'])} · {g:.1f} GFLOP/s{frac}" if g else fmt_time(v["time_s"]))
        lines.append(f"| {c} | " + " | ".join(row) + " |")
    lines.append("")
    lines.append("Each cell: median time · GFLOP/s · fraction of the GEMM peak.")
    return "\n".join(lines) + "\n"


def by_rows(cpp, quick, reference):
    med = medians(cpp)
    models, cases, cells = collect(med)
    lines, peak = header(cpp, med, quick, models)
    ref = reference if reference in models else (models[0] if models else None)
    lines.append(f"| case | model | parameters | median | × {ref} | GFLOP/s | of GEMM peak | RTF |")
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|")
    for c in cases:
        base = cells.get((ref, c))
        for m in models:
            v = cells.get((m, c))
            if not v:
                continue
            g = v["gflops"]
            ratio = f"{v['time_s'] / base['time_s']:.2f}" if base and base["time_s"] else ""
            gflops = f"{g:.1f}" if g else ""
            frac = f"{g / peak:.0%}" if g and peak else ""
            rtf = f"{v['rtf']:.1f}" if v.get("rtf") else ""
            lines.append(f"| {c} | {m} | {fmt_params(v['parameters'])} | {fmt_time(v['time_s'])} | {ratio} | "
                         f"{gflops} | {frac} | {rtf} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 repetitions of 0.1 s")
    parser.add_argument("--build-dir", default=os.path.join(REPO, "build"), help="build directory (default: build)")
    parser.add_argument("--bench", default="", help="the program (default: <build-dir>/bin/bench_generators)")
    parser.add_argument("--repetitions", type=int, default=0, help="repetitions per case (default 5; quick 3)")
    parser.add_argument("--min-time", type=float, default=0.0,
                        help="--benchmark_min_time per repetition in seconds (default 0.5; quick 0.1)")
    parser.add_argument("--filter", default="", help="regular expression selecting cases (Peak/GEMM always runs)")
    parser.add_argument("--rows", action="store_true", help="one row per model and case")
    parser.add_argument("--reference", default="paper", help="the model the --rows table divides by (default paper)")
    parser.add_argument("--cpp-json", default="", help="print the table again from this saved JSON report")
    parser.add_argument("--out-dir", default="", help="where results go (default: <build-dir>/bench-results)")
    args = parser.parse_args()

    repetitions = args.repetitions or (3 if args.quick else 5)
    min_time = args.min_time or (0.1 if args.quick else 0.5)
    out_dir = args.out_dir or os.path.join(args.build_dir, "bench-results")
    os.makedirs(out_dir, exist_ok=True)
    out_json = os.path.join(out_dir, "bench_generators.json")
    if args.cpp_json:
        with open(args.cpp_json, encoding="utf-8") as f:
            cpp = json.load(f)
    else:
        load_start = load_average()
        exe = ensure_benchmark(args.build_dir, "bench_generators", args.bench)
        bench_filter = f"({args.filter})|^{re.escape(PEAK)}$" if args.filter else None
        cpp = run_cpp(exe, out_json, repetitions, min_time, bench_filter)
        cpp.setdefault("context", {})["load_avg_start"] = load_start
        cpp["context"]["load_avg_end"] = load_average()
        cpp["context"]["freemo_run"] = "quick" if args.quick else "full"
        with open(out_json, "w", encoding="utf-8") as f:
            json.dump(cpp, f, indent=1)
    quick = cpp.get("context", {}).get("freemo_run", "quick" if args.quick else "full") == "quick"
    md = by_rows(cpp, quick, args.reference) if args.rows else side_by_side(cpp, quick)
    with open(os.path.join(out_dir, "generator_benchmarks.md"), "w", encoding="utf-8") as f:
        f.write(md)
    print(md, end="")
    log(f"raw results and this table: {out_dir}/")


if __name__ == "__main__":
    main()
