#!/usr/bin/env python3
"""Reproduction report (docs/REPRODUCTION.md): the source study's statements
beside what both rbcflow methods compute, at the stated parameters and at the
effective driving of cases/*_source_timing.toml, and the runs that test why
the time axes differ (the source's particle-pressure driving in SPH, a raised
viscosity, the plasma flux of each driving).

usage: reproduction.py RBCFLOW OUTDIR [--ib-only]
writes OUTDIR/reproduction.csv (run, quantity, value), OUTDIR/reproduction.md
(the tables of docs/REPRODUCTION.md) and the overlay plots OUTDIR/repro_*.png.
Runs one at a time; a run whose summary.json (study.json) exists is not run
again (delete its folder to run it anew; one that did not complete is run anew). --ib-only skips the SPH runs (the
report then shows them as not run). The whole report: about 50 minutes on
the 2-core reference machine (SPH study A: 5 minutes a run).
"""
import csv
import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rbc_plotlib import interp, read_csv  # noqa: E402

HERE = Path(__file__).resolve().parent.parent
CASES = HERE / "cases"

# The source's statements (its text on study A, 45 um channel, K_b = 5e-10
# J/m, G = 1e7 Pa/m, and on study B) with the window within which a reading of
# its figures puts them. tests/test_compare.cpp checks the IB run of
# cases/stenosis_45um_source_timing.toml against the same windows.
SOURCE_A = [
    ("di_at_0p4ms", "DI at t = 0.4 ms, almost steady in the straight part", 0.65, 0.05),
    ("t_enter_ms", "time the cell enters the narrowing (its front at x = 24.5 um), ms", 0.4, 0.05),
    ("peak_di", "peak DI, in the throat", 1.39, 0.05),
    ("t_peak_ms", "time of the peak DI, ms", 0.6, 0.03),
    ("u_cell_max_mps", "largest mean cell velocity while squeezing, m/s", 0.06, 0.005),
    ("di_after", "DI once the cell has left the stenosis (centroid 4 um past it): about DI(0.4 ms)", 0.65, 0.07),
]
STENOSIS_A = (24.5e-6, 35.3e-6)  # stenosis of study A (MODEL.md 4)
STENOSIS_B = (14.5e-6, 25.3e-6)
SOURCE_TIMES_MS = [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85]

VISC = ["fluid.viscosity=1.6e-3 Pa s", "fluid.cytoplasm_viscosity=1.6e-3 Pa s"]
# The viscosity and every membrane modulus raised 1.6x together: the capillary
# number and the time axis of G x 0.63 (only the Reynolds number differs).
STIFF = VISC + ["membrane.kl=8e-8 J/m", "membrane.kb=8e-10 J/m", "membrane.ks=1.6e-5 J/m"]
RUNS = {  # name: (case file, method, --set overrides)
    "A_nominal_sph": ("stenosis_45um.toml", "sph", []),
    "A_nominal_ib": ("stenosis_45um.toml", "ib", []),
    "A_particle_pressure_sph": ("stenosis_45um.toml", "sph", ["sph.driving=particle_pressure"]),
    "A_particle_pressure_fluid_sph": ("stenosis_45um.toml", "sph", ["sph.driving=particle_pressure_fluid"]),
    "A_viscosity_ib": ("stenosis_45um.toml", "ib", VISC),
    # The channel narrowed by 0.4 um per wall (as if the source's heights counted
    # its boundary-particle layers; 0.6 um per wall is refused, the cell would
    # start 0.6 um from the walls), and the open channel (inlet traction G L).
    "A_viscous_stiff_ib": ("stenosis_45um.toml", "ib", STIFF),
    "A_narrow_ib": ("stenosis_45um.toml", "ib", ["geometry.height_inlet=9.0 um", "geometry.height_outlet=9.0 um"]),
    "A_inlet_ib": ("stenosis_45um.toml", "ib", ["ib.driving=pressure"]),
    "A_source_sph": ("stenosis_45um_source_timing.toml", "sph", []),
    "A_source_ib": ("stenosis_45um_source_timing.toml", "ib", []),
    "B_nominal_sph": ("stenosis_35um.toml", "sph", []),
    "B_nominal_ib": ("stenosis_35um.toml", "ib", []),
    "B_source_sph": ("stenosis_35um_source_timing.toml", "sph", []),
    "B_source_ib": ("stenosis_35um_source_timing.toml", "ib", []),
}
# Plasma alone to 0.1 ms (steady to < 1e-4): mean velocity = flux / height.
FLOW = ["time.end=0.1 ms", "output.profile_time=0.1 ms", "output.fields=false"]
DRIVINGS = ("body_force", "particle_pressure", "particle_pressure_fluid")
FLUX_CHANNELS = {  # name: (case, overrides)
    "straight": ("poiseuille.toml", ["geometry.length=45 um"]),
    "stenosis": ("stenosis_45um_plasma.toml", []),
}
# A sound speed of 10 x the inlet's peak speed, a common weakly compressible
# choice (the source does not state its own), against the default 6.7 m/s
# (1 % density variation, rbcflow check): does compressibility slow the flow?
LOW_C0 = "sph.sound_speed=1.2 m/s"


def flux_runs():
    runs = {}
    for ch, (case, sets) in FLUX_CHANNELS.items():
        runs[f"flux_{ch}_ib"] = (case, "ib", sets + FLOW)
        for d in DRIVINGS:
            runs[f"flux_{ch}_{d}_sph"] = (case, "sph", sets + FLOW + [f"sph.driving={d}"])
    for d in ("body_force", "particle_pressure"):
        runs[f"flux_stenosis_{d}_c1.2_sph"] = ("stenosis_45um_plasma.toml", "sph", FLOW + [f"sph.driving={d}", LOW_C0])
    return runs


STUDIES = {"stenosis_35um.toml", "stenosis_35um_source_timing.toml"}  # cases with a [study]: one run per K_b


def run(rbcflow, out, case, method, sets):
    done = out / ("study.json" if case in STUDIES else "summary.json")
    if done.exists() and (done.name == "study.json" or json.loads(done.read_text())["status"] == "completed"):
        return
    cmd = [rbcflow, "run", str(CASES / case), "--method", method, "--out", str(out), "--quiet", "--force"]
    # The source's SPH is explicit, and so were this table's SPH runs (docs/REPRODUCTION.md);
    # the particle-pressure drivings need the explicit scheme.
    if method == "sph" and not any(s.startswith("sph.time_integration=") for s in sets):
        sets = list(sets) + ["sph.time_integration=explicit"]
    for s in sets:
        cmd += ["--set", s]
    print("running:", " ".join(cmd[1:]), flush=True)
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr}")


def window(ts, lo, hi):
    """Sample indices whose centroid lies in [lo, hi)."""
    return [i for i, x in enumerate(ts["centroid_x_m"]) if lo <= x < hi]


def cell_metrics(ts, stenosis):
    """The source's observables from one run's timeseries.csv (see SOURCE_A)."""
    t, di, x, u = ts["t_s"], ts["di"], ts["centroid_x_m"], ts["u_cell_mps"]
    s0, s1 = stenosis
    k = max(range(len(di)), key=lambda i: di[i])
    inside = window(ts, s0, s1)
    before, after = window(ts, s0 - 4e-6, s0), window(ts, s1, s1 + 4e-6)
    m = {
        "di_at_0p4ms": interp(4e-4, t, di),
        "t_enter_ms": 1e3 * next((t[i] for i in range(len(t)) if x[i] + 0.5 * ts["length_m"][i] >= s0), float("nan")),
        "peak_di": di[k],
        "t_peak_ms": 1e3 * t[k],
        "x_peak_um": 1e6 * x[k],
        "u_cell_max_mps": max((u[i] for i in inside), default=float("nan")),
        "u_before_mps": sum(u[i] for i in before) / len(before) if before else float("nan"),
        "u_after_mps": sum(u[i] for i in after) / len(after) if after else float("nan"),
        "di_after": interp(s1 + 4e-6, x, di) if x[-1] >= s1 + 4e-6 else float("nan"),
        "min_gap_in_stenosis_um": 1e6 * min((ts["gap_m"][i] for i in inside), default=float("nan")),
        "area_drift_pct": 100 * max(abs(a / ts["area_m2"][0] - 1) for a in ts["area_m2"]),
    }
    return m


def study_values(folder):
    """{kb text: timeseries} of a study B run folder."""
    out = {}
    for d in sorted(folder.glob("membrane.kb=*")):
        if (d / "timeseries.csv").exists():
            out[d.name.split("=")[1].replace("_J_m", "")] = read_csv(d / "timeseries.csv")
    return out


def fmt(v, digits=4):
    return "—" if v is None or v != v else f"{v:.{digits}g}"


def shapes_at(path, times_ms):
    s = read_csv(path)
    out = {}
    for t, x, y in zip(s["t_s"], s["x_m"], s["y_m"]):
        key = round(t * 1e6, 3)
        out.setdefault(key, ([], []))
        out[key][0].append(x * 1e6)
        out[key][1].append(y * 1e6)
    return {t: out[round(t * 1e3, 3)] for t in times_ms if round(t * 1e3, 3) in out}


def plot_a(outdir, ts, have):
    style = {
        "A_nominal_sph": ("SPH, G = 1e7 (nominal)", "tab:blue", "-"),
        "A_nominal_ib": ("IB, G = 1e7 (nominal)", "tab:red", "-"),
        "A_source_sph": ("SPH, G = 6.3e6 (source timing)", "tab:blue", "--"),
        "A_source_ib": ("IB, G = 6.3e6 (source timing)", "tab:red", "--"),
        "A_viscosity_ib": ("IB, G = 1e7, mu x 1.6", "tab:green", ":"),
        "A_particle_pressure_sph": ("SPH, particle-pressure driving", "tab:purple", "-."),
    }
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.4))
    for name, (label, colour, ls) in style.items():
        if name not in have:
            continue
        d = ts[name]
        axes[0].plot([t * 1e3 for t in d["t_s"]], d["di"], ls, color=colour, label=label)
        axes[1].plot([x * 1e6 for x in d["centroid_x_m"]], d["di"], ls, color=colour, label=label)
        axes[2].plot([t * 1e3 for t in d["t_s"]], d["u_cell_mps"], ls, color=colour, label=label)
    axes[0].errorbar([0.4, 0.6], [0.65, 1.39], xerr=[0.0, 0.03], yerr=[0.05, 0.05], fmt="ks", capsize=4,
                     label="source: DI 0.65 at 0.4 ms, peak 1.39 at 0.6 ms")
    axes[2].axhline(0.06, color="k", lw=1, ls="--", label="source: largest cell speed 0.06 m/s")
    for a in axes[:2]:
        a.axhline(0.65, color="0.6", lw=0.8)
    for lo in STENOSIS_A:
        axes[1].axvline(lo * 1e6, color="0.5", lw=0.8, ls=":")
    axes[1].set_xlim(0, 45)
    axes[0].set(xlabel="t (ms)", ylabel="DI", title="study A: DI(t)", xlim=(0, 0.85))
    axes[1].set(xlabel="centroid x (µm)", ylabel="DI", title="DI against position (stenosis dotted)")
    axes[2].set(xlabel="t (ms)", ylabel="u_cell (m/s)", title="mean cell velocity", xlim=(0, 0.85))
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(outdir / "repro_A_di_u.png", dpi=120)
    plt.close(fig)

    rows = [n for n in ("A_nominal_sph", "A_nominal_ib", "A_source_sph", "A_source_ib") if n in have]
    if not rows:
        return
    fig, axes = plt.subplots(len(rows), 1, figsize=(13, 2.6 * len(rows)), squeeze=False)
    for ax, name in zip(axes[:, 0], rows):
        walls = read_csv(outdir / name / "channel.csv")
        xs = [x * 1e6 for x in walls["x_m"]]
        ax.plot(xs, [y * 1e6 for y in walls["y_top_m"]], "k-", lw=1)
        ax.plot(xs, [-y * 1e6 for y in walls["y_top_m"]], "k-", lw=1)
        for t, (x, y) in shapes_at(outdir / name / "shapes.csv", SOURCE_TIMES_MS).items():
            shift = 45.0 * (min(x) // 45.0)
            ax.plot([v - shift for v in x] + [x[0] - shift], y + [y[0]], lw=1)
            ax.text(sum(x) / len(x) - shift, 5.6, f"{t:g}", ha="center", fontsize=7)
        ax.set_aspect("equal")
        ax.set_ylabel("y (µm)")
        ax.set_title(style[name][0] + ": shapes at the source's times (ms)", pad=14)
    axes[-1, 0].set_xlabel("x (µm)")
    fig.tight_layout()
    fig.savefig(outdir / "repro_A_shapes.png", dpi=120)
    plt.close(fig)


def plot_b(outdir, studies):
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    colours = {"5e-9": "tab:red", "5e-10": "tab:blue", "5e-11": "tab:green"}
    for name, ls in (("B_source_ib", "-"), ("B_source_sph", "--"), ("B_nominal_ib", ":")):
        for kb, d in studies.get(name, {}).items():
            lab = f"{name[2:].replace('_', ' ')}, K_b = {kb}"
            axes[0].plot([t * 1e3 for t in d["t_s"]], d["di"], ls, color=colours.get(kb, "k"), label=lab)
            axes[1].plot([x * 1e6 for x in d["centroid_x_m"]], d["di"], ls, color=colours.get(kb, "k"), label=lab)
    for lo in STENOSIS_B:
        axes[1].axvline(lo * 1e6, color="0.5", lw=0.8, ls=":")
    axes[0].set(xlabel="t (ms)", ylabel="DI", title="study B: DI(t) by stiffness")
    axes[1].set(xlabel="centroid x (µm)", ylabel="DI", title="DI against position", xlim=(0, 35))
    for a in axes:
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(outdir / "repro_B_di.png", dpi=120)
    plt.close(fig)


def main(rbcflow, outdir, ib_only):
    outdir.mkdir(parents=True, exist_ok=True)
    runs = dict(flux_runs(), **RUNS)  # the short flux runs first
    for name, (case, method, sets) in runs.items():
        if ib_only and method == "sph":
            continue
        run(rbcflow, outdir / name, case, method, sets)

    rows = []  # (run, quantity, value)
    ts = {}
    for name in RUNS:
        if name.startswith("A_") and (outdir / name / "timeseries.csv").exists():
            ts[name] = read_csv(outdir / name / "timeseries.csv")
            for q, v in cell_metrics(ts[name], STENOSIS_A).items():
                rows.append((name, q, v))
    studies = {n: study_values(outdir / n) for n in RUNS if n.startswith("B_") and (outdir / n).exists()}
    for name, values in studies.items():
        for kb, d in values.items():
            for q, v in cell_metrics(d, STENOSIS_B).items():
                rows.append((f"{name}/kb={kb}", q, v))
    flux = {}
    for name in flux_runs():
        f = outdir / name / "summary.json"
        if f.exists():
            flux[name] = json.loads(f.read_text())["u_mean_mps"]
            rows.append((name, "u_mean_mps", flux[name]))
    with open(outdir / "reproduction.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run", "quantity", "value"])
        for r in rows:
            w.writerow([r[0], r[1], repr(r[2])])

    val = {(r[0], r[1]): r[2] for r in rows}
    md = []
    for title, cols in (
            ("## Study A: the source's statements and both methods",
             ("A_nominal_sph", "A_nominal_ib", "A_source_sph", "A_source_ib")),
            ("## Study A: the runs that test why the time axes differ (all at G = 1e7 Pa/m)",
             ("A_nominal_ib", "A_viscosity_ib", "A_viscous_stiff_ib", "A_narrow_ib", "A_inlet_ib", "A_nominal_sph",
              "A_particle_pressure_sph", "A_particle_pressure_fluid_sph"))):
        md += [title, ""]
        md.append("| statement | source | " + " | ".join(c[2:] for c in cols) + " |")
        md.append("|---|---|" + "---|" * len(cols))
        for q, text, ref, tol in SOURCE_A:
            md.append(f"| {text} | {ref:g} ± {tol:g} | " + " | ".join(fmt(val.get((c, q))) for c in cols) + " |")
        for q, text in (("u_before_mps", "mean cell speed just before the stenosis (4 um), m/s"),
                        ("u_after_mps", "mean cell speed just after it (4 um), m/s"),
                        ("area_drift_pct", "largest area drift, %")):
            md.append(f"| {text} | {'after < before' if q == 'u_after_mps' else ''} | "
                      + " | ".join(fmt(val.get((c, q))) for c in cols) + " |")
        md.append("")
    md += ["## Study B: peak DI and smallest plasma gap in the stenosis, by K_b", ""]
    md.append("| run | K_b (J/m) | peak DI | t_peak (ms) | smallest gap in the stenosis (um) |")
    md.append("|---|---|---|---|---|")
    for name, values in studies.items():
        for kb in sorted(values, key=float, reverse=True):
            key = f"{name}/kb={kb}"
            md.append(f"| {name[2:]} | {kb} | {fmt(val.get((key, 'peak_di')), 4)} | "
                      f"{fmt(val.get((key, 't_peak_ms')))} | {fmt(val.get((key, 'min_gap_in_stenosis_um')))} |")
    md += ["", "## Plasma mean velocity (flux / inlet height) at 0.1 ms, by driving", ""]
    md.append("| channel | IB | SPH body force | SPH particle pressure | SPH particle pressure, fluid only |")
    md.append("|---|---|---|---|---|")
    for ch in FLUX_CHANNELS:
        base = flux.get(f"flux_{ch}_body_force_sph")
        cells = [fmt(flux.get(f"flux_{ch}_ib"), 5)]
        for d in DRIVINGS:
            v = flux.get(f"flux_{ch}_{d}_sph")
            cells.append(fmt(v, 5) + (f" ({v / base:.4f})" if v and base and d != "body_force" else ""))
        md.append(f"| {ch} | " + " | ".join(cells) + " |")
    base = flux.get("flux_stenosis_body_force_sph")
    cells = ["—"]
    for d in DRIVINGS:
        v = flux.get(f"flux_stenosis_{d}_c1.2_sph")
        cells.append(fmt(v, 5) + (f" ({v / base:.4f})" if v and base else ""))
    md.append("| stenosis, c0 = 1.2 m/s | " + " | ".join(cells) + " |")
    (outdir / "reproduction.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))

    plot_a(outdir, ts, set(ts))
    plot_b(outdir, studies)
    print(f"wrote {outdir / 'reproduction.csv'}, {outdir / 'reproduction.md'} and the plots repro_*.png")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 2:
        sys.exit(__doc__)
    main(args[0], Path(args[1]), "--ib-only" in sys.argv)
