"""tools/membrane_leak.py: the flux through a cell's centroid line that
crosses its membrane. Checked on made-up runs whose answer is known: a
watertight cell translating with the plasma leaks nothing, a cell at rest in a
uniform stream lets it all through, and runs it cannot read are refused."""

import json
import os
import subprocess
import sys

import h5py

SOURCE = os.environ["RBC_SOURCE_DIR"]
TOOL = os.path.join(SOURCE, "tools", "membrane_leak.py")


def make_run(path, u_fluid, u_cell, t_end=4e-4, t_profile=4e-4, cells_csv=False, shift=0.0):
    """A square membrane of side 2 um centred at x = 10 um in a 6 um channel,
    the profile through x = 10 um carrying u_fluid everywhere."""
    path.mkdir()
    h = 1e-6
    ring = [(9e-6 + 2e-6 * k / 10, -h) for k in range(10)] + [(11e-6, -h + 2e-6 * k / 10) for k in range(10)] + \
        [(11e-6 - 2e-6 * k / 10, h) for k in range(10)] + [(9e-6, h - 2e-6 * k / 10) for k in range(10)]
    with h5py.File(path / "checkpoint.h5", "w") as f:
        f["reals/membrane"] = [c for p in ring for c in (p[0] + shift, p[1])]
        f["scalars/time"] = [t_end]
    ys = [-3e-6 + 6e-6 * i / 100 for i in range(101)]
    with open(path / "profile.csv", "w") as f:
        f.write("x_m,y_m,u_mps,v_mps\n")
        for y in ys:
            f.write(f"1e-05,{y!r},{u_fluid!r},0\n")
    (path / "summary.json").write_text(json.dumps(
        {"cell": {"u_cell_mps": u_cell}, "profile_time_s": t_profile, "t_end_s": t_end}))
    (path / "case.used.toml").write_text('[geometry]\nlength = "20 um"\n')
    if cells_csv:
        (path / "cells.csv").write_text("t_s,cell\n")
    return path


def run(*dirs):
    return subprocess.run([sys.executable, TOOL] + [str(d) for d in dirs], capture_output=True, text=True)


def row(out):
    cols = [c.strip() for c in out.strip().splitlines()[-1].split("|")]
    return {"flux": float(cols[6]), "inside": float(cols[7]), "leak": float(cols[9])}


def test_a_translating_cell_leaks_nothing_and_one_at_rest_lets_the_stream_through(tmp_path):
    moving = run(make_run(tmp_path / "moving", 0.01, 0.01))
    assert moving.returncode == 0, moving.stderr
    m = row(moving.stdout)
    # 10 mm/s over the 6 um channel: 60 um^2/ms; over the 2 um chord: 20.
    assert abs(m["flux"] - 60.0) < 1e-3 and abs(m["inside"] - 20.0) < 1e-3
    assert abs(m["leak"]) < 1e-3  # the table's three decimals
    still = row(run(make_run(tmp_path / "still", 0.01, 0.0)).stdout)
    assert abs(still["leak"] - 20.0) < 1e-3 and abs(still["inside"] - 20.0) < 1e-3
    # A cell that has gone once round the 20 um period: the profile's x is wrapped, the nodes are not.
    wrapped = row(run(make_run(tmp_path / "wrapped", 0.01, 0.0, shift=20e-6)).stdout)
    assert abs(wrapped["leak"] - 20.0) < 1e-3


def test_what_it_cannot_read_is_refused_with_the_key_to_set(tmp_path):
    early = run(make_run(tmp_path / "early", 0.01, 0.0, t_profile=1e-4))
    assert early.returncode == 2 and "output.profile_time" in early.stderr, early.stderr
    several = run(make_run(tmp_path / "several", 0.01, 0.0, cells_csv=True))
    assert several.returncode == 2 and "several cells" in several.stderr, several.stderr
    missing = run(tmp_path / "nothing")
    assert missing.returncode == 2 and "profile.csv" in missing.stderr, missing.stderr
