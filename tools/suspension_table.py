#!/usr/bin/env python3
"""The ensemble numbers of suspension runs side by side (issue #13), from the
files a run writes, so that a run still going, or one that stopped early, is
read the same way as a finished one.

    tools/suspension_table.py RUN_DIR... [--empty-sph DIR] [--empty-ib DIR] [--from T] [--to T]

For every run folder (its case.used.toml names the method's section, the
area fraction and the channel): the cells, the window averaged over (by
default the second half of what the run has reached, as summary.json's
`cells` block), the flux relative to the empty channel — to the method's own
run of the same channel without cells when given (`rbcflow run CASE
--without-cells`), else to G H^2/(12 mu) — the cell-free layer at each wall
(timeseries.csv's columns, docs/CELLS.md), and from the start to the window's
end (cells.csv): the peak DI (largest and mean over the cells), the closest
approach of two cells and the largest area drift of any cell. Prints a markdown table.
"""

import argparse
import csv
import json
import math
import os
import sys
import tomllib


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def case_of(run):
    with open(os.path.join(run, "case.used.toml"), "rb") as f:
        return tomllib.load(f)


def quantity(text, units, key):
    """'20 um' -> 2e-5: a case file's value in one of `units` ({name: scale to SI}); a bare number is SI."""
    value, _, unit = str(text).partition(" ")
    if unit.strip() not in units:
        sys.exit(f"{key}: expected one of {sorted(units)}, got {text!r}")
    return float(value) * units[unit.strip()]


def window_mean(rows, column, lo, hi):
    vals = [float(r[column]) for r in rows if lo <= float(r["t_s"]) <= hi * (1 + 1e-12)]
    vals = [v for v in vals if not math.isnan(v)]
    return (sum(vals) / len(vals), len(vals)) if vals else (float("nan"), 0)


def method_of(run):
    """The method that wrote the run: summary.json once finished, else the checkpoint's attribute."""
    summary = os.path.join(run, "summary.json")
    if os.path.exists(summary):
        with open(summary) as f:
            return json.load(f)["method"]
    checkpoint = os.path.join(run, "checkpoint.h5")
    if os.path.exists(checkpoint):
        import h5py
        with h5py.File(checkpoint, "r") as f:
            m = f.attrs.get("method")
            if m is not None:
                return m.decode() if isinstance(m, bytes) else str(m)
    sys.exit(f"{run}: neither summary.json nor checkpoint.h5 says which method ran it")


def summarise(run, empty, t_from, t_to):
    case = case_of(run)
    ts = read_csv(os.path.join(run, "timeseries.csv"))
    cells = read_csv(os.path.join(run, "cells.csv"))
    reached = float(ts[-1]["t_s"])
    hi = reached if t_to is None else min(t_to, reached)
    lo = 0.5 * hi if t_from is None else t_from
    u, n = window_mean(ts, "u_mean_mps", lo, hi)
    top, _ = window_mean(ts, "cell_free_layer_top_m", lo, hi)
    bottom, _ = window_mean(ts, "cell_free_layer_bottom_m", lo, hi)
    if empty:
        u0, n0 = window_mean(read_csv(os.path.join(empty, "timeseries.csv")), "u_mean_mps", lo, hi)
        if n0 == 0:
            sys.exit(f"{empty}: no sample in [{lo:.4g}, {hi:.4g}] s")
        reference = "own empty run"
    else:
        g = case["geometry"]
        h = quantity(g["height_inlet"], {"": 1.0, "m": 1.0, "mm": 1e-3, "um": 1e-6, "nm": 1e-9},
                     "geometry.height_inlet")
        grad = quantity(case["driving"]["pressure_gradient"], {"": 1.0, "Pa/m": 1.0}, "driving.pressure_gradient")
        mu = quantity(case["fluid"]["viscosity"], {"": 1.0, "Pa s": 1.0}, "fluid.viscosity")
        u0 = grad * h * h / (12.0 * mu)
        reference = "G H^2/(12 mu)"
    by_cell = {}
    for r in cells:
        by_cell.setdefault(int(r["cell"]), []).append(r)
    peaks, drift, closest = [], 0.0, float("inf")
    for rows in by_cell.values():
        rows = [r for r in rows if float(r["t_s"]) <= hi * (1 + 1e-12)]  # what the run had reached by the window's end
        peaks.append(max(float(r["di"]) for r in rows))
        a0 = float(rows[0]["area_m2"])
        drift = max(drift, max(abs(float(r["area_m2"]) / a0 - 1.0) for r in rows))
        closest = min(closest, min(float(r["nearest_cell_m"]) for r in rows))
    layout = case.get("cell_layout", {})
    return {
        "run": run,
        "fraction": layout.get("area_fraction", float("nan")),
        "cells": len(by_cell),
        "reached_ms": reached * 1e3,
        "window_ms": (lo * 1e3, hi * 1e3),
        "samples": n,
        "flux": u / u0,
        "reference": reference,
        "top_um": top * 1e6,
        "bottom_um": bottom * 1e6,
        "peak_max": max(peaks),
        "peak_mean": sum(peaks) / len(peaks),
        "closest_um": closest * 1e6,
        "drift_pct": 100.0 * drift,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--empty-sph", help="the SPH run of the same channel without cells")
    ap.add_argument("--empty-ib", help="the IB run of the same channel without cells")
    ap.add_argument("--from", dest="t_from", type=float, help="window start, s (default: half the end reached)")
    ap.add_argument("--to", dest="t_to", type=float, help="window end, s (default: the end reached)")
    a = ap.parse_args()
    print("| method | area fraction | cells | reached (ms) | window (ms) | flux / empty | reference "
          "| layer top / bottom (um) | peak DI max / mean | closest (um) | area drift max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in a.runs:
        m = method_of(run)
        empty = a.empty_sph if m == "sph" else a.empty_ib
        s = summarise(run, empty, a.t_from, a.t_to)
        print(f"| {m} | {s['fraction']} | {s['cells']} | {s['reached_ms']:.3f} | "
              f"{s['window_ms'][0]:.3f}-{s['window_ms'][1]:.3f} | {s['flux']:.4f} | {s['reference']} | "
              f"{s['top_um']:.2f} / {s['bottom_um']:.2f} | {s['peak_max']:.3f} / {s['peak_mean']:.3f} | "
              f"{s['closest_um']:.3f} | {s['drift_pct']:.4f} % |")


if __name__ == "__main__":
    main()
