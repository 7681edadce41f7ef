#!/usr/bin/env python3
"""PNG plots of one `rbcflow run` folder: time series and velocity profile."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from rbc_plotlib import read_csv  # noqa: E402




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

    if "di" in ts:
        plot_cell(folder, summary, ts)
    if (folder / "cells.csv").exists():
        plot_cells(folder, summary)

    if (folder / "profile.csv").exists():
        pr = read_csv(folder / "profile.csv")
        fig, ax = plt.subplots(figsize=(5, 4))
        lines = list(dict.fromkeys(pr["x_m"]))  # in the order written
        names = ["through the cell", "10 µm upstream"] if "di" in ts else ["", ""]
        for n, x in enumerate(lines):
            idx = [i for i, xv in enumerate(pr["x_m"]) if xv == x]
            ys = [pr["y_m"][i] * 1e6 for i in idx]
            name = names[n] if n < len(names) and names[n] else ""
            ax.plot([pr["u_mps"][i] for i in idx], ys, label=f"SPH, x = {x*1e6:.2f} µm {name}".strip())
            if "u_analytic_mps" in pr:
                ax.plot([pr["u_analytic_mps"][i] for i in idx], ys, "k--", lw=0.8, label="analytic")
        ax.set_title(f"velocity profile u(y) at t = {summary.get('profile_time_s', float('nan'))*1e3:.3f} ms", fontsize=9)
        ax.set_xlabel("u (m/s)")
        ax.set_ylabel("y (µm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(folder / "profile.png", dpi=150)
        plt.close(fig)


def plot_cell(folder: Path, summary: dict, ts: dict) -> None:
    t_ms = [t * 1e3 for t in ts["t_s"]]
    cx_um = [x * 1e6 for x in ts["centroid_x_m"]]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    axes[0, 0].plot(t_ms, ts["di"])
    axes[0, 0].set(xlabel="t (ms)", ylabel="DI = l / d", title="deformation index")
    axes[0, 1].plot(cx_um, ts["di"])
    axes[0, 1].set(xlabel="centroid x (µm, unwrapped)", ylabel="DI", title="DI against position")
    axes[1, 0].plot(t_ms, cx_um)
    axes[1, 0].set(xlabel="t (ms)", ylabel="centroid x (µm)", title="centroid")
    axes[1, 1].plot(t_ms, ts["u_cell_mps"])
    axes[1, 1].set(xlabel="t (ms)", ylabel="u_cell (m/s)", title="cell velocity")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{summary.get('case', '')} ({summary['method']})", fontsize=10)
    fig.tight_layout()
    fig.savefig(folder / "cell.png", dpi=150)
    plt.close(fig)

    shapes = folder / "shapes.csv"
    outline = folder / "channel.csv"
    if shapes.exists() and outline.exists():
        ch = read_csv(outline)
        length = ch["x_m"][-1]
        sh = read_csv(shapes)
        times = sorted(set(sh["t_s"]))
        fig, ax = plt.subplots(figsize=(12, 3.6))
        xs = [x * 1e6 for x in ch["x_m"]]
        ax.plot(xs, [y * 1e6 for y in ch["y_top_m"]], "k", lw=1)
        ax.plot(xs, [-y * 1e6 for y in ch["y_top_m"]], "k", lw=1)
        cmap = plt.get_cmap("viridis")
        for n, t in enumerate(times):
            idx = [i for i, tv in enumerate(sh["t_s"]) if tv == t]
            x = [sh["x_m"][i] for i in idx]
            y = [sh["y_m"][i] * 1e6 for i in idx]
            shift = (sum(x) / len(x)) // length * length  # draw in the periodic cell [0, L)
            x = [(v - shift) * 1e6 for v in x]
            colour = cmap(n / max(1, len(times) - 1))
            for image in (-length * 1e6, 0.0, length * 1e6):
                ax.fill([v + image for v in x], y, color=colour, alpha=0.35, lw=0)
                ax.plot([v + image for v in x] + [x[0] + image], y + [y[0]], color=colour, lw=0.8,
                        label=f"{t*1e3:.2f} ms" if image == 0.0 else None)
        ax.set_xlim(0, length * 1e6)
        ax.set_aspect("equal")
        ax.set_xlabel("x (µm)")
        ax.set_ylabel("y (µm)")
        ax.legend(fontsize=7, ncol=6, loc="upper center", bbox_to_anchor=(0.5, -0.25))
        fig.tight_layout()
        fig.savefig(folder / "shapes.png", dpi=150, bbox_inches="tight")
        plt.close(fig)


def last_rings(folder: Path):
    """Every cell's ring of the last membrane snapshot (fields_membrane_*.vtp), or []."""
    files = sorted(folder.glob("fields_membrane_*.vtp"))
    if not files:
        return []
    text = files[-1].read_text()
    pts_block = text.split("<Points>")[1].split("</DataArray>")[0].split(">", 1)[1]
    pts = [tuple(map(float, line.split()[:2])) for line in pts_block.strip().splitlines()]
    offsets = [int(v) for v in text.split('Name="offsets"')[1].split(">", 1)[1].split("<")[0].split()]
    conn = [int(v) for v in text.split('Name="connectivity"')[1].split(">", 1)[1].split("<")[0].split()]
    rings, start = [], 0
    for end in offsets:
        rings.append([pts[i] for i in conn[start:end]])
        start = end
    return rings


def plot_cells(folder: Path, summary: dict) -> None:
    """Several cells: every cell's DI against t and against its centroid x (cells.png),
    and all cells at the last field snapshot (cells_snapshot.png)."""
    tab = read_csv(folder / "cells.csv")
    count = int(max(tab["cell"])) + 1
    fig, (ax_t, ax_x) = plt.subplots(1, 2, figsize=(10, 4))
    for k in range(count):
        rows = [i for i, c in enumerate(tab["cell"]) if int(c) == k]
        t = [tab["t_s"][i] * 1e3 for i in rows]
        x = [tab["centroid_x_m"][i] * 1e6 for i in rows]
        di = [tab["di"][i] for i in rows]
        ax_t.plot(t, di, lw=1, label=f"cell {k}")
        ax_x.plot(x, di, lw=1, label=f"cell {k}")
    ax_t.set_xlabel("t (ms)")
    ax_x.set_xlabel("centroid x (um, unwrapped)")
    for ax in (ax_t, ax_x):
        ax.set_ylabel("DI")
        ax.grid(alpha=0.3)
    ax_t.legend(fontsize=7, ncol=2)
    ax_t.set_title(f"{summary.get('case', '')}: {summary['method']}, {count} cells", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "cells.png", dpi=150)
    plt.close(fig)
    rings = last_rings(folder)
    if not rings or not (folder / "channel.csv").exists():
        return
    wall = read_csv(folder / "channel.csv")
    fig, ax = plt.subplots(figsize=(10, 3))
    xw = [v * 1e6 for v in wall[list(wall.keys())[0]]]
    yw = [v * 1e6 for v in wall[list(wall.keys())[1]]]
    ax.plot(xw, yw, "k", lw=1)
    ax.plot(xw, [-v for v in yw], "k", lw=1)
    for k, ring in enumerate(rings):
        xs = [p[0] * 1e6 for p in ring]
        ys = [p[1] * 1e6 for p in ring]
        ax.fill(xs, ys, alpha=0.5, label=f"cell {k}")
    ax.set_aspect("equal")
    ax.set_xlabel("x (um)")
    ax.set_ylabel("y (um)")
    ax.set_title("all cells at the last field snapshot", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "cells_snapshot.png", dpi=150)
    plt.close(fig)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
