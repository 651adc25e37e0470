#!/usr/bin/python3
"""Peers of bench/bench_mfcc.cpp, timed on the same 20 s signal (tests/fixtures/audio/speech_a.wav repeated):

  psf_paper, psf_dev   python_speech_features 0.6.1's algorithm as the numpy reimplementation
                       tests/reference/psf_reference.py computes it (python_speech_features itself is not installable
                       here; the reimplementation follows the library step by step, float64 numpy, so its cost is the
                       library's up to the module-call overhead)
  kaldi                torchaudio.compliance.kaldi.mfcc(x[None], dither=0, energy_floor=0, use_energy=True) on the
                       int16 values as a float32 tensor, torch.set_num_threads(1)

Each case: one warm-up call, then --reps timed calls (default 7); CPU time of the process per call
(time.process_time), so a thread that waits for a core is not charged. Writes JSON: {"cases": {name: {"median_s",
"min_s", "times_s", "audio_s"}}, "env": {...}, versions}. Run it with OPENBLAS_NUM_THREADS=1 for a one-thread
comparison (bench/run_mfcc_benchmarks.py does); OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE are left as the environment
sets them and recorded.
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "tests", "reference"))
import psf_reference  # noqa: E402

SIGNAL_SECONDS = 20.0


def signal():
    x, rate = psf_reference.read_wav_int16(os.path.join(REPO, "tests", "fixtures", "audio", "speech_a.wav"))
    assert rate == 16000
    n = int(SIGNAL_SECONDS * 16000)
    return np.resize(x, n)  # repeats the clip, like bench_mfcc.cpp


def timed(fn, reps):
    fn()  # warm-up
    times = []
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "times_s": times}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    if args.reps < 5:
        ap.error("--reps must be at least 5")

    x = signal()
    audio_s = len(x) / 16000
    cases = {}
    cases["psf_paper"] = timed(lambda: psf_reference.psf_paper(x), args.reps)
    cases["psf_dev"] = timed(lambda: psf_reference.psf_dev(x), args.reps)
    info = {"numpy": np.__version__}
    try:
        import torch
        import torchaudio

        torch.set_num_threads(1)
        wav = torch.tensor(x, dtype=torch.float32)[None]
        kaldi = torchaudio.compliance.kaldi

        def run():
            with torch.no_grad():
                return kaldi.mfcc(wav, dither=0.0, energy_floor=0.0, use_energy=True)

        cases["kaldi"] = timed(run, args.reps)
        info.update(torch=torch.__version__, torchaudio=torchaudio.__version__, threads=torch.get_num_threads())
    except ImportError as e:
        print(f"torchaudio not available ({e}): no kaldi peer", file=sys.stderr)
    for c in cases.values():
        c["audio_s"] = audio_s
        c["rtf"] = audio_s / c["median_s"]
    env = {k: os.environ.get(k, "") for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS",
                                              "OMP_NUM_THREADS")}
    out = {"cases": cases, "env": env, "python": sys.version.split()[0], "reps": args.reps, **info}
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1)
    for name, c in cases.items():
        print(f"{name}: median {c['median_s'] * 1e3:.1f} ms for {audio_s:.0f} s of audio ({c['rtf']:.0f}x real time)",
              file=sys.stderr)


if __name__ == "__main__":
    main()
