"""tools/rbc_plotlib.py's di_t_split and di_crossings, and tools/di_split.py: a DI(t) error split into
the cell's timing and its shape at each place, and when and where the deformation happens
(docs/BENCHMARKS.md 9, session 39)."""

import os
import subprocess
import sys

import pytest

TOOLS = os.path.join(os.environ["RBC_SOURCE_DIR"], "tools")
sys.path.insert(0, TOOLS)
from rbc_plotlib import di_crossings, di_error, di_t_split  # noqa: E402


def run(speed, di_of, n=101, t_end=2.5e-4):
    """A cell at x = speed t whose DI is di_of(t, x)."""
    t = [t_end * i / (n - 1) for i in range(n)]
    x = [speed * ti for ti in t]
    return {"t_s": t, "centroid_x_m": x, "di": [di_of(ti, xi) for ti, xi in zip(t, x)]}


def bump(s):
    return 0.3 + 0.9 * max(0.0, 1.0 - abs(s - 0.5) / 0.3)  # 0.3, rising to 1.2 at s = 0.5, back down


def test_a_cell_that_lags_with_its_shape_tied_to_the_place_has_only_a_timing_error():
    ref = run(0.10, lambda t, x: bump(x / 2.5e-5))
    slow = run(0.098, lambda t, x: bump(x / 2.5e-5))
    total, timing, shape, _ = di_t_split(slow, ref)
    assert shape == pytest.approx(0.0, abs=1e-12)
    assert timing == pytest.approx(total, rel=1e-12) and total > 1e-2


def test_a_cell_that_lags_with_its_shape_tied_to_the_time_has_two_errors_that_cancel():
    ref = run(0.10, lambda t, x: bump(t / 2.5e-4))
    slow = run(0.098, lambda t, x: bump(t / 2.5e-4))
    total, timing, shape, cor = di_t_split(slow, ref)
    assert total == pytest.approx(0.0, abs=1e-12)
    assert timing > 1e-2 and shape == pytest.approx(timing, rel=1e-9)
    assert cor == pytest.approx(-1.0, abs=1e-9)


def test_a_shape_offset_alone_is_all_shape():
    ref = run(0.10, lambda t, x: bump(x / 2.5e-5))
    off = run(0.10, lambda t, x: bump(x / 2.5e-5) + 0.01)
    total, timing, shape, _ = di_t_split(off, ref)
    assert timing == pytest.approx(0.0, abs=1e-12)
    assert shape == pytest.approx(0.01, rel=1e-9) and total == pytest.approx(di_error(off, ref)[0], rel=1e-12)


def test_a_reference_that_moves_back_has_no_split():
    ref = run(0.10, lambda t, x: bump(x / 2.5e-5))
    ref["centroid_x_m"][10] = ref["centroid_x_m"][5]
    assert di_t_split(run(0.10, lambda t, x: 1.0), ref) is None


def test_the_crossings_around_the_peak():
    ts = run(0.10, lambda t, x: bump(t / 2.5e-4))
    up, down = di_crossings(ts, 0.75)  # 0.3 + 0.9 (1 - |s - 0.5| / 0.3) = 0.75 at s = 0.35 and 0.65
    assert up[0] == pytest.approx(0.35 * 2.5e-4, rel=1e-9) and up[1] == pytest.approx(0.10 * up[0], rel=1e-9)
    assert down[0] == pytest.approx(0.65 * 2.5e-4, rel=1e-9)
    assert di_crossings(ts, 1.5) == (None, None)


def test_the_script_prints_the_split_and_names_a_missing_run(tmp_path):
    def write(folder, ts):
        folder.mkdir()
        with open(folder / "timeseries.csv", "w") as f:
            f.write("t_s,centroid_x_m,di\n")
            for row in zip(ts["t_s"], ts["centroid_x_m"], ts["di"]):
                f.write(",".join(repr(v) for v in row) + "\n")

    write(tmp_path / "ref", run(0.10, lambda t, x: bump(t / 2.5e-4)))
    write(tmp_path / "slow", run(0.098, lambda t, x: bump(t / 2.5e-4)))
    script = os.path.join(TOOLS, "di_split.py")
    out = subprocess.run([sys.executable, script, str(tmp_path / "ref"), str(tmp_path / "slow"), "--level", "0.75"],
                         capture_output=True, text=True, check=True).stdout
    row = next(line for line in out.splitlines() if line.startswith("| slow "))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[1]) == pytest.approx(0.0, abs=1e-4) and float(cells[4]) == pytest.approx(-1.0, abs=1e-2)
    assert float(cells[8]) == pytest.approx(0.30 * 2.5e-4 * 1e6, rel=1e-3)  # above 0.75 from s = 0.35 to 0.65
    bad = subprocess.run([sys.executable, script, str(tmp_path / "ref"), str(tmp_path / "none")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "none" in bad.stderr
