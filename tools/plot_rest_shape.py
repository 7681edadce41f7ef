#!/usr/bin/env python3
"""Draws rest_shape.csv of a `rbcflow membrane-rest` folder to rest_shape.png."""
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(folder: Path) -> None:
    with open(folder / "rest_shape.csv") as f:
        rows = list(csv.DictReader(f))
    x = [float(r["x_m"]) * 1e6 for r in rows]
    y = [float(r["y_m"]) * 1e6 for r in rows]
    summary = json.loads((folder / "summary.json").read_text())
    fig, ax = plt.subplots(figsize=(4, 5))
    ax.fill(x + x[:1], y + y[:1], color="#c0392b", alpha=0.25)
    ax.plot(x + x[:1], y + y[:1], "-o", color="#c0392b", ms=2, lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    ax.set_title(f"rest shape: DI = {summary['di']:.3f}, area = {summary['area_m2']*1e12:.3f} µm²", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(folder / "rest_shape.png", dpi=150)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
