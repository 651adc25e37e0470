#!/usr/bin/python3
"""numpy versions of the kit's evaluation metrics (include/freemo/eval/*.hpp) and the goldens they produce.

Each function restates a metric from its definition (docs/evaluation.md), independently of the C++ code, in plain
numpy (no scipy): LVD as the official src/evaluation/metrics.py computes it, FreeMo's pairwise diversity, BEAT's
L1div, Speech2Gesture's PCK, BeatAlign, the Fréchet distance with the matrix square root taken by scipy's route
(sqrtm of the non-symmetric product S1 S2 computed here from an eigen-decomposition of that product, not the
symmetric one the C++ code uses), and the Last-step / Mean Velocity baselines.

Run:  /usr/bin/python3 tests/reference/metrics_reference.py      (writes tests/golden/metrics/<case>/*.npy, float64)
"""
import os
import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "golden", "metrics")


def lvd(pred, gt, begin=25, end_trim=10, signed=False):
    if pred.ndim == 2:
        pred = pred[None]
    L = min(pred.shape[1], gt.shape[0])
    p = pred[:, begin:L - end_trim]
    g = gt[None, begin:L - end_trim]
    vp = p[:, 1:] - p[:, :-1]
    vg = g[:, 1:] - g[:, :-1]
    if not signed:
        vp, vg = np.abs(vp), np.abs(vg)
    return float(np.mean(np.abs(vp - vg)))  # broadcast over samples: mean over samples x frames x dims


def diversity(x):
    n = x.shape[0]
    d = [np.mean(np.abs(x[i] - x[j])) for i in range(n) for j in range(i + 1, n)]
    return float(np.mean(d))


def l1div(x):
    if x.ndim == 2:
        x = x[None]
    total, count = 0.0, 0
    for s in x:  # BEAT's L1div.run per clip, avg = sum / frames
        total += np.sum(np.abs(s - s.mean(axis=0)))
        count += s.shape[0]
    return total / count


def pck(pred, gt, alpha=0.2):
    if pred.ndim == 2:
        pred = pred[None]
    g = gt.reshape(gt.shape[0], -1, 2)
    w = g[:, :, 0].max(1) - g[:, :, 0].min(1)
    h = g[:, :, 1].max(1) - g[:, :, 1].min(1)
    r = alpha * np.maximum(w, h)
    p = pred.reshape(pred.shape[0], pred.shape[1], -1, 2)
    dist = np.linalg.norm(p - g[None], axis=3)
    return float(np.mean(dist <= r[None, :, None]))


def l1(pred, gt):
    if pred.ndim == 2:
        pred = pred[None]
    return float(np.mean(np.abs(pred - gt[None])))


def motion_speed(x):
    p = x.reshape(x.shape[0], -1, 2)
    v = np.linalg.norm(p[2:] - p[:-2], axis=2) / 2  # central difference, frames 1 .. T-2
    return v.mean(axis=1)


def motion_beats(x, fps=25.0, order=3, min_speed=0.0):
    s = motion_speed(x)
    n = len(s)
    beats = []
    for i in range(n):  # argrelextrema(s, np.less, order, mode='clip')
        ok = s[i] >= min_speed
        for j in range(1, order + 1):
            ok = ok and s[i] < s[max(i - j, 0)] and s[i] < s[min(i + j, n - 1)]
        if ok:
            beats.append((i + 1) / fps)
    return np.array(beats)


def beat_align(audio, motion, sigma=0.1, span_end=np.inf, audio_to_motion=True):
    a = np.array([t for t in audio if 0 <= t <= span_end])
    frm, to = (a, motion) if audio_to_motion else (motion, a)
    if len(frm) == 0:
        return 0.0
    if len(to) == 0:
        return 0.0
    d2 = np.min((frm[:, None] - to[None, :]) ** 2, axis=1)
    return float(np.mean(np.exp(-d2 / (2 * sigma ** 2))))


def sqrtm_product_trace(s1, s2):
    """Tr((S1 S2)^(1/2)) from the eigen-decomposition of the non-symmetric product (its eigenvalues are real and
    non-negative for PSD S1, S2): Tr(sqrtm(M)) = sum sqrt(eig(M))."""
    ev = np.linalg.eigvals(s1 @ s2)
    return float(np.sum(np.sqrt(np.clip(ev.real, 0, None))))


def frechet(mu1, s1, mu2, s2):
    return float(np.sum((mu1 - mu2) ** 2) + np.trace(s1) + np.trace(s2) - 2 * sqrtm_product_trace(s1, s2))


def frechet_sqrtm_eigh(mu1, s1, mu2, s2):
    """The same through an explicit matrix square root: sqrtm(S1 S2) = V diag(sqrt(l)) V^-1 (eig of the product)."""
    l, v = np.linalg.eig(s1 @ s2)
    root = (v @ np.diag(np.sqrt(l.astype(complex))) @ np.linalg.inv(v)).real
    return float(np.sum((mu1 - mu2) ** 2) + np.trace(s1 + s2 - 2 * root))


def last_step_velocity(gt, seed=25):
    v = gt[seed - 1] - gt[seed - 2]
    x = gt.copy()
    for t in range(seed, gt.shape[0]):
        x[t] = gt[seed - 1] + (t - seed + 1) * v
    return x


def mean_velocity(gt, seed=25, absolute=False):
    d = np.diff(gt, axis=0)
    v = (np.abs(d) if absolute else d).mean(axis=0)
    x = gt.copy()
    for t in range(seed, gt.shape[0]):
        x[t] = gt[seed - 1] + (t - seed + 1) * v
    return x


def motion_energy(x):
    """Mean |x_{t+1} - x_t| and mean |x_{t+2} - 2 x_{t+1} + x_t| over samples, frames and dims."""
    x = x if x.ndim == 3 else x[None]
    return np.abs(np.diff(x, 1, axis=1)).mean(), np.abs(np.diff(x, 2, axis=1)).mean()


def save(case, **arrays):
    d = os.path.join(OUT, case)
    os.makedirs(d, exist_ok=True)
    for k, v in arrays.items():
        np.save(os.path.join(d, k + ".npy"), np.ascontiguousarray(np.atleast_1d(np.asarray(v, dtype=np.float64))))


def main():
    rng = np.random.default_rng(20220306)
    # LVD: 4 samples of 50 frames x 6 dims against a 50-frame GT; a 48-frame prediction (L = min rule)
    gt = np.cumsum(rng.normal(size=(50, 6)), axis=0)
    pred = np.cumsum(rng.normal(size=(4, 50, 6)), axis=1)
    short = pred[:, :48].copy()
    save("lvd", pred=pred, gt=gt, short=short, lvd=lvd(pred, gt), lvd_signed=lvd(pred, gt, signed=True),
         lvd_short=lvd(short, gt), lvd_trim_5_3=lvd(pred, gt, begin=5, end_trim=3))
    # diversity / L1div
    x = rng.normal(size=(5, 7, 6))
    y = rng.normal(size=(3, 9, 4))
    save("diversity", samples=x, diversity=diversity(x), motion=y, l1div=l1div(y))
    # PCK / L1: predictions near the GT so that some points fall inside the radius
    g = rng.normal(size=(6, 8))
    p = g[None] + rng.normal(scale=0.5, size=(2, 6, 8))
    save("pck", pred=p, gt=g, pck=pck(p, g), pck_alpha_0_1=pck(p, g, alpha=0.1), l1=l1(p, g))
    # BeatAlign: a motion of 60 frames x 3 points with speed dips, fixed audio beats (seconds)
    t = np.arange(60) / 25.0
    m = np.stack([np.sin(2 * np.pi * 1.3 * t) + 0.1 * rng.normal(size=60) for _ in range(6)], axis=1)
    audio = np.array([0.1, 0.45, 0.9, 1.33, 1.7, 2.2, 3.5])
    mb = motion_beats(m)
    span = 59 / 25.0
    save("beat_align", motion=m, audio=audio, speed=motion_speed(m), motion_beats=mb,
         ba=beat_align(audio, mb, span_end=span), ba_sigma_0_3=beat_align(audio, mb, sigma=0.3, span_end=span),
         ba_motion_to_audio=beat_align(audio, mb, span_end=span, audio_to_motion=False),
         motion_beats_order_1=motion_beats(m, order=1))
    # Fréchet distance of fixed Gaussians (F = 5) and of two feature sets (N = 40, 30; F = 4)
    a = rng.normal(size=(5, 5)); b = rng.normal(size=(5, 5))
    s1 = a @ a.T + 0.1 * np.eye(5); s2 = b @ b.T + 0.1 * np.eye(5)
    mu1 = rng.normal(size=5); mu2 = rng.normal(size=5)
    f1 = rng.normal(size=(40, 4)); f2 = rng.normal(loc=0.5, scale=1.5, size=(30, 4))
    fd_sets = frechet(f1.mean(0), np.cov(f1, rowvar=False), f2.mean(0), np.cov(f2, rowvar=False))
    assert abs(frechet(mu1, s1, mu2, s2) - frechet_sqrtm_eigh(mu1, s1, mu2, s2)) < 1e-9
    save("frechet", mu1=mu1, s1=s1, mu2=mu2, s2=s2, fd=frechet(mu1, s1, mu2, s2), f1=f1, f2=f2, fd_sets=fd_sets,
         cov_f1=np.cov(f1, rowvar=False))
    # Baselines
    gt = np.cumsum(rng.normal(size=(40, 4)), axis=0)
    save("baselines", gt=gt, last_step=last_step_velocity(gt), mean_velocity=mean_velocity(gt),
         mean_abs_velocity=mean_velocity(gt, absolute=True), last_step_seed5=last_step_velocity(gt, 5))
    cli_fixtures(rng)
    # Motion energy: 3 samples x 30 frames x 5 dims (drawn after the CLI fixtures, so those stay as they were)
    m = np.cumsum(rng.normal(size=(3, 30, 5)), axis=1)
    v, a = motion_energy(m)
    save("motion_energy", motion=m, velocity=v, acceleration=a)
    print("wrote", os.path.normpath(OUT))


ARM_HAND = list(range(1, 8)) + list(range(12, 54))  # freemo54 neck, shoulders/elbows/wrists, both hands


def arm_hand(x):
    idx = np.array([[2 * p, 2 * p + 1] for p in ARM_HAND]).reshape(-1)
    return x[..., idx]


def synthetic_motion(rng, frames, base, amp=0.3):
    t = np.arange(frames)[:, None] / 25.0
    phase = rng.uniform(0, 6.283, size=108)
    freq = rng.uniform(0.5, 2.0, size=108)
    return base[None] + amp * np.sin(2 * np.pi * freq * t + phase) + 0.02 * rng.normal(size=(frames, 108))


def cli_fixtures(rng):
    """Small float32 inputs for `freemo metrics` (examples/cli/metrics.tests.cmake) and the numbers it must print."""
    base = rng.uniform(-3, 3, size=108)
    gt = synthetic_motion(rng, 50, base).astype(np.float32)
    pred = np.stack([synthetic_motion(rng, 50, base) for _ in range(2)]).astype(np.float32)
    real = synthetic_motion(rng, 150, base).astype(np.float32)
    d = os.path.join(OUT, "cli")
    os.makedirs(d, exist_ok=True)
    np.save(os.path.join(d, "gt.npy"), gt)
    np.save(os.path.join(d, "pred.npy"), pred)
    np.save(os.path.join(d, "real.npy"), real)
    np.save(os.path.join(d, "units.npy"), (gt * 1000).astype(np.float32))
    nan = gt[:2].copy()
    nan[1, 5] = np.nan
    np.save(os.path.join(d, "nan.npy"), nan)
    g, p = gt.astype(np.float64), pred.astype(np.float64)
    ga, pa = arm_hand(g), arm_hand(p)
    expected = {
        "lvd": lvd(pa, ga), "diversity": diversity(pa), "l1div": l1div(pa), "pck": pck(pa, ga), "pck_alpha_0_02": pck(pa, ga, alpha=0.02), "l1": l1(pa, ga),
        "lvd_all_points": lvd(p, g),
        "lvd_last_step_velocity": lvd(arm_hand(last_step_velocity(g)), ga),
        "lvd_mean_velocity": lvd(arm_hand(mean_velocity(g)), ga),
    }
    with open(os.path.join(d, "expected.txt"), "w") as f:
        f.write("# numbers `freemo metrics --pred pred.npy --gt gt.npy` must print (arm-and-hand points unless said)\n")
        for k, v in expected.items():
            f.write("%s %.9g\n" % (k, v))


if __name__ == "__main__":
    main()
