#!/usr/bin/env python3
"""Distance of runs' DI(t) from a reference run (docs/BENCHMARKS.md §14).

usage: di_distance.py REF_RUN_DIR RUN_DIR [RUN_DIR ...]

For each run: peak DI and its difference from the reference's in per cent,
RMS and max of DI(t) - DI_ref(t) over the run's samples (the reference
interpolated linearly in time), the largest area drift |A/A(0) - 1|, steps
and wall time from summary.json.
"""
import json
import sys
from pathlib import Path

from rbc_plotlib import di_error, read_csv


def main(ref_dir: Path, runs: list) -> None:
    ref = read_csv(ref_dir / "timeseries.csv")
    ref_peak = max(ref["di"])
    print(f"reference {ref_dir}: peak DI {ref_peak:.4f}")
    for d in runs:
        ts = read_csv(d / "timeseries.csv")
        s = json.loads((d / "summary.json").read_text())
        rms, err_max = di_error(ts, ref)
        drift = 100.0 * max(abs(a / ts["area_m2"][0] - 1.0) for a in ts["area_m2"])
        peak = max(ts["di"])
        print(f"{d.name:32s} peak {peak:.4f} ({100.0 * (peak / ref_peak - 1.0):+.2f} %)  DI(t) RMS {rms:.4f} "
              f"max {err_max:.4f}  area drift {drift:.4f} %  steps {s.get('steps')}  "
              f"wall {s.get('wall_time_s', 0.0):.1f} s")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), [Path(a) for a in sys.argv[2:]])
