#!/usr/bin/env python3
"""Per-passage table of a long run in a periodic channel (docs/STABILITY.md, "Long run").

    tools/passages.py RUN_DIR [RUN_DIR ...] [--length 45e-6] [--before 10e-6]

A passage is the samples of the run's timeseries.csv whose unwrapped centroid
x lies in [k L, (k + 1) L) (L: the channel's period; the centroid is unwrapped
here if the file wraps it). Per passage it prints the time at entry, the peak
DI and when, the largest |area / s_e - 1| and |perimeter / P0 - 1| (s_e and
P0: the area and perimeter at t = 0, the rest shape's), the smallest
membrane-wall gap, the DI and the centroid's y a distance --before into the
period (before the stenosis), and the largest |centroid y| in the passage:
the cell's lateral position, which the symmetric channel leaves at 0 only if
nothing breaks the symmetry. Then, for each outline in shapes.csv, the
mirror asymmetry: the RMS and largest distance from each node, reflected in
the horizontal line through the centroid, to the outline (0 for a shape
symmetric about its own axis; a few nm for the rest shape, whose 88 nodes are
not placed in mirror pairs).
"""
import argparse
import csv
import math
import sys

from rbc_plotlib import read_csv


def unwrap(xs, length):
    out, shift = [], 0.0
    for i, x in enumerate(xs):
        if i > 0:
            step = x + shift - out[-1]
            if step < -0.5 * length:
                shift += length
            elif step > 0.5 * length:
                shift -= length
        out.append(x + shift)
    return out


def passages(ts, length, before):
    x = unwrap(ts["centroid_x_m"], length)
    area0, perim0 = ts["area_m2"][0], ts["perimeter_m"][0]
    rows = []
    k_last = int(math.floor(x[-1] / length))
    for k in range(0, k_last + 1):
        idx = [i for i, xi in enumerate(x) if k * length <= xi < (k + 1) * length]
        if not idx:
            continue
        peak = max(idx, key=lambda i: ts["di"][i])
        target = k * length + before  # the sample nearest to x = k L + before
        near = min(idx, key=lambda i: abs(x[i] - target))
        rows.append({
            "passage": k + 1,
            "partial": x[idx[-1]] < (k + 1) * length - 0.05 * length and k == k_last,
            "t_entry_ms": ts["t_s"][idx[0]] * 1e3,
            "peak_di": ts["di"][peak],
            "t_peak_ms": ts["t_s"][peak] * 1e3,
            "area_pct": 100 * max(abs(ts["area_m2"][i] / area0 - 1) for i in idx),
            "perimeter_pct": 100 * max(abs(ts["perimeter_m"][i] / perim0 - 1) for i in idx),
            "gap_um": 1e6 * min(ts["gap_m"][i] for i in idx),
            "di_before": ts["di"][near],
            "y_before_um": 1e6 * ts["centroid_y_m"][near],
            "max_abs_y_um": 1e6 * max(abs(ts["centroid_y_m"][i]) for i in idx),
        })
    return rows


def outlines(path):
    shapes = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            shapes.setdefault(float(r["t_s"]), []).append((float(r["x_m"]), float(r["y_m"])))
    return shapes


def segment_distance(p, a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / ll))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def mirror_asymmetry(pts):
    """(centroid y, RMS and largest distance of the mirrored nodes to the outline), m."""
    n = len(pts)
    area = cy = 0.0
    for i in range(n):
        (x0, y0), (x1, y1) = pts[i], pts[(i + 1) % n]
        c = x0 * y1 - x1 * y0
        area += 0.5 * c
        cy += (y0 + y1) * c
    cy /= 6 * area
    d = [min(segment_distance((x, 2 * cy - y), pts[i], pts[(i + 1) % n]) for i in range(n)) for x, y in pts]
    return cy, math.sqrt(sum(v * v for v in d) / n), max(d)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--length", type=float, default=45e-6, help="the channel's period L, m")
    ap.add_argument("--before", type=float, default=10e-6, help="where in the period DI and y are read, m")
    a = ap.parse_args()
    for run in a.runs:
        try:
            ts = read_csv(f"{run}/timeseries.csv")
        except (OSError, KeyError, ValueError) as e:
            sys.exit(f"passages.py: {run}/timeseries.csv: {e}")
        if not ts:
            sys.exit(f"passages.py: {run}/timeseries.csv: no samples")
        print(f"\n{run}\n")
        print("| passage | t at entry (ms) | peak DI | t_peak (ms) | area / s_e - 1 (max abs) | "
              "perimeter / P0 - 1 (max abs) | smallest gap (um) | DI at x = kL + %g um | y there (um) | "
              "max abs y (um) |" % (a.before * 1e6))
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in passages(ts, a.length, a.before):
            label = f"{r['passage']}" + (" (partial)" if r["partial"] else "")
            print(f"| {label} | {r['t_entry_ms']:.3f} | {r['peak_di']:.4f} | {r['t_peak_ms']:.3f} | "
                  f"{r['area_pct']:.4f} % | {r['perimeter_pct']:.4f} % | {r['gap_um']:.3f} | {r['di_before']:.3f} | "
                  f"{r['y_before_um']:+.3f} | {r['max_abs_y_um']:.3f} |")
        try:
            shapes = outlines(f"{run}/shapes.csv")
        except OSError:
            continue
        print("\n| t (ms) | centroid y (nm) | mirror asymmetry RMS (nm) | largest (nm) |\n|---|---|---|---|")
        for t in sorted(shapes):
            cy, rms, largest = mirror_asymmetry(shapes[t])
            print(f"| {t * 1e3:.3f} | {cy * 1e9:+.2f} | {rms * 1e9:.2f} | {largest * 1e9:.2f} |")


if __name__ == "__main__":
    main()
