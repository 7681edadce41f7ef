#!/usr/bin/env python3
"""A cell's speed against the delta function's width, in each method (docs/BENCHMARKS.md §9).

    tools/cell_speed.py RUN [RUN ...] [--window 0.2,0.4] [--width W,W,...] [--fit]

For each run (a run directory: cells.csv, or timeseries.csv for one cell)
and each cell: the centroid's mean speed over the window (ms), Δx/Δt of the
samples nearest its ends, the plasma's mean velocity u_mean averaged over the
same samples, and their ratio. With --width (µm, one per run: the width over
which the method spreads the membrane's force, SPH's support 2h and IB's
smallest cell at the membrane) and --fit, a least-squares line
speed = U0 − c·w over the runs, with each run's residual: first-order
convergence in that width shows as a straight line, and U0 is the speed the
method tends to.
"""
import argparse
import csv
import sys
from pathlib import Path


def samples(run: Path):
    """{cell: [(t, x, u_mean)]}, each cell's samples in time order."""
    cells = run / "cells.csv"
    means = {}
    with open(run / "timeseries.csv", newline="") as f:
        for r in csv.DictReader(f):
            means[float(r["t_s"])] = float(r["u_mean_mps"])
    out = {}
    path = cells if cells.exists() else run / "timeseries.csv"
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            t = float(r["t_s"])
            out.setdefault(int(r.get("cell", 0)), []).append((t, float(r["centroid_x_m"]), means.get(t)))
    return out


def window_speed(rows, t0, t1):
    """(centroid speed, mean u_mean, ratio) over [t0, t1]: Δx/Δt between the samples nearest t0 and t1."""
    a = min(rows, key=lambda r: abs(r[0] - t0))
    b = min(rows, key=lambda r: abs(r[0] - t1))
    if b[0] <= a[0]:
        raise ValueError(f"the window {t0 * 1e3:g}-{t1 * 1e3:g} ms holds no two samples")
    speed = (b[1] - a[1]) / (b[0] - a[0])
    inside = [r[2] for r in rows if a[0] <= r[0] <= b[0] and r[2] is not None]
    u_mean = sum(inside) / len(inside) if inside else float("nan")
    return speed, u_mean, speed / u_mean if inside else float("nan")


def fit_line(w, v):
    """Least squares v = u0 - c w: (u0, c)."""
    n = len(w)
    mw, mv = sum(w) / n, sum(v) / n
    sww = sum((x - mw) ** 2 for x in w)
    if sww == 0.0:
        raise ValueError("the widths must differ to fit a line")
    slope = sum((x - mw) * (y - mv) for x, y in zip(w, v)) / sww
    return mv - slope * mw, -slope


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--window", default="0.2,0.4", help="t0,t1 in ms")
    ap.add_argument("--width", help="the runs' widths in um, comma-separated, one per run")
    ap.add_argument("--fit", action="store_true", help="fit speed = U0 - c w (needs --width)")
    a = ap.parse_args(argv)
    t0, t1 = (float(s) * 1e-3 for s in a.window.split(","))
    widths = [float(s) for s in a.width.split(",")] if a.width else None
    if widths is not None and len(widths) != len(a.runs):
        ap.error(f"--width gives {len(widths)} widths for {len(a.runs)} runs")
    if a.fit and widths is None:
        ap.error("--fit needs --width")
    print(f"{'run':<28} {'cell':>4} {'width_um':>8} {'u_cell_mps':>10} {'u_mean_mps':>10} {'ratio':>7}")
    speeds = {}
    for k, run in enumerate(a.runs):
        for cell, rows in sorted(samples(run).items()):
            s, m, r = window_speed(rows, t0, t1)
            speeds.setdefault(cell, []).append(s)
            w = f"{widths[k]:.3f}" if widths else "-"
            print(f"{str(run):<28} {cell:>4} {w:>8} {s:10.5f} {m:10.5f} {r:7.4f}")
    if a.fit:
        for cell, v in sorted(speeds.items()):
            u0, c = fit_line(widths, v)
            res = " ".join(f"{y - (u0 - c * x):+.1e}" for x, y in zip(widths, v))
            print(f"cell {cell}: speed = {u0:.5f} - {c:.5f} w (m/s, w in um); "
                  f"error at each width {' '.join(f'{100 * c * x / u0:.2f}%' for x in widths)}; residuals {res}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
