#!/usr/bin/env python3
"""Table and plot of a resolution study: DI(t) of each spacing against the finest."""
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rbc_plotlib import di_error, plot_di, read_csv  # noqa: E402


def main(folder: Path, spacings: list) -> None:
    runs = []
    for dx in spacings:
        d = folder / f"dx_{dx}um"
        ts = read_csv(d / "timeseries.csv")
        sm = json.loads((d / "summary.json").read_text())
        runs.append((float(dx), ts, sm))
    runs.sort(key=lambda r: -r[0])
    ref_dx, ref, _ = runs[-1]
    rows = []
    for dx, ts, sm in runs:
        i_peak = max(range(len(ts["di"])), key=lambda i: ts["di"][i])
        rms, err_max = di_error(ts, ref)
        rows.append({"dx_um": dx, "particles": sm["particles"], "steps": sm["steps"], "wall_time_s": sm["wall_time_s"],
                     "peak_di": ts["di"][i_peak], "t_peak_ms": ts["t_s"][i_peak] * 1e3,
                     "di_end": ts["di"][-1], "rms_di_vs_finest": rms, "max_di_vs_finest": err_max,
                     "status": sm["status"]})
    hdr = ["dx_um", "particles", "steps", "wall_time_s", "peak_di", "t_peak_ms", "di_end", "rms_di_vs_finest",
           "max_di_vs_finest", "status"]
    with open(folder / "resolution.csv", "w") as f:
        w = csv.DictWriter(f, fieldnames=hdr)
        w.writeheader()
        w.writerows(rows)
    print("| " + " | ".join(hdr) + " |")
    print("|" + "---|" * len(hdr))
    for r in rows:
        print("| " + " | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in hdr) + " |")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for dx, ts, sm in runs:
        plot_di(axes[0], axes[1], ts, f"dx = {dx} µm ({sm['wall_time_s']:.0f} s)", f"dx = {dx} µm")
    axes[0].set(xlabel="t (ms)", ylabel="DI", title="DI(t) under refinement")
    axes[1].set(xlabel="centroid x (µm)", ylabel="DI", title="DI(x) under refinement")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "resolution.png", dpi=150)


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2:])
