"""Post-processing from the command line: `rbcflow probe` and `rbcflow plot`."""
import subprocess

import numpy as np
import pytest

import rbcflow


def rbcflow_cli(*args):
    return subprocess.run([rbcflow.executable(), *map(str, args)], capture_output=True, text=True)


def table(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def short_cell_run(cases, tmp_path, method):
    """The CI stenosis case to 0.03 ms with a snapshot at the profile time (the end)."""
    case = rbcflow.Case(cases / "compare_ci.toml",
                        set={"time.end": "0.03 ms", "output.shape_times": '["0.01 ms"]',
                             "output.profile_time": "0.03 ms", "time.field_interval": "0.01 ms",
                             "output.fields": "true"})
    return rbcflow.run(case, method=method, out=tmp_path / method)


def has_ib(cases):
    return "estimate" in rbcflow.Case(cases / "compare_ci.toml").check().get("ib", {})


def test_probe_of_sph_fields_is_the_solvers_own_probe(cases, tmp_path):
    # profile.csv holds u(y) by the solver's probe at the profile time; probing the
    # snapshot of that time at the same points from the files gives the same numbers.
    r = short_cell_run(cases, tmp_path, "sph")
    p = rbcflow_cli("probe", r.path, "--points", r.path / "profile.csv", "--times", "0.03", "--out", tmp_path / "p.csv")
    assert p.returncode == 0, p.stderr
    ref, got = table(r.path / "profile.csv"), table(tmp_path / "p.csv")
    assert len(got) == len(ref) and np.all(got["t_s"] == pytest.approx(3e-5))
    scale = np.abs(ref["u_mps"]).max()
    assert np.max(np.abs(got["u_mps"] - ref["u_mps"])) < 1e-8 * scale  # profile.csv keeps 10 digits
    assert np.max(np.abs(got["v_mps"] - ref["v_mps"])) < 1e-8 * scale
    assert np.all(np.isfinite(got["p_Pa"]))


def test_probe_of_ib_fields_follows_the_finite_element_solution(cases, tmp_path):
    if not has_ib(cases):
        pytest.skip("this build has no IB reference")
    r = short_cell_run(cases, tmp_path, "ib")
    assert r.method == "ib" and r.snapshot_times() == pytest.approx([0, 1e-5, 2e-5, 3e-5])
    f = r.fields(3e-5)  # deal.II's HDF5, annotated by rbcflow
    assert f["nodes"].shape[1] == 2 and f["cells"].shape[1] == 4
    assert f.units == {"nodes": "m", "cells": "1", "velocity": "m/s", "pressure": "Pa"}
    assert f.attributes["method"] == "ib" and f.attributes["rbcflow_version"] == rbcflow.version()
    nodes = r.case["membrane"]["nodes"]
    assert list(r.shapes) == pytest.approx([1e-5]) and next(iter(r.shapes.values())).shape == (nodes, 2)
    p = rbcflow_cli("probe", r.path, "--points", r.path / "profile.csv", "--times", "0.03", "--out", tmp_path / "p.csv")
    assert p.returncode == 0, p.stderr
    ref, got = table(r.path / "profile.csv"), table(tmp_path / "p.csv")
    assert np.all(np.isfinite(got["u_mps"]))  # points on the curved walls included
    scale = np.abs(ref["u_mps"]).max()
    # Bilinear on the output patches against the Q2 solution the solver evaluates.
    err = got["u_mps"] - ref["u_mps"]
    print(f"IB probe vs profile.csv: max {np.abs(err).max() / scale:.3%}, rms {np.sqrt(np.mean(err**2)) / scale:.3%} of u_max")
    assert np.abs(err).max() < 0.02 * scale and np.sqrt(np.mean(err**2)) < 0.006 * scale


def test_probe_on_a_line_at_every_snapshot_and_nan_in_the_walls(cases, tmp_path):
    r = short_cell_run(cases, tmp_path, "sph")
    p = rbcflow_cli("probe", r.path, "--line", "3,-6,3,6,7")
    assert p.returncode == 0, p.stderr
    got = table(r.path / "probe.csv")
    assert sorted(set(got["t_s"])) == pytest.approx(r.snapshot_times())
    inside = np.abs(got["y_m"]) < 4.9e-6
    assert np.all(np.isfinite(got["u_mps"][inside])) and np.all(np.isnan(got["u_mps"][~inside]))


@pytest.mark.parametrize("args, message", [
    (["--line", "1,2,3"], "expected x0,y0,x1,y1,n"),
    (["--line", "1,2,3,4,n"], "is not a number"),
    ([], "give either --line"),
    (["--points", "/nonexistent.csv"], "cannot be read"),
])
def test_probe_refuses_bad_input_naming_it(poiseuille_run, args, message):
    p = rbcflow_cli("probe", poiseuille_run.path, *args)
    assert p.returncode == 2 and message in p.stderr


def test_plot_redraws_a_finished_run_and_refuses_other_folders(poiseuille_run, tmp_path):
    for png in poiseuille_run.path.glob("*.png"):
        png.unlink()
    p = rbcflow_cli("plot", poiseuille_run.path)
    assert p.returncode == 0, p.stderr
    assert (poiseuille_run.path / "timeseries.png").stat().st_size > 10000
    p = rbcflow_cli("plot", tmp_path)
    assert p.returncode == 2 and "not a finished run" in p.stderr
