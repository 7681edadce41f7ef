#!/usr/bin/env python3
"""Work-precision benchmark: each method at several resolutions and time steps,
wall time against error (docs/BENCHMARKS.md section 9).

  flow: cases/poiseuille.toml (4.9 um long) to 0.1 ms; error = max and RMS of
        |u - u_series| / u_max over the 101-point profile (profile.csv), against
        the start-up series solution at the same time. SPH by both time
        integrations, IB.
  cell: cases/compare_ci.toml (study A's stenosis, 0.25 ms); error = RMS of
        DI(t) - DI_ref(t), RMS of DI(x) - DI_ref(x) over the centroids' common
        range (the shape at each place, the cell's timing left out) and
        |peak DI - peak DI_ref| against two references:
        the model's own finest run and the other method's finest run (SPH against
        IB's, IB against SPH's). The membrane is refined with the fluid (N = 88,
        176, 352 nodes, the same continuous membrane). Finest runs: IB N 352 with
        three band levels (0.15 um at the membrane); SPH by its default (implicit,
        immersed markers) at dx 0.1 um, N 176; the source's particle coupling
        (the explicit scheme's default) by the implicit scheme at dx 0.1 um, cfl 0.125.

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

from rbc_plotlib import di_error, di_t_split, di_x_error, read_csv

HERE = Path(__file__).resolve().parent.parent
SCHEMES = ("explicit", "implicit")
# MODEL.md's membrane with twice and four times the nodes: l0 halved, K_l halved, K_b doubled
# (the same continuous membrane; docs/BENCHMARKS.md 17 part 3)
N176 = ["membrane.nodes=176", "membrane.l0=0.1 um", "membrane.kl=2.5e-8 J/m", "membrane.kb=1e-9 J/m"]
N352 = ["membrane.nodes=352", "membrane.l0=0.05 um", "membrane.kl=1.25e-8 J/m", "membrane.kb=2e-9 J/m"]
PARTICLES = ["sph.membrane_coupling=particles", "sph.shifting_speed=local"]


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
    # ---- the cell against each method's finest run and the other method's.
    # Each entry: (family, method label, setting label, folder, method, --set values). A family
    # is one model, refined toward its own finest run (the family's last entry marked ref):
    #   ib: the membrane's node count with the mesh at it (MODEL.md's membrane refined
    #       consistently, docs/BENCHMARKS.md 17 part 8);
    #   sph: the default implicit scheme (immersed markers, shifting at u_ref), dx and N;
    #   sph-particles: the source's model (free nodes, "local" shifting), the explicit
    #       scheme's default, whose own limit is the implicit step converged at dx = l0 / 2.
    ib_cell = [
        ("1", "0", "2e-3", [], "N88"), ("1", "1", "1e-3", [], "N88"), ("2", "0", "1e-3", [], "N88"),
        ("2", "0", "5e-4", [], "N88"), ("3", "0", "5e-4", [], "N88"),
        ("1", "2", "1e-3", N176, "N176"), ("1", "3", "1e-3", N352, "N352"),
    ]
    sph_cell = [("implicit", dx, "0.25", [], "N88") for dx in ("0.3", "0.25", "0.2", "0.15", "0.1")]
    sph_cell += [("implicit", "0.2", c, [], "N88") for c in ("0.5", "0.125")]
    sph_cell += [("implicit", "0.1", "0.25", N176, "N176")]
    part_cell = [("explicit", dx, "0.25", PARTICLES, "N88") for dx in ("0.3", "0.25", "0.2", "0.15")]
    part_cell += [("implicit", "0.2", "0.25", PARTICLES, "N88"), ("implicit", "0.1", "0.125", PARTICLES, "N88")]
    if quick:  # a smoke test of the script: each family's coarsest runs, the last taken as its reference
        ib_cell = [ib_cell[0], ib_cell[1]]
        sph_cell = [sph_cell[0], sph_cell[1]]
        part_cell = [part_cell[0], ("implicit", "0.3", "0.25", PARTICLES, "N88")]
    entries = []
    for ref, band, dt, mem, n in ib_cell:
        entries.append(("ib", "ib", f"{n},ref={ref}+{band},dt={dt}ms", f"cell_ib_{n}_r{ref}_b{band}_dt{dt}", "ib",
                        mem + [f"ib.refinement={ref}", f"ib.membrane_refinement={band}", f"ib.time_step={dt} ms"]))
    for family, cells in (("sph", sph_cell), ("sph-particles", part_cell)):
        for scheme, dx, cfl, mem, n in cells:
            model = "" if family == "sph" else "-particles"
            tag = f"{n},dx={dx}um" + (f",cfl={cfl}" if scheme == "implicit" else "")
            entries.append((family, f"sph-{scheme}{model}", tag, f"cell_sph_{scheme}{model}_{n}_dx{dx}_cfl{cfl}", "sph",
                            mem + [f"sph.spacing={dx} um", f"sph.time_integration={scheme}",
                                   f"sph.cfl_advective={cfl}"]))
    refs = {}
    for family in ("ib", "sph", "sph-particles"):  # each family's last entry is its finest run
        refs[family] = outdir / [e for e in entries if e[0] == family][-1][3]
    cell_runs = []
    for family, method, setting, folder, m, sets in entries:
        d = outdir / folder
        s = run(rbcflow, "compare_ci.toml", m, d, sets)
        if s is None:
            rows.append(["cell", method, setting, math.nan, 0, 0, "stopped", math.nan])
            continue
        cell_runs.append((family, method, setting, d, s, s["dofs"] if m == "ib" else s["particles"]))
    ref_ts = {k: read_csv(v / "timeseries.csv") for k, v in refs.items()}
    for family, method, setting, d, s, size in cell_runs:
        ts = read_csv(d / "timeseries.csv")
        rows.append(["cell", method, setting, s["wall_time_s"], s["steps"], size, "peak_di", max(ts["di"])])
        # own: the family's finest run; other: the other method's finest (SPH against IB's, IB against SPH's)
        for kind, ref in (("own", family), ("other", "sph" if family == "ib" else "ib")):
            if d == refs[ref]:
                continue
            r = ref_ts[ref]
            rms, _ = di_error(ts, r)
            head = ["cell", method, setting, s["wall_time_s"], s["steps"], size]
            rows.append(head + [f"rms_di_vs_{kind}_ref", rms])
            dx = di_x_error(ts, r)  # the shape at each place, the timing left out (docs/BENCHMARKS.md 9)
            if dx is not None:
                rows.append(head + [f"rms_dix_vs_{kind}_ref", dx[0]])
            split = di_t_split(ts, r)  # DI(t)'s error as timing + shape, which may cancel (BENCHMARKS 9, session 39)
            if split is not None:
                rows.append(head + [f"rms_di_timing_vs_{kind}_ref", split[1]])
                rows.append(head + [f"rms_di_shape_vs_{kind}_ref", split[2]])
            rows.append(head + [f"peak_di_vs_{kind}_ref", abs(max(ts["di"]) - max(r["di"]))])
    with open(outdir / "work_precision.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["problem", "method", "setting", "wall_time_s", "steps", "size", "error_kind", "error"])
        w.writerows(rows)
    for k, v in refs.items():
        print(f"cell reference, {k}: {v.name}, peak DI {max(ref_ts[k]['di']):.4f}")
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
              ("cell", "rms_di_vs_other_ref", "cell: RMS DI(t) difference vs the other method's finest run"),
              ("cell", "rms_dix_vs_own_ref", "cell: RMS DI(x) error vs the method's finest run (shape at each place)"),
              ("cell", "rms_dix_vs_other_ref", "cell: RMS DI(x) difference vs the other method's finest run")]
    fig, axes = plt.subplots(3, 2, figsize=(12, 12.6))
    colours = {"sph-explicit": "tab:blue", "sph-explicit-particles": "tab:blue", "sph-implicit": "tab:green",
               "sph-implicit-particles": "tab:olive",
               "ib": "tab:red"}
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
