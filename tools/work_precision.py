#!/usr/bin/env python3
"""Work-precision benchmark: each method at several resolutions and time steps,
wall time against error (docs/BENCHMARKS.md).

  flow: cases/poiseuille.toml (4.9 um long) to 0.1 ms; error = max and RMS of
        |u - u_series| / u_max over the 101-point profile (profile.csv), against
        the start-up series solution at the same time.
  cell: cases/compare_ci.toml (study A's stenosis, 0.25 ms); error = RMS of
        DI(t) - DI_ref(t) and |peak DI - peak DI_ref|, the reference being the
        finest IB run (refinement 3, 0.5 us steps), stated in the CSV.

usage: work_precision.py RBCFLOW OUTDIR [--quick]
writes OUTDIR/work_precision.csv and OUTDIR/work_precision.png
Runs one at a time (the timings must not share the cores).
"""
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

from rbc_plotlib import interp, read_csv

HERE = Path(__file__).resolve().parent.parent


def run(rbcflow, case, method, out, sets):
    if not (out / "summary.json").exists():
        cmd = [rbcflow, "run", str(HERE / "cases" / case), "--method", method, "--out", str(out),
               "--no-plots", "--quiet", "--set", "output.fields=false"]
        for s in sets:
            cmd += ["--set", s]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def flow_rows(p, head):
    """Max and RMS of u - u_series over the 101 profile points, relative to u_max."""
    d = [abs(u - a) / 0.12005 for u, a in zip(p["u_mps"], p["u_analytic_mps"])]
    return [head + ["max_rel_u", max(d)], head + ["rms_rel_u", math.sqrt(sum(x * x for x in d) / len(d))]]


def main(rbcflow, outdir, quick):
    outdir.mkdir(parents=True, exist_ok=True)
    rows = []
    # ---- flow against the series solution
    sph_dx = ["0.4", "0.28", "0.2"] if quick else ["0.4", "0.28", "0.2", "0.14"]
    ib_flow = [("0", "1e-3"), ("1", "1e-3"), ("2", "1e-3"), ("2", "2.5e-4")]
    for dx in sph_dx:
        d = outdir / f"flow_sph_dx{dx}"
        s = run(rbcflow, "poiseuille.toml", "sph", d, [f"sph.spacing={dx} um", "geometry.length=4.9 um"])
        p = read_csv(d / "profile.csv")
        rows += flow_rows(p, ["flow", "sph", f"dx={dx}um", s["wall_time_s"], s["steps"], s["particles"]])
    for ref, dt in ib_flow:
        d = outdir / f"flow_ib_r{ref}_dt{dt}"
        s = run(rbcflow, "poiseuille.toml", "ib", d, [f"ib.refinement={ref}", f"ib.time_step={dt} ms", "geometry.length=4.9 um"])
        p = read_csv(d / "profile.csv")
        rows += flow_rows(p, ["flow", "ib", f"ref={ref},dt={dt}ms", s["wall_time_s"], s["steps"], s["dofs"]])
    # ---- the cell against the finest IB run
    reference = ("3", "5e-4")
    ib_cell = [("1", "2e-3"), ("2", "1e-3"), ("2", "5e-4"), reference]
    sph_cell = ["0.3", "0.25", "0.2"]
    cell_runs = []
    for ref, dt in ib_cell:
        d = outdir / f"cell_ib_r{ref}_dt{dt}"
        s = run(rbcflow, "compare_ci.toml", "ib", d, [f"ib.refinement={ref}", f"ib.time_step={dt} ms"])
        cell_runs.append(("ib", f"ref={ref},dt={dt}ms", d, s, s["dofs"]))
    for dx in sph_cell:
        d = outdir / f"cell_sph_dx{dx}"
        s = run(rbcflow, "compare_ci.toml", "sph", d, [f"sph.spacing={dx} um"])
        cell_runs.append(("sph", f"dx={dx}um", d, s, s["particles"]))
    ref_dir = outdir / f"cell_ib_r{reference[0]}_dt{reference[1]}"
    r = read_csv(ref_dir / "timeseries.csv")
    ref_peak = max(r["di"])
    for method, setting, d, s, size in cell_runs:
        if d == ref_dir:
            continue
        ts = read_csv(d / "timeseries.csv")
        diffs = [di - interp(t, r["t_s"], r["di"]) for t, di in zip(ts["t_s"], ts["di"])]
        rms = math.sqrt(sum(x * x for x in diffs) / len(diffs))
        rows.append(["cell", method, setting, s["wall_time_s"], s["steps"], size, "rms_di_vs_ib_ref3", rms])
        rows.append(["cell", method, setting, s["wall_time_s"], s["steps"], size, "peak_di_vs_ib_ref3",
                     abs(max(ts["di"]) - ref_peak)])
    with open(outdir / "work_precision.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["problem", "method", "setting", "wall_time_s", "steps", "size", "error_kind", "error"])
        w.writerows(rows)
    print(f"reference for the cell: IB refinement {reference[0]}, dt {reference[1]} ms, peak DI {ref_peak:.4f}")
    print("| problem | method | setting | wall time (s) | steps | particles/dofs | error | value |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row[0]} | {row[1]} | {row[2]} | {row[3]:.1f} | {row[4]} | {row[5]} | {row[6]} | {row[7]:.3g} |")
    plot(outdir, rows)


def plot(outdir, rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = [("flow", "rms_rel_u", "Poiseuille start-up: RMS |u - u_series| / u_max"),
              ("cell", "rms_di_vs_ib_ref3", "cell (compare_ci): RMS DI(t) error vs IB ref 3"),
              ("cell", "peak_di_vs_ib_ref3", "cell (compare_ci): |peak DI - IB ref 3|")]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (prob, kind, title) in zip(axes, panels):
        for method, colour in (("sph", "tab:blue"), ("ib", "tab:red")):
            pts = sorted((r[3], r[7], r[2]) for r in rows if r[0] == prob and r[6] == kind and r[1] == method)
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [max(p[1], 1e-12) for p in pts], "o-", color=colour, label=method.upper())
            for x, y, lab in pts:
                ax.annotate(lab, (x, max(y, 1e-12)), fontsize=7, textcoords="offset points", xytext=(3, 3))
        ax.set(xlabel="wall time (s)", ylabel="error", title=title)
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.tight_layout()
    fig.savefig(outdir / "work_precision.png", dpi=130)


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]), "--quick" in sys.argv[3:])
