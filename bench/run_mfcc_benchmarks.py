#!/usr/bin/python3
"""Runs the MFCC benchmarks (bench_mfcc) and their peers (bench/peer_mfcc.py) in one go and prints the comparison
as a markdown table (docs/performance.md, section "MFCC front end").

  bench/run_mfcc_benchmarks.py [BUILD_DIR]          5 repetitions of every C++ case, 7 timed calls per peer case
  bench/run_mfcc_benchmarks.py --quick [BUILD_DIR]  shorter C++ repetitions (still 5), 5 peer calls

bench_mfcc is taken from <build-dir>/bin (default <repo>/build); when it is missing, the script configures and builds
that one target there. Raw results and the table go to <build-dir>/bench-results/mfcc-*. Only medians are quoted;
times are CPU time of one thread on both sides (the peer runs with torch.set_num_threads(1) and
OPENBLAS_NUM_THREADS=1, on the BLAS and kernel set bench/peer_blas.py chooses, as the PyTorch peers do; the table
names them).

Targets: psf_paper at least 5000x real time on one core; kaldi at least 4x faster than torchaudio's
compliance.kaldi.mfcc. Both are judged on the exact (double-precision) variant, the one that reproduces the peers.
"""

import argparse
import datetime
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import PEER_PYTHON, REPO, cpu_model, ensure_benchmark, log, run_cpp  # noqa: E402
from peer_blas import choose_environment  # noqa: E402

PEER = os.path.join(REPO, "bench", "peer_mfcc.py")
PSF_PAPER_RTF_TARGET = 5000.0
KALDI_SPEEDUP_TARGET = 4.0
UNIT_SECONDS = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}










def run_peer(out_json, reps):
    if not os.path.exists(PEER_PYTHON):
        log(f"{PEER_PYTHON} not found: no peers")
        return None
    env, _ = choose_environment(log)
    env = dict(env, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [PEER_PYTHON, PEER, "--out", out_json, "--reps", str(reps)]
    log("$ OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 " + " ".join(cmd))
    if subprocess.run(cmd, env=env).returncode != 0:
        log("the peer failed (numpy/torchaudio for /usr/bin/python3?): continuing without it")
        return None
    with open(out_json, encoding="utf-8") as f:
        return json.load(f)


def medians(cpp):
    out = {}
    for b in cpp.get("benchmarks", []):
        if b.get("run_type") == "aggregate" and b.get("aggregate_name") == "median":
            out[b["run_name"]] = {"time_s": b["cpu_time"] * UNIT_SECONDS[b.get("time_unit", "ns")],
                                  "rtf": b.get("RTF", float("nan")), "audio_s": b.get("audio_s", float("nan")),
                                  "repetitions": b.get("repetitions", 0)}
    return out


def table(cpp, peer, quick):
    med = medians(cpp)
    ctx = cpp.get("context", {})
    pc = (peer or {}).get("cases", {})
    lines = [f"## freemo MFCC benchmarks ({'quick' if quick else 'full'} run), one thread", ""]
    lines.append(f"- date: {ctx.get('date') or datetime.datetime.now().astimezone().isoformat(timespec='minutes')}")
    lines.append(f"- CPU: {cpu_model()} ({os.cpu_count()} logical CPUs; load average at the start "
                 f"{' '.join(f'{v:.2f}' for v in ctx.get('load_avg', [])) or 'unknown'})")
    lines.append(f"- signal: tests/fixtures/audio/speech_a.wav repeated to "
                 f"{next(iter(med.values()))['audio_s']:.0f} s, 16 kHz; "
                 f"C++ medians of {'/'.join(sorted({str(v['repetitions']) for v in med.values()}))} repetitions, "
                 f"peer medians of {(peer or {}).get('reps', 0)} calls; CPU time")
    if peer:
        e = peer.get("env", {})
        lines.append(f"- peers: numpy {peer.get('numpy')} (tests/reference/psf_reference.py), torch {peer.get('torch')} "
                     f"/ torchaudio {peer.get('torchaudio')} with torch.set_num_threads({peer.get('threads')}); "
                     f"OPENBLAS_CORETYPE={e.get('OPENBLAS_CORETYPE') or '(unset)'}, "
                     f"OPENBLAS_L2_SIZE={e.get('OPENBLAS_L2_SIZE') or '(unset)'}, "
                     f"OPENBLAS_NUM_THREADS={e.get('OPENBLAS_NUM_THREADS') or '(unset)'}")
    else:
        lines.append("- peers: not run")
    lines.append("")
    lines.append("| preset | freemo exact (C=double) | RTF | freemo fast (C=float) | RTF | peer | peer median | peer RTF "
                 "| speed-up (exact) | target |")
    lines.append("|---|---:|---:|---:|---:|---|---:|---:|---:|---|")
    peer_name = {"psf_paper": "psf algorithm (numpy)", "psf_dev": "psf algorithm (numpy)",
                 "kaldi": "torchaudio kaldi.mfcc"}
    missed = 0
    for preset in ("psf_paper", "psf_dev", "kaldi"):
        ex, fa = med.get(f"Mfcc/{preset}/exact"), med.get(f"Mfcc/{preset}/fast")
        if not ex:
            continue
        p = pc.get(preset)
        speedup = p["median_s"] / ex["time_s"] if p else None
        verdict = ""
        if preset == "psf_paper":
            ok = ex["rtf"] >= PSF_PAPER_RTF_TARGET
            verdict = f"≥{PSF_PAPER_RTF_TARGET:.0f}× real time: " + ("met" if ok else f"**missed** ({ex['rtf']:.0f}×)")
            missed += not ok
        elif preset == "kaldi":
            if speedup is None:
                verdict = "≥4× torchaudio: not measured"
            else:
                ok = speedup >= KALDI_SPEEDUP_TARGET
                verdict = "≥4× torchaudio: " + ("met" if ok else f"**missed** ({speedup:.2f}×)")
                missed += not ok
        lines.append(
            f"| {preset} | {ex['time_s'] * 1e3:.2f} ms | {ex['rtf']:.0f}× | "
            f"{fa['time_s'] * 1e3:.2f} ms | {fa['rtf']:.0f}× | {peer_name[preset]} | "
            + (f"{p['median_s'] * 1e3:.1f} ms | {p['rtf']:.0f}× | {speedup:.1f}× |" if p else "n/a | n/a | n/a |")
            + f" {verdict} |")
    pro = med.get("Prosody")
    if pro:
        lines.append("")
        lines.append(f"Prosody (log energy + onset strength and picking + YIN pitch): {pro['time_s'] * 1e3:.1f} ms, "
                     f"{pro['rtf']:.0f}× real time.")
    lines.append("")
    lines.append(f"targets missed: {missed}")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build_dir", nargs="?", default=os.path.join(REPO, "build"))
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    build = os.path.abspath(args.build_dir)
    exe = ensure_benchmark(build, "bench_mfcc")
    res = os.path.join(build, "bench-results")
    os.makedirs(res, exist_ok=True)
    cpp = run_cpp(exe, os.path.join(res, "mfcc-cpp.json"), 5, 0.2 if args.quick else 1.0)
    peer = run_peer(os.path.join(res, "mfcc-peer.json"), 5 if args.quick else 7)
    text = table(cpp, peer, args.quick)
    with open(os.path.join(res, "mfcc-table.md"), "w", encoding="utf-8") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
