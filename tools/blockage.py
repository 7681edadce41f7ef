#!/usr/bin/env python3
"""The blockage trend (issue #16, item 1; docs/STABILITY.md "The stiff cell"):
the cell from x0 = 14 um into study B's stenosis at bending stiffnesses from
healthy to far stiffer, and at throats down to narrower than the cell can
pass, by both methods.

usage: blockage.py RBCFLOW OUTDIR [--methods ib,sph] [--kb 5e-9,...] [--throats 5.72,3]
                   [--end-ms 0.4] [--sph-c0-max 60]

Each run is `rbcflow run cases/stenosis_35um_throat.toml` with
membrane.kb, geometry.throat_height and time.end set. An SPH run that ends on
the compressibility stop (the jam's pressure beyond what the sound speed
carries) is run again at the sound speed the stop names, up to --sph-c0-max;
both attempts are listed. A run whose summary.json says completed is not run
again. Prints a markdown table and writes OUTDIR/blockage.csv: per run the
outcome, peak DI, smallest membrane-wall gap, when the centroid reaches the
throat's middle (x = 19.9 um; "-" if it does not), where the centroid is at the
end, and the cell's and the plasma's mean speeds over the run's last tenth
("stopped": the cell's below 5 % of the plasma's largest mean speed in the
run).
"""
import argparse
import csv
import json
import re
import subprocess
from pathlib import Path

from rbc_plotlib import read_csv

HERE = Path(__file__).resolve().parent.parent
CASE = HERE / "cases" / "stenosis_35um_throat.toml"
THROAT_X = 19.9e-6  # the middle of study B's stenosis (14.5 to 25.3 um)


def run(rbcflow, out, method, sets):
    summary = out / "summary.json"
    if summary.exists() and json.loads(summary.read_text()).get("status") == "completed":
        return json.loads(summary.read_text())
    cmd = [rbcflow, "run", str(CASE), "--method", method, "--out", str(out), "--quiet", "--force", "--no-plots"]
    for s in sets:
        cmd += ["--set", s]
    print("running:", " ".join(cmd[1:]), flush=True)
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if summary.exists():
        s = json.loads(summary.read_text())
        s.setdefault("message", r.stderr.strip())
        return s
    return {"status": f"refused (exit {r.returncode})", "message": r.stderr.strip()}


def metrics(out, summary):
    ts = read_csv(out / "timeseries.csv") if (out / "timeseries.csv").exists() else {}
    m = {"status": summary.get("status", "?"), "wall_s": summary.get("wall_time_s", float("nan"))}
    if not ts:
        return m
    t, x, di, gap = ts["t_s"], ts["centroid_x_m"], ts["di"], ts["gap_m"]
    m["peak_di"] = max(di)
    m["min_gap_um"] = 1e6 * min(gap)
    m["t_throat_ms"] = next((1e3 * t[i] for i in range(len(t)) if x[i] >= THROAT_X), None)
    m["x_end_um"] = 1e6 * x[-1]
    m["t_end_ms"] = 1e3 * t[-1]
    m.update(end_speeds(t, ts["u_cell_mps"], ts["u_mean_mps"]))
    return m


def end_speeds(t, u_cell, u_mean):
    """The cell's and the plasma's mean speed over the run's last tenth (m/s),
    and whether the cell is stopped: its speed there below 5 % of the largest
    plasma mean speed of the run. (A plugged channel's plasma slows down too,
    so the ratio of the two speeds at the end would be a ratio of two numbers
    near zero.)"""
    if not t:
        return {}
    last = [i for i in range(len(t)) if t[i] >= 0.9 * t[-1]]
    uc = sum(u_cell[i] for i in last) / len(last)
    um = sum(u_mean[i] for i in last) / len(last)
    peak = max(u_mean)
    return {"u_cell_end_mps": uc, "u_mean_end_mps": um, "u_mean_peak_mps": peak,
            "stopped": peak > 0.0 and abs(uc) < 0.05 * peak}


def needed_c0(message):
    """The sound speed the compressibility stop names, m/s, or None."""
    g = re.search(r'sph\.sound_speed = \\?"([0-9.eE+-]+) m/s\\?"', message or "")
    return float(g.group(1)) if g else None


def main():
    ap = argparse.ArgumentParser(description="the blockage trend, both methods")
    ap.add_argument("rbcflow")
    ap.add_argument("outdir")
    ap.add_argument("--methods", default="ib,sph")
    ap.add_argument("--kb", default="5e-9,1.5e-8,5e-8,1.5e-7,5e-7")
    ap.add_argument("--throats", default="5.72,3")
    ap.add_argument("--end-ms", type=float, default=0.4)
    ap.add_argument("--sph-c0-max", type=float, default=60.0)
    a = ap.parse_args()
    outdir = Path(a.outdir)
    rows = []
    for throat in a.throats.split(","):
        for kb in a.kb.split(","):
            for method in a.methods.split(","):
                sets = [f"membrane.kb={kb} J/m", f"geometry.throat_height={throat} um", f"time.end={a.end_ms} ms",
                        "output.fields=false"]
                name = f"{method}_kb{kb}_h{throat}"
                attempts = [(name, sets, "default")]
                while attempts:
                    label, s, c0 = attempts.pop(0)
                    summary = run(a.rbcflow, outdir / label, method, s)
                    m = metrics(outdir / label, summary)
                    m.update(method=method, kb=kb, throat=throat, c0=c0, message=summary.get("message", ""))
                    rows.append(m)
                    c = needed_c0(m["message"]) if method == "sph" and m["status"] != "completed" else None
                    if c is not None and c <= a.sph_c0_max:
                        c = max(c, 1.0)
                        attempts.append((f"{name}_c{c:g}", sets + [f"sph.sound_speed={c:g} m/s"], f"{c:g} m/s"))
    outdir.mkdir(parents=True, exist_ok=True)
    keys = ["method", "kb", "throat", "c0", "status", "peak_di", "min_gap_um", "t_throat_ms", "x_end_um", "t_end_ms",
            "u_cell_end_mps", "u_mean_end_mps", "u_mean_peak_mps", "stopped", "wall_s", "message"]
    with open(outdir / "blockage.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)

    def f(v, fmt):
        return "-" if v is None or v != v else format(v, fmt)

    print("\n| throat um | K_b J/m | method | c0 | outcome | peak DI | smallest gap um | t at throat ms | "
          "centroid x at end um | t end ms | cell / plasma mean speed, last tenth (mm/s) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for m in rows:
        speeds = "-"
        if "u_cell_end_mps" in m:
            speeds = f"{1e3 * m['u_cell_end_mps']:.2f} / {1e3 * m['u_mean_end_mps']:.2f}"
            speeds += " (stopped)" if m["stopped"] else ""
        print(f"| {m['throat']} | {m['kb']} | {m['method']} | {m['c0']} | {m['status']} | {f(m.get('peak_di'), '.3f')} | "
              f"{f(m.get('min_gap_um'), '.3f')} | {f(m.get('t_throat_ms'), '.3f')} | {f(m.get('x_end_um'), '.2f')} | "
              f"{f(m.get('t_end_ms'), '.3f')} | {speeds} | {f(m['wall_s'], '.0f')} |")


if __name__ == "__main__":
    main()
