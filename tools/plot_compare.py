#!/usr/bin/env python3
"""Overlay plots of an SPH and an IB run of one case: DI(t), DI(centroid x),
and both methods' cell shapes at the same times drawn in the channel.

usage: plot_compare.py OUT SPH_RUN IB_RUN   (writes OUT/compare_di.png, OUT/compare_shapes.png)
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rbc_plotlib import plot_di, read_csv  # noqa: E402


def shapes_by_time(path: Path) -> dict:
    s = read_csv(path)
    out: dict = {}
    for t, x, y in zip(s["t_s"], s["x_m"], s["y_m"]):
        out.setdefault(round(t * 1e9), ([], []))
        out[round(t * 1e9)][0].append(x * 1e6)
        out[round(t * 1e9)][1].append(y * 1e6)
    return out


def main(out: Path, sph: Path, ib: Path) -> None:
    runs = [("SPH", sph, "tab:blue"), ("IB", ib, "tab:red")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, d, colour in runs:
        ts = read_csv(d / "timeseries.csv")
        plot_di(axes[0], axes[1], ts, label, color=colour)
    axes[0].set(xlabel="t (ms)", ylabel="DI", title="deformation index")
    axes[1].set(xlabel="centroid x (µm)", ylabel="DI", title="DI against position")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend()
    fig.tight_layout()
    fig.savefig(out / "compare_di.png", dpi=130)
    plt.close(fig)

    ch = read_csv(sph / "channel.csv")
    xs = [x * 1e6 for x in ch["x_m"]]
    ys = [y * 1e6 for y in ch["y_top_m"]]
    a_shapes, b_shapes = shapes_by_time(sph / "shapes.csv"), shapes_by_time(ib / "shapes.csv")
    common = sorted(set(a_shapes) & set(b_shapes))
    length = xs[-1]
    fig, ax = plt.subplots(figsize=(12, 3.4))
    ax.plot(xs, ys, "k-", lw=1)
    ax.plot(xs, [-y for y in ys], "k-", lw=1)
    for i, t in enumerate(common):
        for (label, _, colour), shapes in zip(runs, (a_shapes, b_shapes)):
            x, y = shapes[t]
            shift = length * (min(x) // length)  # draw inside the periodic channel
            ax.plot([v - shift for v in x] + [x[0] - shift], y + [y[0]], color=colour, lw=1,
                    label=label if i == 0 else None)
    ax.set_aspect("equal")
    ax.set(xlabel="x (µm)", ylabel="y (µm)",
           title="cell outlines at " + ", ".join(f"{t * 1e-6:g}" for t in common) + " ms")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "compare_shapes.png", dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]))
