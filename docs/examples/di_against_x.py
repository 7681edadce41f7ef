#!/usr/bin/python3
"""Worked example: load a finished run of study A and plot DI against the cell's position.

    rbcflow run cases/stenosis_45um.toml --out runs/A                 # study A by SPH (or --method ib)
    PYTHONPATH=build/python /usr/bin/python3 docs/examples/di_against_x.py runs/A di_x.png

(With the .deb installed, `import rbcflow` needs no PYTHONPATH.) Step by step, as one
would in a notebook:
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import rbcflow

run_dir = sys.argv[1] if len(sys.argv) > 1 else "runs/A"
out = sys.argv[2] if len(sys.argv) > 2 else "di_against_x.png"

# 1. The run: summary.json, case.used.toml and timeseries.csv as Python objects.
r = rbcflow.load(run_dir)
print(r)
print("method", r.method, "| K_b =", r.case["membrane"]["kb"], "| status", r.summary.get("status"))

# 2. The time series: numpy arrays keyed by the CSV's column names.
ts = r.timeseries
x_um = ts["centroid_x_m"] * 1e6  # unwrapped: it keeps growing past the periodic length
di = ts["di"]
k = int(np.argmax(di))
print(f"peak DI {di[k]:.4f} at x = {x_um[k]:.2f} um, t = {ts['t_s'][k] * 1e3:.4f} ms")

# 3. Where the stenosis is: `rbcflow check` on the parameters the run used, as a dict (SI units).
numbers = rbcflow.Case(r.path / "case.used.toml").check()
x_start, x_end = (x * 1e6 for x in numbers["geometry"]["stenosis_m"])

# 4. The plot: DI against x with the stenosis shaded.
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(x_um, di, label=f"{r.method.upper()} (K_b {r.case['membrane']['kb']})")
ax.axvspan(x_start, x_end, color="grey", alpha=0.2, label="stenosis")
ax.set_xlabel("cell centroid x (um)")
ax.set_ylabel("deformation index DI")
ax.legend()
fig.tight_layout()
fig.savefig(out, dpi=120)
print("wrote", out, "with", len(r.shapes), "membrane shapes available in r.shapes")
