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


def di_t_split(ts: dict, ref: dict):
    """DI(t) - DI_ref(t) split, at each of ts's samples whose centroid lies within the reference's range, into
    timing = DI_ref(x(t)) - DI_ref(t) (the reference's own shape where this run's cell is) and
    shape = DI(t) - DI_ref(x(t)) (this run's shape at that place): (RMS of the sum, RMS of timing, RMS of shape,
    their correlation). A correlation near -1 means the two cancel in DI(t) (docs/BENCHMARKS.md 9, session 39).
    None when the reference's centroid does not move forward monotonically or no sample is within its range."""
    xr = ref["centroid_x_m"]
    if any(b < a for a, b in zip(xr, xr[1:])):
        return None
    total, timing, shape = [], [], []
    for t, x, di in zip(ts["t_s"], ts["centroid_x_m"], ts["di"]):
        if not xr[0] <= x <= xr[-1]:
            continue
        at_t, at_x = interp(t, ref["t_s"], ref["di"]), interp(x, xr, ref["di"])
        total.append(di - at_t)
        timing.append(at_x - at_t)
        shape.append(di - at_x)
    if not total:
        return None

    def rms(v):
        return math.sqrt(sum(e * e for e in v) / len(v))

    den = rms(timing) * rms(shape)
    cor = sum(a * b for a, b in zip(timing, shape)) / (len(total) * den) if den > 0 else 0.0
    return rms(total), rms(timing), rms(shape), cor


def di_crossings(ts: dict, level: float):
    """Where DI crosses `level` on the way up to its peak and on the way down after it, each as (t, x) by
    linear interpolation between samples, or None where it does not cross."""
    t, x, d = ts["t_s"], ts["centroid_x_m"], ts["di"]
    peak = max(range(len(d)), key=lambda i: d[i])

    def at(i):
        a = (level - d[i]) / (d[i + 1] - d[i])
        return t[i] + a * (t[i + 1] - t[i]), x[i] + a * (x[i + 1] - x[i])

    up = next((at(i) for i in range(peak - 1, -1, -1) if d[i] < level <= d[i + 1]), None)
    down = next((at(i) for i in range(peak, len(d) - 1) if d[i] >= level > d[i + 1]), None)
    return up, down


def plot_di(ax_t, ax_x, ts: dict, label_t: str, label_x: str = None, **style) -> None:
    """DI against time (ms) on ax_t and against centroid x (µm) on ax_x."""
    ax_t.plot([t * 1e3 for t in ts["t_s"]], ts["di"], label=label_t, **style)
    ax_x.plot([x * 1e6 for x in ts["centroid_x_m"]], ts["di"], label=label_x or label_t, **style)
