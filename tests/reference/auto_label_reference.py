#!/usr/bin/python3
"""numpy reimplementation of FreeMo's switch pseudo-label `auto_label` (official code
TheTempAccount/Co-Speech-Motion-Generation b721f97, src/data_utils/checker.py `auto_label` with the thresholds of
src/data_utils/consts.py `checker_stats`), vectorised over many windows. It cross-checks the C++
`freemo::motion::auto_label_detail` (include/freemo/motion/auto_label.hpp).

A window is (50, 108): M_{i-1} then M_i, localised units (neck-centred, neck-nose scaled, not z-scored), 54 points
interleaved x, y; his = frames 15-24, fut = frames 40-49; left hand = points 12-32, right hand = 33-53.

Output rows (float64, one per window), the RESULT_COLUMNS below:
  distance, angle, offset_y, offset_x, position Lx Ly Rx Ry, velocity Lx Ly Rx Ry (after outlier zeroing),
  positives, negatives (default thresholds), label_default (3, 2), label_daniel_susskind (2, 2),
  label_Keller_Rinaudo (3, -1).

Usage (Debian's numpy is visible to /usr/bin/python3):
  /usr/bin/python3 tests/reference/auto_label_reference.py fixtures [OUT_DIR]
      writes the project-made synthetic windows' parameters and results to OUT_DIR (default tests/golden/auto_label):
      params.npy (K, 16) and result.npy (K, 17). The windows themselves are not stored: window_from_params builds
      them from the parameters with + - * / only, and tests/test_auto_label.cpp builds the same windows the same way.
  /usr/bin/python3 tests/reference/auto_label_reference.py pairs WINDOWS.npy OUT.npy
      WINDOWS.npy is (W, 25, 108) (e.g. a TED *_initial.npy file); writes (W*W, 17): row i*W + j is the window
      (WINDOWS[i] as M_{i-1}, WINDOWS[j] as M_i).
Running it again gives byte-identical files.
"""
import os
import sys

import numpy as np

RESULT_COLUMNS = ["distance", "angle", "offset_y", "offset_x", "pos_lx", "pos_ly", "pos_rx", "pos_ry",
                  "vel_lx", "vel_ly", "vel_rx", "vel_ry", "positives", "negatives",
                  "label_default", "label_daniel_susskind", "label_Keller_Rinaudo"]
THRESHOLDS = {"default": (3, 2), "daniel_susskind": (2, 2), "Keller_Rinaudo": (3, -1)}


def cues(windows):
    """windows: (K, 50, 108) -> dict of per-window cue values and votes (the five cues of checker.py)."""
    w = np.asarray(windows, dtype=np.float64)
    k = w.shape[0]
    p = w.reshape(k, 50, 54, 2)
    left, right = p[:, :, 12:33, :], p[:, :, 33:54, :]
    his, fut = slice(15, 25), slice(40, 50)
    out = {}
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        # 1. finger distance: |L_k - R_k|, means over (frames, k) of his and fut.
        d = np.sqrt(np.sum((left - right) ** 2, axis=-1))                    # (K, 50, 21)
        out["distance"] = np.abs(d[:, fut].reshape(k, -1).mean(1) - d[:, his].reshape(k, -1).mean(1))
        # 2. finger angle: arctan(|dy| / (|dx| + 1e-9)) of R - L, NaN -> 1, mean over k, then over frames.
        diff = np.abs(right - left)
        a = np.arctan(diff[..., 1] / (diff[..., 0] + 1e-9))
        a[np.isnan(a)] = 1.0
        a = a.mean(axis=2)                                                     # (K, 50)
        out["angle"] = np.abs(a[:, fut].mean(1) - a[:, his].mean(1))
        # 3. finger offset: per frame mean over k of |R - L|_y and |R - L|_x.
        oy, ox = diff[..., 1].mean(axis=2), diff[..., 0].mean(axis=2)
        out["offset_y"] = np.abs(oy[:, his].mean(1) - oy[:, fut].mean(1))
        out["offset_x"] = np.abs(ox[:, his].mean(1) - ox[:, fut].mean(1))
        # 4. finger position: centroids of each hand per frame, means over his / fut.
        lc, rc = left.mean(axis=2), right.mean(axis=2)                         # (K, 50, 2)
        out["pos_lx"] = np.abs(lc[:, fut, 0].mean(1) - lc[:, his, 0].mean(1))
        out["pos_ly"] = np.abs(lc[:, fut, 1].mean(1) - lc[:, his, 1].mean(1))
        out["pos_rx"] = np.abs(rc[:, fut, 0].mean(1) - rc[:, his, 0].mean(1))
        out["pos_ry"] = np.abs(rc[:, fut, 1].mean(1) - rc[:, his, 1].mean(1))
        # 5. finger velocity: |x_{t+1} - x_t| of the 42 hand points for t = 25..34; means; > 1 -> 0.
        hands = p[:, :, 12:, :]
        v = np.abs(hands[:, 26:36] - hands[:, 25:35])                          # (K, 10, 42, 2)
        for name, sl, axis in (("vel_lx", slice(0, 21), 0), ("vel_ly", slice(0, 21), 1),
                               ("vel_rx", slice(21, 42), 0), ("vel_ry", slice(21, 42), 1)):
            m = v[:, :, sl, axis].reshape(k, -1).mean(1)
            m[m > 1] = 0.0
            out[name] = m
        pos = np.zeros(k, dtype=np.int64)
        neg = np.zeros(k, dtype=np.int64)
        p1 = out["distance"] > 0.9
        pos += p1
        neg += ~p1
        pos += out["angle"] > 0.3
        neg += out["angle"] < 0.2
        pos += (out["offset_y"] > 1.5) | (out["offset_x"] > 1.5)
        neg += (out["offset_y"] < 1.0) & (out["offset_x"] < 1.0)
        pp = [out[n] for n in ("pos_lx", "pos_ly", "pos_rx", "pos_ry")]
        pos += (pp[0] > 1.5) | (pp[1] > 1.5) | (pp[2] > 1.5) | (pp[3] > 1.5)
        neg += (pp[0] < 1.0) & (pp[1] < 1.0) & (pp[2] < 1.0) & (pp[3] < 1.0)
        vv = [out[n] for n in ("vel_lx", "vel_ly", "vel_rx", "vel_ry")]
        soft = (vv[0] > 0.08) | (vv[1] > 0.08) | (vv[2] > 0.08) | (vv[3] > 0.08)
        pos += soft
        neg += ~soft
    out["positives"], out["negatives"] = pos, neg
    for name, (pt, nt) in THRESHOLDS.items():
        out["label_" + name] = np.where(pos > pt, 1, np.where(neg > nt, 0, -1))
    return out


def result_table(windows):
    c = cues(windows)
    return np.stack([np.asarray(c[n], dtype=np.float64) for n in RESULT_COLUMNS], axis=1)


# ---- project-made synthetic windows ------------------------------------------------------------------------------
# Parameters (16 per window):
#   0-1 left-hand centre in "his" (x, y)   2-3 left-hand centre in "fut"   4-5 right his   6-7 right fut
#   8-9 ramp start / end frame (the centres move linearly from frame s0 to s1; before: his, after: fut)
#   10 jitter amplitude, 11-12 jitter frames [j0, j1): left-hand x += +A on even (t - j0), -A on odd
#   13 spread: the right hand's finger offsets are scaled by 1 + spread * ramp(t)
#   14 wobble amplitude: a triangle wave on every hand point, different phase per point and hand
#   15 inf frame: if >= 0, right-hand point 0 is (+inf, +inf) in that frame
BODY = [(0.1, -1.0), (0.0, 0.0), (-1.5, 0.6), (-1.7, 2.0), (-1.2, 2.5), (1.5, 0.6), (1.7, 2.0), (1.3, 2.5),
        (-0.2, -1.3), (0.2, -1.3), (-0.5, -1.2), (0.5, -1.2)]


def finger_offset(k):
    return (((k * 37) % 11) - 5) * 0.02, (((k * 53) % 13) - 6) * 0.015


def triangle(n):
    return ((n % 10) - 4.5) / 4.5


def window_from_params(q):
    w = np.zeros((50, 54, 2))
    s0, s1 = q[8], q[9]
    for t in range(50):
        frac = 0.0 if t <= s0 else (1.0 if t >= s1 else (t - s0) / (s1 - s0))
        for j, (x, y) in enumerate(BODY):
            w[t, j] = (x, y)
        lx = q[0] + (q[2] - q[0]) * frac
        ly = q[1] + (q[3] - q[1]) * frac
        rx = q[4] + (q[6] - q[4]) * frac
        ry = q[5] + (q[7] - q[5]) * frac
        jit = 0.0
        if q[11] <= t < q[12]:
            jit = q[10] if (t - int(q[11])) % 2 == 0 else -q[10]
        grow = 1.0 + q[13] * frac
        for k in range(21):
            ox, oy = finger_offset(k)
            w[t, 12 + k, 0] = lx + ox + jit + q[14] * triangle(t * 7 + k * 3)
            w[t, 12 + k, 1] = ly + oy + q[14] * triangle(t * 3 + k * 7 + 1)
            w[t, 33 + k, 0] = rx + ox * grow + q[14] * triangle(t * 9 + k * 5 + 2)
            w[t, 33 + k, 1] = ry + oy * grow + q[14] * triangle(t * 11 + k + 3)
        if q[15] >= 0 and int(q[15]) == t:
            w[t, 33] = (np.inf, np.inf)
    return w.reshape(50, 108)


def P(lh, lf, rh, rf, s0=25, s1=40, jitter=(0.0, 0, 0), spread=0.0, wobble=0.0, inf_frame=-1):
    return [lh[0], lh[1], lf[0], lf[1], rh[0], rh[1], rf[0], rf[1], s0, s1, jitter[0], jitter[1], jitter[2],
            spread, wobble, inf_frame]


L0, R0 = (1.0, 2.0), (-1.0, 2.0)
FIXTURES = [
    P(L0, L0, R0, R0),                                                    # 0 still: all five cues negative -> 0
    P(L0, (1.6, 2.0), R0, (-1.6, 2.0)),                                   # 1 distance only -> 0
    P((0.5, 2.0), (0.3, 1.6), (-0.5, 2.0), (-0.3, 2.4)),                  # 2 angle only (R-L turns 53 deg) -> 0
    P(L0, L0, R0, R0, jitter=(0.1, 25, 36)),                              # 3 velocity only -> 0
    P(L0, L0, R0, R0, jitter=(0.6, 25, 36)),                              # 4 velocity outlier zeroed -> 0
    P(L0, (3.5, 0.4), R0, R0, s0=25, s1=35),                              # 5 all five -> 1
    P(L0, (1.8, 2.0), R0, (-1.8, 2.0)),                                   # 6 distance + offset: (2, 3) -> 0
    P(L0, (2.6, 2.0), R0, R0, s0=35, s1=40),                              # 7 three positives, two negatives -> -1
    P(L0, (2.6, 2.0), R0, R0),                                            # 8 four positives -> 1
    P(L0, L0, R0, R0, inf_frame=20),                                      # 9 inf point: angle NaN -> 1
    P(L0, (1.2, 1.5), R0, (-1.3, 2.2), spread=2.0),                       # 10 fingers spread (generic)
    P(L0, (2.1, 0.9), R0, (-0.5, 2.5), wobble=0.3),                       # 11 wobble + move (generic)
    P(L0, L0, R0, R0, wobble=0.05, jitter=(0.05, 20, 45)),                # 12 small wobble and jitter (generic)
    P(L0, (1.0, 0.2), R0, R0, s0=35, s1=40),                              # 13 y offset + position + angle -> -1
    P((0.2, 1.0), (0.9, 2.6), (-0.4, 1.8), (0.5, 0.9), s0=20, s1=45, spread=-0.5, wobble=0.2),  # 14 generic
]


def main(argv):
    if len(argv) >= 2 and argv[1] == "fixtures":
        out = argv[2] if len(argv) > 2 else os.path.join(os.path.dirname(__file__), "..", "golden", "auto_label")
        os.makedirs(out, exist_ok=True)
        params = np.array(FIXTURES, dtype=np.float64)
        windows = np.stack([window_from_params(q) for q in params])
        np.save(os.path.join(out, "params.npy"), params)
        np.save(os.path.join(out, "result.npy"), result_table(windows))
        return 0
    if len(argv) == 4 and argv[1] == "pairs":
        w = np.load(argv[2]).astype(np.float64)
        if w.ndim != 3 or w.shape[1:] != (25, 108):
            print(f"{argv[2]}: shape {w.shape}, expected (W, 25, 108)", file=sys.stderr)
            return 2
        n = w.shape[0]
        rows = []
        for i in range(n):  # row i*n + j = (w_i, w_j)
            pairs = np.concatenate([np.repeat(w[i:i + 1], n, axis=0), w], axis=1)
            rows.append(result_table(pairs))
        np.save(argv[3], np.concatenate(rows, axis=0))
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
