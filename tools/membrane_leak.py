#!/usr/bin/env python3
"""How much plasma crosses a cell's membrane (docs/STABILITY.md, "What passes
a plugged cell"): the flux through the vertical line through the cell's
centroid, split into the part inside the membrane's outline and the part in
the films beside it.

usage: membrane_leak.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR is one finished single-cell run of either method whose
`output.profile_time` is its end, so that profile.csv (u(y) on the line
through the centroid) and checkpoint.h5 (the membrane's nodes) describe the
same instant. Through a closed membrane no net flux can pass the chord inside
it except what the membrane's own motion carries, so

    leak = Q_inside - u_cell * chord,

with Q_inside the integral of u over the chord, u_cell the cell's mean
x-velocity at the end (summary.json; exact for a cell at rest or in rigid
translation) and chord the membrane's extent on
the line. A watertight cell has leak 0; a plugged one (u_cell near 0) that
lets plasma through has leak near Q_inside. Fluxes per unit depth in um^2/ms
(1e-9 m^2/s; the cell's area is about 13.5 um^2).
"""
import csv
import json
import sys
import tomllib
from pathlib import Path

import h5py


def fail(msg):
    print(f"membrane_leak.py: {msg}", file=sys.stderr)
    sys.exit(2)


def ring(run):
    """The membrane's nodes in ring order at the checkpoint's time, and that time."""
    with h5py.File(run / "checkpoint.h5", "r") as f:
        t = float(f["scalars/time"][0])
        if "reals/membrane" in f:  # SPH: the cell's nodes, interleaved (x, y)
            flat = f["reals/membrane"][()]
        elif "reals/x" in f and "reals/solution" in f:  # IB
            flat = f["reals/x"][()]
        else:
            fail(f"{run / 'checkpoint.h5'}: neither an SPH nor an IB checkpoint with a cell")
    return [(flat[2 * k], flat[2 * k + 1]) for k in range(len(flat) // 2)], t


def channel_length(run):
    """geometry.length of the case the run used, m."""
    path = run / "case.used.toml"
    if not path.exists():
        fail(f"{run}: no case.used.toml")
    text = tomllib.loads(path.read_text()).get("geometry", {}).get("length")
    if not isinstance(text, str) or not text.endswith(" um"):
        fail(f"{path}: key 'geometry.length': expected a length in um, got {text!r}")
    return float(text[:-3]) * 1e-6


def chord(nodes, xc):
    """The lowest and highest y where the closed polygon crosses x = xc."""
    ys = []
    for k in range(len(nodes)):
        (x1, y1), (x2, y2) = nodes[k], nodes[(k + 1) % len(nodes)]
        if x1 != x2 and (x1 - xc) * (x2 - xc) <= 0.0:
            ys.append(y1 + (xc - x1) * (y2 - y1) / (x2 - x1))
    if len(ys) < 2:
        return None
    return min(ys), max(ys)


def integral(y, u, a=None, b=None):
    """The integral of the piecewise-linear u(y) over [a, b] (the whole line by default)."""
    a = y[0] if a is None else a
    b = y[-1] if b is None else b
    total = 0.0
    for i in range(len(y) - 1):
        lo, hi = max(y[i], a), min(y[i + 1], b)
        if hi <= lo:
            continue
        slope = (u[i + 1] - u[i]) / (y[i + 1] - y[i])
        total += (hi - lo) * (u[i] + slope * (0.5 * (lo + hi) - y[i]))
    return total


def leak(run):
    run = Path(run)
    for name in ("profile.csv", "checkpoint.h5", "summary.json", "case.used.toml"):
        if not (run / name).exists():
            fail(f"{run}: no {name} (a finished run of `rbcflow run` is needed)")
    if (run / "cells.csv").exists():
        fail(f"{run}: a run with several cells (cells.csv); this tool takes a single-cell run")
    summary = json.loads((run / "summary.json").read_text())
    if "cell" not in summary:
        fail(f"{run}: a run without a cell")
    t_profile, t_end = summary.get("profile_time_s"), summary.get("t_end_s")
    if t_profile is None or t_end is None or abs(t_profile - t_end) > 1e-9 * t_end:
        fail(f"{run}: the profile ({t_profile} s) is not at the run's end ({t_end} s): set output.profile_time "
             "to time.end")
    nodes, t = ring(run)
    if not nodes:
        fail(f"{run}: the checkpoint holds no membrane")
    if abs(t - t_end) > 1e-9 * t_end:
        fail(f"{run}: the checkpoint ({t} s) is not at the run's end ({t_end} s)")
    with open(run / "profile.csv") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        fail(f"{run / 'profile.csv'}: empty")
    xc = float(rows[0]["x_m"])  # the first line is the one through the centroid
    line = [r for r in rows if float(r["x_m"]) == xc]
    y = [float(r["y_m"]) for r in line]
    u = [float(r["u_mps"]) for r in line]
    # The profile's x is taken into the periodic channel, the nodes are not.
    period = channel_length(run)
    mean_x = sum(n[0] for n in nodes) / len(nodes)
    xc += period * round((mean_x - xc) / period)
    c = chord(nodes, xc)
    if c is None:
        fail(f"{run}: the line x = {xc:g} m through the centroid does not cross the membrane twice")
    lo, hi = c
    q = integral(y, u)
    q_in = integral(y, u, lo, hi)
    u_cell = float(summary["cell"]["u_cell_mps"])
    return {"run": str(run), "t_ms": 1e3 * t, "x_um": 1e6 * xc, "chord_um": (1e6 * lo, 1e6 * hi),
            "wall_um": (1e6 * y[0], 1e6 * y[-1]), "q": 1e9 * q, "q_inside": 1e9 * q_in,
            "u_cell_mmps": 1e3 * u_cell, "leak": 1e9 * (q_in - u_cell * (hi - lo))}


def main():
    if len(sys.argv) < 2:
        fail("usage: membrane_leak.py RUN_DIR [RUN_DIR ...]")
    print("| run | t ms | line x um | membrane y um | walls y um | flux um^2/ms | inside the membrane | "
          "u_cell mm/s | leak um^2/ms | leak / flux |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for run in sys.argv[1:]:
        m = leak(run)
        share = f"{100 * m['leak'] / m['q']:.0f} %" if m["q"] else "-"
        print(f"| {m['run']} | {m['t_ms']:.3f} | {m['x_um']:.2f} | {m['chord_um'][0]:.3f} .. {m['chord_um'][1]:.3f} | "
              f"{m['wall_um'][0]:.3f} .. {m['wall_um'][1]:.3f} | {m['q']:.3f} | {m['q_inside']:.3f} | "
              f"{m['u_cell_mmps']:.3f} | {m['leak']:.3f} | {share} |")


if __name__ == "__main__":
    main()
