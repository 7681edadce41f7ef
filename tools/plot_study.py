#!/usr/bin/env python3
"""Combined plots of a one-parameter study folder (study.json + one run per value)."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rbc_plotlib import plot_di, read_csv  # noqa: E402




def main(folder: Path) -> None:
    study = json.loads((folder / "study.json").read_text())
    runs = [(v, Path(d)) for v, d in zip(study["values"], study["runs"])]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for value, d in runs:
        if not (d / "timeseries.csv").exists():
            continue
        ts = read_csv(d / "timeseries.csv")
        label = f"{study['parameter']} = {value}"
        plot_di(axes[0], axes[1], ts, label)
        axes[2].plot([t * 1e3 for t in ts["t_s"]], [g * 1e6 for g in ts["gap_m"]], label=label)
    axes[0].set(xlabel="t (ms)", ylabel="DI", title="deformation index")
    axes[1].set(xlabel="centroid x (µm)", ylabel="DI", title="DI against position")
    axes[2].set(xlabel="t (ms)", ylabel="gap (µm)", title="smallest membrane-wall gap")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / "study.png", dpi=150)
    plt.close(fig)

    # The three cells as their centroids pass the middle of the throat.
    fig, ax = plt.subplots(figsize=(7, 4))
    drawn = False
    for value, d in runs:
        th = d / "throat_shape.csv"
        if not th.exists():
            continue
        sh = read_csv(th)
        if not drawn and (d / "channel.csv").exists():
            ch = read_csv(d / "channel.csv")
            xs = [x * 1e6 for x in ch["x_m"]]
            ax.plot(xs, [y * 1e6 for y in ch["y_top_m"]], "k", lw=1)
            ax.plot(xs, [-y * 1e6 for y in ch["y_top_m"]], "k", lw=1)
            drawn = True
        length = read_csv(d / "channel.csv")["x_m"][-1]
        x = sh["x_m"]
        shift = (sum(x) / len(x)) // length * length
        x = [(v - shift) * 1e6 for v in x]
        y = [v * 1e6 for v in sh["y_m"]]
        ax.plot(x + x[:1], y + y[:1], lw=1.2, label=f"{study['parameter']} = {value} (t = {sh['t_s'][0]*1e3:.3f} ms)")
    if drawn:
        ax.set_xlim(min(x) - 6, max(x) + 6)
        ax.set_aspect("equal")
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("y (µm)")
        ax.legend(fontsize=7)
        ax.set_title("shapes in the throat")
        fig.tight_layout()
        fig.savefig(folder / "throat_shapes.png", dpi=150)
    plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
