#!/usr/bin/env python3
"""Work-precision benchmark: each method at several resolutions and time steps,
wall time against error (docs/BENCHMARKS.md section 9).

  flow: cases/poiseuille.toml (4.9 um long) to 0.1 ms; error = max and RMS of
        |u - u_series| / u_max over the 101-point profile (profile.csv), against
        the start-up series solution at the same time. SPH by both time
        integrations, IB.
  cell: cases/compare_ci.toml (study A's stenosis, 0.25 ms); error = RMS of
        DI(t) - DI_ref(t) and |peak DI - peak DI_ref| against two references:
        the method's own finest run (IB: uniform refinement 3, 0.5 us steps; SPH, both
        schemes: the implicit scheme at dx = 0.1 um, cfl 0.125, step-converged) and the other method's
        (SPH against that IB run, IB against that SPH run).

usage: work_precision.py RBCFLOW OUTDIR [--quick]
writes OUTDIR/work_precision.csv and OUTDIR/work_precision.png
Runs one at a time (the timings must not share the cores); a run whose
summary.json exists is not run again (delete OUTDIR to time everything anew).
"""
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

from rbc_plotlib import di_error, read_csv

HERE = Path(__file__).resolve().parent.parent
SCHEMES = ("explicit", "implicit")


def run(rbcflow, case, method, out, sets):
    """The run's summary.json, or None when it stopped (a blow-up caught: exit 3), which is reported."""
    failed = out / "FAILED"
    if not (out / "summary.json").exists() and not failed.exists():
        cmd = [rbcflow, "run", str(HERE / "cases" / case), "--method", method, "--out", str(out),
               "--no-plots", "--quiet", "--set", "output.fields=false"]
        for s in sets:
            cmd += ["--set", s]
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode == 3:
            out.mkdir(parents=True, exist_ok=True)
            failed.write_text(r.stderr)
        elif r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr}")
    if failed.exists():
        print(f"stopped: {out.name}: {failed.read_text().splitlines()[0]}")
        return None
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
    for scheme in SCHEMES:
        for dx in sph_dx:
            d = outdir / f"flow_sph_{scheme}_dx{dx}"
            s = run(rbcflow, "poiseuille.toml", "sph", d,
                    [f"sph.spacing={dx} um", "geometry.length=4.9 um", f"sph.time_integration={scheme}"])
            p = read_csv(d / "profile.csv")
            rows += flow_rows(p, ["flow", f"sph-{scheme}", f"dx={dx}um", s["wall_time_s"], s["steps"], s["particles"]])
    for ref, dt in ib_flow:
        d = outdir / f"flow_ib_r{ref}_dt{dt}"
        s = run(rbcflow, "poiseuille.toml", "ib", d, [f"ib.refinement={ref}", f"ib.time_step={dt} ms", "geometry.length=4.9 um"])
        p = read_csv(d / "profile.csv")
        rows += flow_rows(p, ["flow", "ib", f"ref={ref},dt={dt}ms", s["wall_time_s"], s["steps"], s["dofs"]])
    # ---- the cell against each method's finest run and the other method's
    # IB: (refinement, band levels at the membrane, time step in ms); the reference is uniform
    ib_ref = ("3", "0", "5e-4")
    # SPH: the finest step-converged run (implicit, dx = l0 / 2, half the default step)
    sph_ref = ("implicit", "0.1", "0.125")
    ib_cell = [("1", "0", "2e-3"), ("1", "1", "1e-3"), ("2", "0", "1e-3"), ("2", "0", "5e-4"), ib_ref]
    # (scheme, dx in um, cfl_advective: the implicit step factor, unused by the explicit scheme)
    sph_cell = [("explicit", dx, "0.25") for dx in ("0.3", "0.25", "0.2", "0.15")]
    sph_cell += [("implicit", dx, "0.25") for dx in ("0.3", "0.25", "0.2", "0.15")]
    sph_cell += [("implicit", "0.2", c) for c in ("0.5", "0.125")] + [sph_ref]
    if quick:
        ib_cell = [("2", "0", "1e-3"), ib_ref]
        sph_cell = [("explicit", "0.3", "0.25"), ("implicit", "0.3", "0.25"), sph_ref]
    cell_runs = []
    for ref, band, dt in ib_cell:
        d = outdir / f"cell_ib_r{ref}_b{band}_dt{dt}"
        s = run(rbcflow, "compare_ci.toml", "ib", d,
                [f"ib.refinement={ref}", f"ib.membrane_refinement={band}", f"ib.time_step={dt} ms"])
        if s is None:
            rows.append(["cell", "ib", f"ref={ref}+{band},dt={dt}ms", math.nan, 0, 0, "stopped", math.nan])
            continue
        cell_runs.append(("ib", f"ref={ref}+{band},dt={dt}ms", d, s, s["dofs"]))
    for scheme, dx, cfl in sph_cell:
        tag = f"dx={dx}um" + (f",cfl={cfl}" if scheme == "implicit" else "")
        d = outdir / (f"cell_sph_{scheme}_dx{dx}" + ("" if scheme == "explicit" else f"_cfl{cfl}"))
        s = run(rbcflow, "compare_ci.toml", "sph", d,
                [f"sph.spacing={dx} um", f"sph.time_integration={scheme}", f"sph.cfl_advective={cfl}"])
        if s is None:
            rows.append(["cell", f"sph-{scheme}", tag, math.nan, 0, 0, "stopped", math.nan])
            continue
        cell_runs.append((f"sph-{scheme}", tag, d, s, s["particles"]))
    refs = {"ib": outdir / f"cell_ib_r{ib_ref[0]}_b{ib_ref[1]}_dt{ib_ref[2]}",
            "sph": outdir / f"cell_sph_{sph_ref[0]}_dx{sph_ref[1]}_cfl{sph_ref[2]}"}
    ref_ts = {k: read_csv(v / "timeseries.csv") for k, v in refs.items()}
    for method, setting, d, s, size in cell_runs:
        family = method.split("-")[0]
        other = "sph" if family == "ib" else "ib"
        ts = read_csv(d / "timeseries.csv")
        for kind, ref in (("own", family), ("other", other)):
            if d == refs[ref]:
                continue
            r = ref_ts[ref]
            rms, _ = di_error(ts, r)
            head = ["cell", method, setting, s["wall_time_s"], s["steps"], size]
            rows.append(head + [f"rms_di_vs_{kind}_ref", rms])
            rows.append(head + [f"peak_di_vs_{kind}_ref", abs(max(ts["di"]) - max(r["di"]))])
    with open(outdir / "work_precision.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["problem", "method", "setting", "wall_time_s", "steps", "size", "error_kind", "error"])
        w.writerows(rows)
    print(f"cell references: IB uniform refinement {ib_ref[0]}, dt {ib_ref[2]} ms, peak DI {max(ref_ts['ib']['di']):.4f}; "
          f"SPH {sph_ref[0]} dx {sph_ref[1]} um cfl {sph_ref[2]}, peak DI {max(ref_ts['sph']['di']):.4f}")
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
              ("cell", "rms_di_vs_own_ref", "cell: RMS DI(t) error vs the method's finest run"),
              ("cell", "peak_di_vs_own_ref", "cell: |peak DI - peak DI of the method's finest run|"),
              ("cell", "rms_di_vs_other_ref", "cell: RMS DI(t) difference vs the other method's finest run")]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.4))
    colours = {"sph-explicit": "tab:blue", "sph-implicit": "tab:green", "ib": "tab:red"}
    for ax, (prob, kind, title) in zip(axes.flat, panels):
        for method, colour in colours.items():
            pts = sorted((r[3], r[7], r[2]) for r in rows if r[0] == prob and r[6] == kind and r[1] == method)
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [max(p[1], 1e-12) for p in pts], "o", color=colour, label=method)
            for x, y, lab in pts:
                ax.annotate(lab, (x, max(y, 1e-12)), fontsize=6, textcoords="offset points", xytext=(3, 3))
        ax.set(xlabel="wall time (s)", ylabel="error", title=title)
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(outdir / "work_precision.png", dpi=130)


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]), "--quick" in sys.argv[3:])
