#!/usr/bin/env python3
"""An independent PyTorch version of the kit's quality protocol (freemo-quality-v2, docs/evaluation.md), to check
the scores `freemo eval` reports on real data.

Reads the folder `freemo eval --save-samples DIR` writes (real_train_windows.npy and <row>.clip<i>.npy) and prints,
for each row asked for, the mean P(real) on held-out windows over `--repeats` classifiers, each trained on the real
training windows against `count` windows drawn from the row (count: the ground truth's windows every 25 frames),
with its standard error. Same protocol as include/freemo/eval/quality.hpp (half of each side for training,
per-dimension standardisation by the real training half, Linear(2700, 32) - LeakyReLU(0.01) - Linear(32, 1),
BCE with logits, Adam lr 1e-3, 300 steps of 16 + 16 windows drawn with replacement), with torch's initialisation
and numpy's random draws instead of the kit's: the scores agree in expectation, not draw for draw.

Usage (Debian's PyTorch: /usr/bin/python3):
  /usr/bin/python3 tests/reference/quality_reference.py DIR [--rows freemo ground_truth ...] [--repeats 64]
"""
import argparse
import os
import sys

import numpy as np
import torch


def windows(motion, stride=25, length=25):
    m = motion if motion.ndim == 3 else motion[None]
    return np.concatenate([np.stack([x[s:s + length] for s in range(0, x.shape[0] - length + 1, stride)]) for x in m])


def v1_score(real, gen, seed, steps=300, batch=16, hidden=32, lr=1e-3):
    """The v1 protocol on `gen`: the mean P(real) of the held-out half of `gen`."""
    rs = np.random.default_rng(seed)
    pr, pg = rs.permutation(len(real)), rs.permutation(len(gen))
    nr, ng = len(real) // 2, len(gen) // 2
    rows = real[pr[:nr]].reshape(-1, real.shape[2])
    mu, sd = rows.mean(0), rows.std(0)
    sd[~(sd > 1e-8 * sd.max())] = 1.0  # constant dimensions (the neck at the origin) stay as they are
    feats = lambda w: torch.tensor(((w - mu) / sd).reshape(len(w), -1), dtype=torch.float32)
    train_real, train_gen, held_gen = feats(real[pr[:nr]]), feats(gen[pg[:ng]]), feats(gen[pg[ng:]])
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(train_real.shape[1], hidden), torch.nn.LeakyReLU(0.01),
                              torch.nn.Linear(hidden, 1))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    target = torch.cat([torch.ones(batch), torch.zeros(batch)])
    for _ in range(steps):
        x = torch.cat([train_real[rs.integers(0, len(train_real), batch)],
                       train_gen[rs.integers(0, len(train_gen), batch)]])
        loss = torch.nn.functional.binary_cross_entropy_with_logits(net(x)[:, 0], target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return torch.sigmoid(net(held_gen)[:, 0]).mean().item()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--rows", nargs="+", default=["freemo", "regression", "ground_truth"])
    ap.add_argument("--repeats", type=int, default=64)
    ap.add_argument("--clip", type=int, default=0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(1)
    path = lambda name: os.path.join(args.dir, name)
    if not os.path.exists(path("real_train_windows.npy")):
        sys.exit(f"quality_reference.py: no real_train_windows.npy in {args.dir} (run freemo eval --save-samples)")
    real = np.load(path("real_train_windows.npy")).astype(np.float32)
    count = len(windows(np.load(path(f"ground_truth.clip{args.clip}.npy")).astype(np.float32)))
    print(f"{len(real)} real training windows; each row scored on {count} windows, {args.repeats} repeats")
    for row in args.rows:
        f = path(f"{row}.clip{args.clip}.npy")
        if not os.path.exists(f):
            print(f"{row}: no {f}")
            continue
        w = windows(np.load(f).astype(np.float32))
        scores = []
        for r in range(args.repeats):
            pick = np.random.default_rng(args.seed + 7919 + r).choice(len(w), size=count, replace=False)
            scores.append(v1_score(real, w[pick], args.seed + r))
        se = np.std(scores, ddof=1) / np.sqrt(len(scores)) if len(scores) > 1 else 0.0
        print(f"{row}: quality {np.mean(scores):.4f} +- {se:.3f} (range {min(scores):.3g} - {max(scores):.3g})")


if __name__ == "__main__":
    main()
