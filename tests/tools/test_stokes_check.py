"""tools/stokes_check.py, the third estimate of the plasma flux (issue #15):
it checks itself against Poiseuille, meets IB's converged flux through the CI
case's stenosis, and refuses what it cannot build, naming the key."""

import json
import os
import subprocess
import sys

SOURCE = os.environ["RBC_SOURCE_DIR"]
TOOL = os.path.join(SOURCE, "tools", "stokes_check.py")


def run(args):
    return subprocess.run([sys.executable, TOOL] + args, capture_output=True, text=True)


def test_the_ci_channel_flux_is_ibs_converged_flux(tmp_path):
    out = tmp_path / "stokes.json"
    r = run([os.path.join(SOURCE, "cases", "compare_ci.toml"), "--nx", "394", "--ny", "20", "--levels", "1",
             "--json", str(out)])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "straight channel: flux" in r.stdout  # its own Poiseuille check passed
    u = json.loads(out.read_text())["grids"][0]["u_mean_mps"]
    # IB's flux, converged over refinements 1..4: 0.041768, 0.041784, 0.041783,
    # 0.041784 m/s. Measured here: 0.0417823 (-0.004 %); on 788 x 160,
    # 0.0417842. Bound 0.02 %: the grids' spread and IB's, twice over.
    assert abs(u / 0.041784 - 1.0) < 2e-4, u


def test_a_throat_height_it_cannot_build_is_refused_by_key(tmp_path):
    case = tmp_path / "throat.toml"
    case.write_text('[geometry]\nshape = "stenosis"\nlength = "45 um"\nheight_inlet = "9.8 um"\n'
                    'l1 = "4.9 um"\nl2 = "19.6 um"\nl3 = "0.6 um"\nl4 = "9.7 um"\nthroat_height = "5 um"\n'
                    '[driving]\npressure_gradient = "1e7 Pa/m"\n')
    r = run([str(case)])
    assert r.returncode != 0
    assert "geometry.throat_height" in r.stderr, r.stderr
    bad = tmp_path / "unit.toml"
    bad.write_text('[geometry]\nshape = "straight"\nlength = "10 furlongs"\nheight_inlet = "9.8 um"\n'
                   '[driving]\npressure_gradient = "1e7 Pa/m"\n')
    r = run([str(bad)])
    assert r.returncode != 0
    assert "'length'" in r.stderr and "furlongs" in r.stderr, r.stderr
