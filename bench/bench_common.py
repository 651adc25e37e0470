"""What the benchmark runners (run_layer_benchmarks.py, run_mfcc_benchmarks.py, run_model_benchmarks.py) share:
the repository's place, the interpreter that sees Debian's numpy and torch, messages on stderr, the machine's
description, building a benchmark program on demand and running it with Google Benchmark's JSON output."""
import json
import os
import platform
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEER_PYTHON = "/usr/bin/python3"  # Debian's numpy/torch are only visible to Debian's interpreter


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def cpu_model():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def load_average():
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def ensure_benchmark(build_dir, target, explicit=None):
    """The benchmark program `target`: `explicit` when given, else <build_dir>/bin/<target>, configured (Release,
    benchmarks on) and built first when it is not there."""
    if explicit:
        return explicit
    exe = os.path.join(build_dir, "bin", target)
    if os.path.exists(exe):
        return exe
    log(f"building {target} in {build_dir}")
    configure = ["cmake", "-S", REPO, "-B", build_dir, "-DCMAKE_BUILD_TYPE=Release", "-DFREEMO_BUILD_BENCHMARKS=ON"]
    if shutil.which("ninja") and not os.path.exists(os.path.join(build_dir, "CMakeCache.txt")):
        configure += ["-G", "Ninja"]
    subprocess.run(configure, check=True, stdout=sys.stderr)
    subprocess.run(["cmake", "--build", build_dir, "--target", target, "-j2"], check=True, stdout=sys.stderr)
    return exe


def run_cpp(exe, out_json, repetitions, min_time, bench_filter=None):
    """Runs a Google Benchmark program (aggregates only) and returns its JSON report."""
    cmd = [exe, f"--benchmark_repetitions={repetitions}", "--benchmark_report_aggregates_only=true",
           f"--benchmark_min_time={min_time}", f"--benchmark_out={out_json}", "--benchmark_out_format=json"]
    if bench_filter:
        cmd.append(f"--benchmark_filter={bench_filter}")
    log("$ " + " ".join(cmd))
    subprocess.run(cmd, check=True, stdout=sys.stderr)  # the console table goes to stderr, the summary to stdout
    with open(out_json, encoding="utf-8") as f:
        return json.load(f)
