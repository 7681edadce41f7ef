#!/usr/bin/env python3
"""PNG plots of one `rbcflow run` folder: time series and velocity profile."""
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_csv(path: Path) -> dict:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def main(folder: Path) -> None:
    summary = json.loads((folder / "summary.json").read_text())
    ts = read_csv(folder / "timeseries.csv")
    t_ms = [t * 1e3 for t in ts["t_s"]]

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t_ms, ts["u_max_mps"], label="u_max (fluid particles)")
    ax.plot(t_ms, ts["u_mean_mps"], label="u_mean")
    if "u_max_poiseuille_mps" in summary:
        ax.axhline(summary["u_max_poiseuille_mps"], color="k", ls="--", lw=0.8, label="Poiseuille u_max")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("velocity (m/s)")
    ax.set_title(f"{summary.get('case', '')}: {summary['method']}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "timeseries.png", dpi=150)
    plt.close(fig)

    if (folder / "profile.csv").exists():
        pr = read_csv(folder / "profile.csv")
        fig, ax = plt.subplots(figsize=(5, 4))
        for x in sorted(set(pr["x_m"])):
            idx = [i for i, xv in enumerate(pr["x_m"]) if xv == x]
            ys = [pr["y_m"][i] * 1e6 for i in idx]
            ax.plot([pr["u_mps"][i] for i in idx], ys, label=f"SPH, x = {x*1e6:.2f} µm")
            if "u_analytic_mps" in pr:
                ax.plot([pr["u_analytic_mps"][i] for i in idx], ys, "k--", lw=0.8, label="analytic")
        ax.set_xlabel("u (m/s)")
        ax.set_ylabel("y (µm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / "profile.png", dpi=150)
        plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
