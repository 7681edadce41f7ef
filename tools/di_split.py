#!/usr/bin/env python3
"""How a cell's DI(t) error against a reference splits into timing and shape, and when and where its
deformation happens (docs/BENCHMARKS.md 9, session 39).

    /usr/bin/python3 tools/di_split.py REF_RUN RUN [RUN ...] [--level 0.8]

For each run folder (its timeseries.csv) against REF_RUN: the RMS of DI(t) - DI_ref(t), its timing part
(the reference's DI where this run's cell is, less the reference's DI at that time), its shape part
(this run's DI less the reference's at the same place), their correlation, and the times and places at
which DI crosses LEVEL rising to its peak and falling after it."""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rbc_plotlib import di_crossings, di_t_split, read_csv  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reference", type=Path)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--level", type=float, default=0.8, help="the DI whose crossings are timed (default 0.8)")
    a = ap.parse_args(argv)
    try:
        ref = read_csv(a.reference / "timeseries.csv")
        runs = [(r, read_csv(r / "timeseries.csv")) for r in a.runs]
    except (OSError, KeyError) as e:
        print(f"di_split: cannot read a run's timeseries.csv: {e}", file=sys.stderr)
        return 2
    print(f"reference {a.reference}; DI crossings of {a.level}")
    print("| run | DI(t) RMS | timing | shape | correlation | peak DI | rising: t (us), x (um) | falling: t (us), x (um) | time above (us) |")
    print("|---|---|---|---|---|---|---|---|---|")
    def place(c):
        return "—" if c is None else "%.2f, %.3f" % (c[0] * 1e6, c[1] * 1e6)

    for path, ts in [(a.reference, ref)] + runs:
        split = None if path == a.reference else di_t_split(ts, ref)
        up, down = di_crossings(ts, a.level)
        if path == a.reference:
            cells = ["—"] * 4
        elif split is None:
            cells = ["n/a"] * 4
        else:
            cells = ["%.4f" % v for v in split[:3]] + ["%+.2f" % split[3]]
        above = "%.2f" % ((down[0] - up[0]) * 1e6) if up and down else "—"
        print(f"| {path.name} | " + " | ".join(cells) + f" | {max(ts['di']):.4f} | {place(up)} | {place(down)} | {above} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
