"""tools/blockage.py's "stopped": the cell's mean speed over the run's last
tenth against the plasma's largest mean speed of the run, not against the
plasma's speed at the end, which a plug slows down as well."""

import os
import sys

sys.path.insert(0, os.path.join(os.environ["RBC_SOURCE_DIR"], "tools"))
import blockage  # noqa: E402


def series(u_cell_end, u_mean_end, n=100):
    """0.4 ms sampled n times: plasma at 50 mm/s until 0.1 ms, then the end speeds."""
    t = [0.4e-3 * i / (n - 1) for i in range(n)]
    u_mean = [0.05 if ti < 0.1e-3 else u_mean_end for ti in t]
    u_cell = [0.05 if ti < 0.1e-3 else u_cell_end for ti in t]
    return t, u_cell, u_mean


def test_a_plugged_cell_is_stopped_though_the_plasma_slows_with_it():
    # IB's plugged K_b = 1.5e-7 cell in the 3 um throat: 0.12 / 1.25 mm/s.
    # The ratio, 0.096, is above 5 %, but the cell moves at 0.24 % of the flow.
    m = blockage.end_speeds(*series(0.12e-3, 1.25e-3))
    assert m["stopped"]
    assert abs(m["u_cell_end_mps"] - 0.12e-3) < 1e-12
    assert abs(m["u_mean_end_mps"] - 1.25e-3) < 1e-12
    assert m["u_mean_peak_mps"] == 0.05


def test_a_cell_that_creeps_back_is_stopped_and_one_that_passes_is_not():
    assert blockage.end_speeds(*series(-0.36e-3, 0.17e-3))["stopped"]
    assert not blockage.end_speeds(*series(33.7e-3, 29.7e-3))["stopped"]
    # 5 % of the peak is the line: 2.6 mm/s moves, 2.4 mm/s is stopped.
    assert not blockage.end_speeds(*series(2.6e-3, 2.9e-3))["stopped"]
    assert blockage.end_speeds(*series(2.4e-3, 2.9e-3))["stopped"]


def test_the_means_take_the_last_tenth_only():
    t = [i * 1e-5 for i in range(41)]  # 0 .. 0.4 ms; the last tenth is t >= 0.36 ms: 5 samples
    u_cell = [0.0] * 36 + [1.0, 2.0, 3.0, 4.0, 5.0]
    u_mean = [10.0] * 41
    m = blockage.end_speeds(t, u_cell, u_mean)
    assert abs(m["u_cell_end_mps"] - 3.0) < 1e-12
