#!/usr/bin/python3
"""PyTorch peer of bench_model: the FreeMo paper model at its sizes, on one thread, timed per call.

Run with Debian's interpreter, the one that sees Debian's torch:  /usr/bin/python3 bench/peer_pytorch_model.py

The model is the PyTorch paper model of tests/reference/freemo_reference.py (its module classes and its training
objective, the same loss terms as the C++ kit, paper-era options), built here in float32 with the paper's sizes
(21,790,424 parameters) and torch.set_num_threads(1). Cases (names match bench_model's benchmark names), each with
its precision as the last part of the name, /fp32 or /bf16:

  Generate/<trans|zero>/B<1|64>  one generation step, eval() and torch.no_grad(): e = encoder(previous chunk
                                 (B, 108, 25)); z = randn(B, 512) (trans) or zeros (zero); (h0, c0, s) =
                                 latent_decoder(z, e); motion = decoder(h0, c0, s, 25) (+ G_r(audio (B, 13, 100)) in
                                 zero mode), as FreeMo::predict.
  Objective/<trans|zero>/B64     train(); the objective of 64 windows of one mode and loss.backward().
  TrainStep/B64+64               train(); zero_grad(set_to_none); objective(trans, 64 windows).backward();
                                 objective(zero, 64 windows).backward(); clip_grad_norm_(parameters, 5);
                                 torch.optim.Adam(lr=1e-4).step().

bf16: generation runs a copy of the model converted with .bfloat16() on bf16 inputs (PyTorch then runs its LSTMs,
linear layers and convolutions through oneDNN's bf16 kernels); torch 1.13 has no bf16 reflection padding, so the
rhythm generator's three ReflectionPad1d run in float32 between casts. The objective and the training step run the
float32 model under torch.autocast('cpu', dtype=torch.bfloat16), PyTorch's mixed precision; where the installed
PyTorch cannot (torch 1.13 stops in LayerNorm), the case records the error instead of a time.

Run it in the environment bench/peer_blas.py chooses (the runners do): OpenBLAS with its fastest correct kernels,
OPENBLAS_NUM_THREADS=1. The JSON says which BLAS library the process mapped and which kernel set it was given.

Each case: `--warmup` untimed calls, then timed calls for `--budget` wall seconds but at least `--min-reps`
(cases whose warm-up call took longer than `--slow` seconds: exactly `--slow-reps` timed calls, e.g. the training
step, ~a minute per call with Debian's reference BLAS). Prints one JSON object {"torch", "blas_info", "threads",
"cases": {name: {"median_s", "min_s", "count", "wall_median_s", "wall_min_s"}}}; times are the process CPU time
per call (time.process_time; one thread), wall_* the wall-clock time.
"""

import argparse
import contextlib
import copy
import json
import os
import re
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "reference"))
import freemo_reference as ref  # noqa: E402  (sets float64 as the default dtype; reset below)

torch.set_default_dtype(torch.float32)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from peer_blas import loaded_blas  # noqa: E402

PAPER = {"P": 108, "H": 1024, "C": 512, "S": 512, "L": 512, "F": 1024, "A": 13, "La": 100,
         "G_enc": [64, 128, 256], "G_dec": [256, 128], "T": 25}
LOSS_STEP = 1000  # the annealed loss weights' step, as bench_model


def window(b, g):
    c = PAPER
    return {"history": torch.randn(b, c["P"], c["T"], generator=g),
            "future": torch.randn(b, c["P"], c["T"], generator=g),
            "audio": 10.0 * torch.randn(b, c["A"], c["La"], generator=g),
            "noise": torch.randn(b, c["L"], generator=g),
            "confidence": torch.ones(b, c["P"], c["T"])}


def predict(model, mode, previous, audio, steps):
    """FreeMo::predict: one generation step."""
    p = model.pose
    e = p.encoder(previous)
    shape = (e.shape[0], model.c["L"])
    z = torch.randn(shape, dtype=e.dtype) if mode == "trans" else torch.zeros(shape, dtype=e.dtype)
    h0, c0, s_new = p.latent_decoder(z, e)
    motion = p.decoder(h0, c0, s_new, steps)
    if mode == "zero":
        motion = motion + model.rhythm.generator.net(audio)
    return motion


class FloatReflectionPad(torch.nn.Module):
    """ReflectionPad1d in float32 for a bf16 input (torch 1.13 has no bf16 kernel for it)."""

    def __init__(self, pad):
        super().__init__()
        self.pad = pad

    def forward(self, x):
        return torch.nn.functional.pad(x.float(), self.pad, mode="reflect").to(x.dtype)


def bf16_copy(model):
    """The model in bf16, its reflection paddings in float32."""
    m = copy.deepcopy(model).bfloat16()
    for module in list(m.modules()):
        for name, child in list(module.named_children()):
            if isinstance(child, torch.nn.ReflectionPad1d):
                setattr(module, name, FloatReflectionPad(tuple(child.padding)))
    return m


def time_calls(fn, budget_s, min_reps, warmup, slow_s, slow_reps, known_slow=False):
    slowest = slow_s + 1.0 if known_slow else 0.0
    for _ in range(warmup):
        w0 = time.perf_counter()
        fn()
        slowest = max(slowest, time.perf_counter() - w0)
    slow = slowest > slow_s
    cpu, wall = [], []
    start = time.perf_counter()
    while True:
        if slow and len(cpu) >= slow_reps:
            break
        if not slow and len(cpu) >= min_reps and time.perf_counter() - start >= budget_s:
            break
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        w1, c1 = time.perf_counter(), time.process_time()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
    return cpu, wall


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--budget", type=float, default=2.0, help="wall seconds of timed calls per case (default 2)")
    parser.add_argument("--min-reps", type=int, default=5, help="at least this many timed calls per case (default 5)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed calls before timing (default 1)")
    parser.add_argument("--slow", type=float, default=5.0,
                        help="a case whose warm-up call took longer than this many seconds is timed exactly "
                             "--slow-reps times (default 5)")
    parser.add_argument("--slow-reps", type=int, default=3, help="timed calls of a slow case (default 3)")
    parser.add_argument("--slow-warmup", type=int, default=-1,
                        help="warm-up calls of the cases named slow up front (Generate/*/B64, Objective, "
                             "TrainStep) instead of --warmup; -1 (default): --warmup for every case")
    parser.add_argument("--filter", default="", help="regular expression: run only matching cases")
    parser.add_argument("--out", default="", help="also write the JSON to this file")
    parser.add_argument("--precisions", default="fp32,bf16", help="comma-separated: fp32, bf16 (default both)")
    args = parser.parse_args()

    torch.set_num_threads(1)
    torch.manual_seed(0)
    config = torch.__config__.show()
    blas = re.search(r"BLAS_INFO=([^,\s]+)", config)
    model = ref.FreeMo(PAPER).float()
    n_params = sum(q.numel() for q in model.parameters())
    result = {"torch": torch.__version__, "blas_info": blas.group(1) if blas else "unknown",
              "blas_libraries": loaded_blas(), "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
              "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS", ""),
              "mkldnn_enabled": bool(torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled),
              "threads": torch.get_num_threads(), "parameters": n_params,
              "clock": "process CPU time per call (one thread); wall_* fields: wall-clock time",
              "reps": {"budget_s": args.budget, "min_reps": args.min_reps, "warmup": args.warmup,
                       "slow_s": args.slow, "slow_reps": args.slow_reps,
                       "slow_warmup": args.slow_warmup if args.slow_warmup >= 0 else args.warmup},
              "cases": {}}
    pattern = re.compile(args.filter) if args.filter else None
    precisions = [q for q in args.precisions.split(",") if q]
    g = torch.Generator().manual_seed(1)
    cases = []
    models = {"fp32": model}
    if "bf16" in precisions:
        models["bf16"] = bf16_copy(model)
    for b in (1, 64):
        for mode in ("trans", "zero"):
            previous = torch.randn(b, PAPER["P"], PAPER["T"], generator=g)
            audio = 10.0 * torch.randn(b, PAPER["A"], PAPER["La"], generator=g)
            for prec in precisions:
                m = models[prec]
                dtype = torch.bfloat16 if prec == "bf16" else torch.float32

                def gen(mode=mode, m=m, previous=previous.to(dtype), audio=audio.to(dtype)):
                    m.eval()
                    with torch.no_grad():
                        predict(m, mode, previous, audio, PAPER["T"])
                cases.append((f"Generate/{mode}/B{b}/{prec}", gen))
    win = {"trans": window(64, g), "zero": window(64, g)}
    params = list(model.parameters())
    adam = torch.optim.Adam(params, lr=1e-4)

    def autocast(prec):
        return torch.autocast("cpu", dtype=torch.bfloat16) if prec == "bf16" else contextlib.nullcontext()
    for prec in precisions:
        for mode in ("trans", "zero"):
            def objective(mode=mode, prec=prec):
                model.train()
                with autocast(prec):
                    _, terms = ref.objective(model, mode, win[mode], ref.PAPER_OPTIONS, LOSS_STEP)
                terms["total"].backward()
            cases.append((f"Objective/{mode}/B64/{prec}", objective))

        def train_step(prec=prec):
            model.train()
            adam.zero_grad(set_to_none=True)
            for mode in ("trans", "zero"):
                with autocast(prec):
                    _, terms = ref.objective(model, mode, win[mode], ref.PAPER_OPTIONS, LOSS_STEP)
                terms["total"].backward()
            torch.nn.utils.clip_grad_norm_(params, 5.0)
            adam.step()
        cases.append((f"TrainStep/B64+64/{prec}", train_step))

    for name, fn in cases:
        if pattern and not pattern.search(name):
            continue
        for q in params:
            q.grad = None
        known_slow = args.slow_warmup >= 0 and "/B1/" not in name
        try:
            cpu, wall = time_calls(fn, args.budget, args.min_reps, args.slow_warmup if known_slow else args.warmup,
                                   args.slow, args.slow_reps, known_slow)
        except RuntimeError as e:  # e.g. a precision the installed PyTorch cannot run
            result["cases"][name] = {"error": str(e).splitlines()[0]}
            print(f"  peer {name}: fails: {str(e).splitlines()[0]}", file=sys.stderr, flush=True)
            continue
        med = statistics.median(cpu)
        result["cases"][name] = {"median_s": med, "min_s": min(cpu), "count": len(cpu),
                                 "wall_median_s": statistics.median(wall), "wall_min_s": min(wall)}
        print(f"  peer {name}: median {med * 1e3:.1f} ms CPU ({statistics.median(wall) * 1e3:.1f} ms wall) "
              f"over {len(cpu)} calls", file=sys.stderr, flush=True)
    text = json.dumps(result, indent=2)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
