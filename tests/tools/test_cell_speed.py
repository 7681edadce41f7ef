"""tools/cell_speed.py: a cell's speed over a window as Δx/Δt of the samples
nearest its ends, the plasma's mean velocity averaged over the same samples,
and the line speed = U0 - c w fitted over the runs' widths."""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.environ["RBC_SOURCE_DIR"], "tools"))
import cell_speed  # noqa: E402


def write_run(path, u_cell, u_mean, cells=None):
    """A run folder sampled every 0.01 ms to 0.4 ms: the centroid at x0 + u t."""
    path.mkdir()
    ts = [i * 1e-5 for i in range(41)]
    with open(path / "timeseries.csv", "w") as f:
        f.write("t_s,u_mean_mps,centroid_x_m\n")
        for t in ts:
            f.write(f"{t!r},{u_mean(t)!r},{4.9e-6 + u_cell[0] * t!r}\n")
    if cells:
        with open(path / "cells.csv", "w") as f:
            f.write("t_s,cell,centroid_x_m\n")
            for t in ts:
                for c, u in enumerate(u_cell):
                    f.write(f"{t!r},{c},{c * 1e-5 + u * t!r}\n")


def test_the_speed_is_the_centroids_and_the_mean_flow_is_averaged_over_the_window(tmp_path):
    # u_mean 0.07 until 0.2 ms, 0.08 from there: only the window's samples count.
    write_run(tmp_path / "r", [0.1], lambda t: 0.07 if t < 0.2e-3 - 1e-12 else 0.08)
    rows = cell_speed.samples(tmp_path / "r")[0]
    s, m, r = cell_speed.window_speed(rows, 0.2e-3, 0.4e-3)
    assert s == pytest.approx(0.1, rel=1e-12)
    assert m == pytest.approx(0.08, rel=1e-12)
    assert r == pytest.approx(1.25, rel=1e-12)


def test_each_cell_of_a_several_cell_run_has_its_own_speed(tmp_path):
    write_run(tmp_path / "r", [0.1, 0.09], lambda t: 0.07, cells=True)
    got = cell_speed.samples(tmp_path / "r")
    assert cell_speed.window_speed(got[0], 0.2e-3, 0.4e-3)[0] == pytest.approx(0.1, rel=1e-12)
    assert cell_speed.window_speed(got[1], 0.2e-3, 0.4e-3)[0] == pytest.approx(0.09, rel=1e-12)


def test_a_line_through_speeds_first_order_in_the_width_returns_its_limit():
    w = [0.9, 0.6, 0.3]
    u0, c = cell_speed.fit_line(w, [0.1 - 0.004 * x for x in w])
    assert u0 == pytest.approx(0.1, rel=1e-12)
    assert c == pytest.approx(0.004, rel=1e-12)
    with pytest.raises(ValueError):
        cell_speed.fit_line([0.3, 0.3], [0.1, 0.1])


def test_a_window_without_two_samples_is_refused(tmp_path):
    write_run(tmp_path / "r", [0.1], lambda t: 0.07)
    rows = cell_speed.samples(tmp_path / "r")[0]
    with pytest.raises(ValueError, match="no two samples"):
        cell_speed.window_speed(rows, 0.5e-3, 0.6e-3)
