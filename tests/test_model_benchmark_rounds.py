#!/usr/bin/python3
"""bench/run_model_benchmarks.py over several rounds: each time is the median over the rounds, each ratio the median
of the rounds' own ratios (not the ratio of the medians), the thread speed-up likewise, and the verdicts follow the
medians. Runs on made-up Google Benchmark and peer JSON, so it needs neither bench_model nor torch."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "bench"))
import run_model_benchmarks as runner  # noqa: E402


def cpp_run(times_ms, peak_gflops):
    """A bench_model report with the median aggregates of the given cases (CPU = wall time, in ms)."""
    benchmarks = []
    for name, ms in times_ms.items():
        run_name = name + "/real_time" if name.startswith("TrainerStep/") else name
        benchmarks.append({"run_name": run_name, "run_type": "aggregate", "aggregate_name": "median",
                           "time_unit": "ms", "cpu_time": ms, "real_time": ms, "repetitions": 5,
                           "FLOP_per_call": 1e9, "GFLOP/s": 1.0 / ms * 1e3})
    benchmarks.append({"run_name": "Peak/GEMM/fp32", "run_type": "aggregate", "aggregate_name": "median",
                       "time_unit": "ms", "cpu_time": 10, "real_time": 10, "repetitions": 5,
                       "FLOP_per_call": 1e9, "GFLOP/s": peak_gflops})
    return {"context": {"date": "2026-12-24T00:00:00+00:00"}, "benchmarks": benchmarks}


def peer_run(times_ms):
    return {"cases": {name: {"median_s": ms / 1e3, "count": 3} for name, ms in times_ms.items()}}


def row(md, name):
    for line in md.splitlines():
        if line.startswith(f"| {name} |"):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(f"no row {name} in:\n{md}")


def main():
    b64 = "Generate/trans/B64/fp32"
    one, two = "TrainerStep/B64+64/fp32/threads:1", "TrainerStep/B64+64/fp32/threads:2"
    two_shards = "TrainerStep/B64+64/fp32/threads:2/shards:2"
    # Round ratios 3.00, 0.96, 1.33: median 1.33 < 1.5, missed; the ratio of the median times, 240 / 150 = 1.6,
    # would have met it.
    ours = [100.0, 250.0, 150.0]
    theirs = [300.0, 240.0, 200.0]
    # Thread speed-ups 2.0, 1.5, 1.9: median 1.9 (met).
    t1 = [1000.0, 1500.0, 1900.0]
    t2 = [500.0, 1000.0, 1000.0]
    # Two shards per mode, judged against the same 1-thread step: 1.25, 1.88, 1.73, median 1.73 (missed).
    t2s = [800.0, 800.0, 1100.0]
    runs = [(cpp_run({b64: ours[r], one: t1[r], two: t2[r], two_shards: t2s[r]}, 100.0 + 10 * r),
             peer_run({b64: theirs[r]}))
            for r in range(3)]
    md = runner.table(runs, quick=False)
    failures = []

    def check(what, got, want):
        if got != want:
            failures.append(f"{what}: {got!r}, expected {want!r}")

    cells = row(md, b64)
    check("ours (median of 100, 250, 150 ms)", cells[1], "150.0")
    check("PyTorch (median of 300, 240, 200 ms)", cells[2], "240.0")
    check("ratio (median of the rounds' 3.00, 0.96, 1.33)", cells[3], "1.33×")
    check("ratio by round", cells[4], "3.00 / 0.96 / 1.33")
    check("verdict", cells[-1], "**missed**")
    cells = row(md, two)
    check("thread speed-ups by round", cells[4], "2.00 / 1.50 / 1.90")
    check("thread verdict", cells[-1], "met (1.90×)")
    cells = row(md, two_shards)
    check("two shards: speed-ups by round against threads:1", cells[4], "1.25 / 1.88 / 1.73")
    check("two shards: verdict", cells[-1], "**missed** (1.73×)")
    if "3 rounds" not in md:
        failures.append("the header does not say how many rounds")
    # One round: the table has no 'ratio by round' column and the ratio is that run's.
    md1 = runner.table(runs[:1], quick=False)
    cells = row(md1, b64)
    check("one round: ratio", cells[3], "3.00×")
    check("one round: verdict", cells[-1], "met")
    if "ratio by round" in md1:
        failures.append("a one-round table has a 'ratio by round' column")
    # A bf16 training case with 1e8 of its 1e9 FLOPs kept in fp32: the table's roofline counts all of them at the
    # bf16 peak (1e9 / 200 GFLOP/s = 5 ms), the note under it the kept ones at the fp32 peak (0.9e9 / 200 + 1e8 /
    # 100 GFLOP/s = 5.5 ms; ours 11 ms: 2.00x).
    bf = "TrainStep/B64+64/bf16"
    run = cpp_run({bf: 11.0}, 100.0)
    for b in run["benchmarks"]:
        if b["run_name"] == bf:
            b["fp32_FLOP_per_call"] = 1e8
    run["benchmarks"].append({"run_name": "Peak/GEMM/bf16", "run_type": "aggregate", "aggregate_name": "median",
                              "time_unit": "ms", "cpu_time": 5, "real_time": 5, "repetitions": 5,
                              "FLOP_per_call": 1e9, "GFLOP/s": 200.0})
    mdb = runner.table([(run, None)], quick=False)
    cells = row(mdb, bf)
    check("bf16 training: roofline at the bf16 peak", cells[5], "5.0")
    check("bf16 training: x roofline", cells[6], "2.20")
    note = [line for line in mdb.splitlines() if line.startswith(bf + " keeps")]
    check("bf16 training: the note on its fp32 FLOPs", note,
          [f"{bf} keeps 10.0% of its FLOPs in fp32 (the forwards of model/fp32_parts.hpp); with those at the fp32 "
           "peak its roofline is 5.5 ms, 2.00× (the table counts them at the bf16 peak)"])
    if failures:
        print("\n".join(failures))
        print(md)
        return 1
    print("run_model_benchmarks rounds: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
