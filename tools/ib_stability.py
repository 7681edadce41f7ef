#!/usr/bin/env python3
"""Stability limit of the IB membrane coupling, explicit against semi-implicit
(docs/BENCHMARKS.md): cases/compare_ci.toml at a ladder of time steps, each
run for a fixed number of steps, and whether it completed or was caught.

usage: ib_stability.py RBCFLOW OUTDIR [STEPS]
"""
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def main(rbcflow, outdir, steps):
    ladders = {"explicit": [1e-9, 2e-9, 4e-9, 8e-9, 1.6e-8, 3.2e-8],
               "semi-implicit": [1e-7, 1e-6, 2e-6, 4e-6, 8e-6, 1.6e-5]}
    print(f"| coupling | dt (s) | dt / (mu h / (K_l/l0)) | steps | status | message |")
    print("|---|---|---|---|---|---|")
    for coupling, dts in ladders.items():
        for dt in dts:
            out = outdir / f"{coupling}_{dt:g}"
            end_ms = dt * steps * 1e3
            cmd = [rbcflow, "run", str(HERE / "cases" / "compare_ci.toml"), "--method", "ib", "--out", str(out),
                   "--no-plots", "--quiet", "--set", f"ib.coupling={coupling}", "--set", f"ib.time_step={dt} s",
                   "--set", f"time.end={end_ms} ms", "--set", f"time.sample_interval={end_ms / 10} ms",
                   "--set", "output.shape_times=[0]", "--set", f"output.profile_time={end_ms} ms",
                   "--set", "output.fields=false"]
            subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            s = json.loads((out / "summary.json").read_text())
            ratio = dt / s["numerics"]["dt_explicit_scale_s"]
            msg = s.get("message", "")
            print(f"| {coupling} | {dt:g} | {ratio:.3g} | {s['steps']} | {s['status']} | {msg} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], Path(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 200)
