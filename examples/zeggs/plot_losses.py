#!/usr/bin/python3
"""Draws the loss curves of a `freemo train --log losses.csv` run as an SVG written by hand (no plotting library):
train total (every step, light, and its 10-step moving average) and val total, val trans_total (c = 1 objective)
and val zero_total (c = 0 objective) against the step, on a log y axis. Prints a Markdown table of the validation
losses (and the train moving average) at each validation step.
Usage: /usr/bin/python3 examples/zeggs/plot_losses.py losses.csv out.svg"""
import csv
import math
import sys


def main(path, svg):
    train, val = [], []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row = {k: (float(v) if k != "kind" else v) for k, v in r.items()}
            (train if r["kind"] == "train" else val).append(row)
    if not train:
        sys.exit(f"plot_losses.py: {path} has no train rows")
    steps = [r["step"] for r in train]
    tot = [r["total"] for r in train]
    avg = [sum(tot[max(0, i - 9):i + 1]) / len(tot[max(0, i - 9):i + 1]) for i in range(len(tot))]
    series = [("train total", [(s, v) for s, v in zip(steps, tot)], "#9ecae1", 1),
              ("train total (10-step mean)", list(zip(steps, avg)), "#1f77b4", 2),
              ("val total", [(r["step"], r["total"]) for r in val], "#d62728", 2.5),
              ("val trans (c=1)", [(r["step"], r["trans_total"]) for r in val], "#2ca02c", 1.5),
              ("val zero (c=0)", [(r["step"], r["zero_total"]) for r in val], "#ff7f0e", 1.5)]
    vals = [v for _, pts, _, _ in series for _, v in pts if v > 0]
    lo, hi = math.floor(math.log10(min(vals))), math.ceil(math.log10(max(vals)))
    if hi == lo:
        hi += 1
    W, H, L, R, T, B = 760, 420, 70, 200, 30, 50
    x0, x1 = 0, max(steps)
    px = lambda s: L + (s - x0) / (x1 - x0 or 1) * (W - L - R)
    py = lambda v: T + (hi - math.log10(max(v, 10 ** lo))) / (hi - lo) * (H - T - B)
    o = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
         f'<rect width="{W}" height="{H}" fill="white"/>',
         f'<text x="{L}" y="18" font-size="14">FreeMo small on ZEGGS 067_Speech_2 (train 0-40 s, val 40-50 s), batch 16+16</text>']
    for e in range(lo, hi + 1):
        for m in (1, 2, 5) if e < hi else (1,):
            v = m * 10 ** e
            y = py(v)
            o.append(f'<line x1="{L}" y1="{y:.1f}" x2="{W - R}" y2="{y:.1f}" stroke="#ddd"/>')
            o.append(f'<text x="{L - 6}" y="{y + 4:.1f}" text-anchor="end">{v:g}</text>')
    nt = 6
    for i in range(nt + 1):
        s = x0 + (x1 - x0) * i / nt
        o.append(f'<line x1="{px(s):.1f}" y1="{H - B}" x2="{px(s):.1f}" y2="{H - B + 5}" stroke="black"/>')
        o.append(f'<text x="{px(s):.1f}" y="{H - B + 18}" text-anchor="middle">{s:.0f}</text>')
    o.append(f'<rect x="{L}" y="{T}" width="{W - L - R}" height="{H - T - B}" fill="none" stroke="black"/>')
    o.append(f'<text x="{(L + W - R) / 2}" y="{H - 12}" text-anchor="middle">step</text>')
    o.append(f'<text x="16" y="{(T + H - B) / 2}" transform="rotate(-90 16 {(T + H - B) / 2})" '
             'text-anchor="middle">loss (log scale)</text>')
    for k, (name, pts, colour, width) in enumerate(series):
        if not pts:
            continue
        d = " ".join(f"{px(s):.1f},{py(v):.1f}" for s, v in pts)
        o.append(f'<polyline points="{d}" fill="none" stroke="{colour}" stroke-width="{width}"/>')
        if len(pts) < 60:
            o += [f'<circle cx="{px(s):.1f}" cy="{py(v):.1f}" r="2.5" fill="{colour}"/>' for s, v in pts]
        y = T + 12 + 18 * k
        o.append(f'<line x1="{W - R + 12}" y1="{y}" x2="{W - R + 36}" y2="{y}" stroke="{colour}" stroke-width="{width}"/>')
        o.append(f'<text x="{W - R + 42}" y="{y + 4}">{name}</text>')
    o.append("</svg>")
    with open(svg, "w") as f:
        f.write("\n".join(o) + "\n")
    print("| step | train total (10-step mean) | val total | val trans (c=1) | val zero (c=0) |")
    print("|---:|---:|---:|---:|---:|")
    by_step = dict(zip(steps, avg))
    for r in val:
        s = int(r["step"])
        t = by_step.get(r["step"], float("nan"))
        print(f"| {s} | {t:.4g} | {r['total']:.4g} | {r['trans_total']:.4g} | {r['zero_total']:.4g} |")
    print(f"plot_losses.py: wrote {svg}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
