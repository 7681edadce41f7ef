"""tools/rbc_plotlib.py's di_x_error: the DI(x) difference of two runs over
their centroids' common range, the measure that leaves the cell's timing out
(docs/BENCHMARKS.md 9)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.environ["RBC_SOURCE_DIR"], "tools"))
from rbc_plotlib import di_error, di_x_error  # noqa: E402


def run(speed, shape=lambda x: 1.0 + 1e4 * x, n=51, t_end=2.5e-4):
    """A cell at x = speed t whose DI is a function of its place alone."""
    t = [t_end * i / (n - 1) for i in range(n)]
    x = [speed * ti for ti in t]
    return {"t_s": t, "centroid_x_m": x, "di": [shape(xi) for xi in x]}


def test_a_cell_that_only_lags_has_its_shape_at_each_place():
    fast, slow = run(0.10), run(0.098)  # 2 % slower, the same DI at every x
    rms_x, max_x = di_x_error(slow, fast)
    assert rms_x == pytest.approx(0.0, abs=1e-12) and max_x == pytest.approx(0.0, abs=1e-12)
    rms_t, _ = di_error(slow, fast)
    assert rms_t > 1e-3  # in time the lag shows


def test_a_shape_error_shows_in_both():
    ref, off = run(0.10), run(0.10, shape=lambda x: 1.01 + 1e4 * x)
    assert di_x_error(off, ref)[0] == pytest.approx(0.01, rel=1e-9)
    assert di_error(off, ref)[0] == pytest.approx(0.01, rel=1e-9)


def test_a_centroid_that_moves_back_has_no_di_of_x():
    back = run(0.10)
    back["centroid_x_m"][10] = back["centroid_x_m"][5]
    assert di_x_error(back, run(0.10)) is None
