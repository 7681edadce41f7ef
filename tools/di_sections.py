#!/usr/bin/env python3
"""Where along the channel two methods' DI(x) differ (docs/BENCHMARKS.md §18).

    tools/di_sections.py SPH_RUN IB_RUN [--cuts 25,35] [--single SPH_RUN IB_RUN]

For every cell of the two runs (cells.csv; a single-cell run: timeseries.csv)
the DI(x) difference SPH - IB on the same 401 points of the common centroid
range as `rbcflow compare`'s di_of_x_rms_difference, then its mean and RMS
within each section between the cuts (x in um; by default the approach, the
throat and what follows it in study A's channel). With --single, the RMS of
a single-cell pair of runs over each cell's own x range: the baseline a cell
of a train is held to on equal terms (a cell that starts further downstream
has less of the approach in its RMS).
"""
import argparse
import csv
from pathlib import Path

import numpy as np


def series(run: Path):
    """{cell: (x, di)} of a run, centroid x increasing in time."""
    cells = run / "cells.csv"
    path = cells if cells.exists() else run / "timeseries.csv"
    out = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            c = int(r.get("cell", 0))
            out.setdefault(c, []).append((float(r["centroid_x_m"]), float(r["di"])))
    return {c: (np.array([p[0] for p in v]), np.array([p[1] for p in v])) for c, v in out.items()}


def difference(a, b, lo=None, hi=None):
    """(x, DI_a(x) - DI_b(x)) on 401 points of the common range (within [lo, hi] when given)."""
    x_lo, x_hi = max(a[0][0], b[0][0]), min(a[0][-1], b[0][-1])
    if lo is not None:
        x_lo = max(x_lo, lo)
    if hi is not None:
        x_hi = min(x_hi, hi)
    x = x_lo + (x_hi - x_lo) * np.arange(401) / 400.0
    return x, np.interp(x, a[0], a[1]) - np.interp(x, b[0], b[1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sph", type=Path)
    ap.add_argument("ib", type=Path)
    ap.add_argument("--cuts", default="25,35", help="section boundaries along x, um (default 25,35)")
    ap.add_argument("--single", nargs=2, type=Path, metavar=("SPH_RUN", "IB_RUN"),
                    help="a single-cell pair: its RMS over each cell's range")
    a = ap.parse_args()
    cuts = [float(c) * 1e-6 for c in a.cuts.split(",")]
    sa, sb = series(a.sph), series(a.ib)
    if sorted(sa) != sorted(sb):
        raise SystemExit(f"{a.sph} and {a.ib} hold different cells")
    single = None
    if a.single:
        s1, s2 = series(a.single[0]), series(a.single[1])
        single = (s1[0], s2[0])
    head = "| cell | x range (um) |" + "".join(
        f" [{lo}, {hi}) mean / RMS |" for lo, hi in zip(["start"] + a.cuts.split(","), a.cuts.split(",") + ["end"]))
    head += " RMS |" + (" single cell, same range |" if single else "")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for c in sorted(sa):
        x, d = difference(sa[c], sb[c])
        row = f"| {c} | {x[0] * 1e6:.1f}-{x[-1] * 1e6:.1f} |"
        edges = [-np.inf] + cuts + [np.inf]
        for lo, hi in zip(edges[:-1], edges[1:]):
            k = (x >= lo) & (x < hi)
            row += f" {d[k].mean():+.4f} / {np.sqrt(np.mean(d[k] ** 2)):.4f} |" if k.any() else " — |"
        row += f" {np.sqrt(np.mean(d ** 2)):.4f} |"
        if single:
            _, ds = difference(*single, lo=x[0], hi=x[-1])
            row += f" {np.sqrt(np.mean(ds ** 2)):.4f} |"
        print(row)


if __name__ == "__main__":
    main()
