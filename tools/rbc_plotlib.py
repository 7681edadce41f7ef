"""Helpers shared by the plotting scripts of rbcflow run folders."""
import csv
import math
from pathlib import Path


def read_csv(path: Path) -> dict:
    """A numeric CSV with a header row as {column: [values]}."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def interp(t, ts, ys):
    """Linear interpolation of (ts, ys) at t (ts increasing), clamped at the ends."""
    if t <= ts[0]:
        return ys[0]
    for i in range(1, len(ts)):
        if ts[i] >= t:
            a = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
            return ys[i - 1] + a * (ys[i] - ys[i - 1])
    return ys[-1]


def di_error(ts: dict, ref: dict):
    """(RMS, max |.|) of DI(t) - DI_ref(t) over ts's samples, the reference interpolated linearly in time."""
    err = [di - interp(t, ref["t_s"], ref["di"]) for t, di in zip(ts["t_s"], ts["di"])]
    return math.sqrt(sum(e * e for e in err) / len(err)), max(abs(e) for e in err)


def di_x_error(ts: dict, ref: dict):
    """(RMS, max |.|) of DI(x) - DI_ref(x) over 401 points of the two centroids' common x range, as
    `rbcflow compare`'s di_of_x_rms_difference; None when a centroid does not move forward monotonically."""
    xa, xb = ts["centroid_x_m"], ref["centroid_x_m"]
    if any(b < a for a, b in zip(xa, xa[1:])) or any(b < a for a, b in zip(xb, xb[1:])):
        return None
    lo, hi = max(xa[0], xb[0]), min(xa[-1], xb[-1])
    if hi <= lo:
        return None
    err = [interp(x, xa, ts["di"]) - interp(x, xb, ref["di"]) for x in (lo + (hi - lo) * k / 400.0 for k in range(401))]
    return math.sqrt(sum(e * e for e in err) / len(err)), max(abs(e) for e in err)


def plot_di(ax_t, ax_x, ts: dict, label_t: str, label_x: str = None, **style) -> None:
    """DI against time (ms) on ax_t and against centroid x (µm) on ax_x."""
    ax_t.plot([t * 1e3 for t in ts["t_s"]], ts["di"], label=label_t, **style)
    ax_x.plot([x * 1e6 for x in ts["centroid_x_m"]], ts["di"], label=label_x or label_t, **style)
