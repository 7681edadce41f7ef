"""The Python package: reading runs and studies, checking and running cases,
stepping SPH in-process with numpy views, and the membrane library."""
import shutil
import tomllib

import numpy as np
import pytest

import rbcflow


# ---- reading ------------------------------------------------------------------------------

def test_a_run_loads_with_its_summary_case_timeseries_and_fields(poiseuille_run):
    r = poiseuille_run
    assert isinstance(r, rbcflow.Run)
    assert r.complete and r.summary["status"] == "completed"
    assert r.method == "sph"
    assert r.summary["rbcflow_version"] == rbcflow.version()
    assert r.case["case"]["name"] == "poiseuille"
    ts = r.timeseries
    for column in ("t_s", "dt_s", "u_max_mps", "u_mean_mps", "kinetic_energy"):
        assert column in ts and ts[column].dtype == float
    assert len(ts["t_s"]) >= 2 and np.all(np.diff(ts["t_s"]) > 0)
    assert ts["u_max_mps"][-1] == pytest.approx(r.summary["u_max_mps"], rel=1e-6)
    times = r.snapshot_times()
    assert times == pytest.approx([0.0, 2.5e-6, 5e-6])
    f = r.fields(2.4e-6)  # the nearest snapshot
    assert f.time == pytest.approx(2.5e-6)
    n = f["position"].shape[0]
    assert f["position"].shape == (n, 3) and f["velocity"].shape == (n, 3)
    assert n == r.summary["particles"] + r.summary["wall_particles"]  # fluid particles, then walls
    assert np.count_nonzero(f["kind"] == 3) == r.summary["wall_particles"]
    assert f.attributes["rbcflow_version"] == rbcflow.version()
    assert f.attributes["method"] == "sph"
    assert tomllib.loads(f.attributes["case"]) == r.case  # the parameters used, in the file itself
    assert f.units == {"position": "m", "vertices": "1", "velocity": "m/s", "ghost_velocity": "m/s",
                       "pressure": "Pa", "density": "kg/m^3", "kind": "1", "id": "1"}
    assert r.shapes == {} and r.cells is None  # no cell in this case


def test_a_folder_that_is_not_a_run_is_refused_with_its_path(tmp_path):
    with pytest.raises(rbcflow.Error, match="neither a run folder"):
        rbcflow.load(tmp_path)
    with pytest.raises(rbcflow.Error, match="no such folder"):
        rbcflow.load(tmp_path / "missing")


def test_a_killed_run_still_loads_what_it_wrote(poiseuille_run, tmp_path):
    copy = tmp_path / "killed"
    shutil.copytree(poiseuille_run.path, copy)
    (copy / "summary.json").unlink()  # summary.json is written last
    r = rbcflow.load(copy)
    assert not r.complete and r.summary == {}
    assert len(r.timeseries["t_s"]) == len(poiseuille_run.timeseries["t_s"])


def test_a_study_folder_gives_one_run_per_value(cases, tmp_path):
    text = (cases / "poiseuille.toml").read_text()
    study = tmp_path / "study.toml"
    study.write_text(text + '\n[study]\nparameter = "driving.pressure_gradient"\nvalues = ["1e7 Pa/m", "2e7 Pa/m"]\n')
    # The explicit scheme: its step (the viscous bound) does not depend on G, so the
    # two runs take the same steps and the start-up is linear in G to rounding.
    s = rbcflow.run(rbcflow.Case(study, set={"time.end": "0.002 ms", "sph.time_integration": "explicit"}),
                    out=tmp_path / "out")
    assert isinstance(s, rbcflow.Study)
    assert s.parameter == "driving.pressure_gradient" and len(s) == 2
    u1, u2 = (run.timeseries["u_max_mps"][-1] for run in s)
    assert u2 == pytest.approx(2 * u1, rel=1e-6)  # Stokes start-up: linear in G
    assert s["2e7 Pa/m"].path == s[1].path


# ---- checking and running --------------------------------------------------------------

def test_check_gives_the_numbers_the_command_line_prints(cases):
    c = rbcflow.Case(cases / "stenosis_45um.toml", set={"membrane.kb": "5e-9 J/m"})
    n = c.check()
    assert n["case"] == "stenosis_45um"
    assert n["cell"]["kb_J_per_m"] == pytest.approx(5e-9)
    assert n["geometry"]["throat_height_m"] == pytest.approx(5.72e-6, rel=1e-3)
    assert n["flow"]["u_max_poiseuille_mps"] == pytest.approx(0.12005, rel=1e-4)
    assert n["sph"]["spacing_m"] == pytest.approx(0.2e-6)
    assert n["sph"]["estimate"]["unknowns"] > 1e4 and n["sph"]["within_budget"]


def test_bad_input_raises_a_case_error_naming_the_key(cases, tmp_path):
    with pytest.raises(rbcflow.CaseError) as e:
        rbcflow.Case(cases / "stenosis_45um.toml", set={"membrane.kb": "-1 J/m"}).check()
    assert e.value.key == "membrane.kb"
    assert "membrane.kb" in e.value.message
    with pytest.raises(rbcflow.CaseError) as e:
        rbcflow.run(rbcflow.Case(cases / "poiseuille.toml", set={"time.end": "soon"}), out=tmp_path / "x")
    assert e.value.key == "time.end"
    assert not (tmp_path / "x" / "summary.json").exists()


# ---- in-process: SPH and the membrane ---------------------------------------------------

def test_simulation_steps_in_python_and_matches_the_command_line_run(cases, poiseuille_run):
    sim = rbcflow.Simulation(rbcflow.Case(cases / "poiseuille.toml"))
    n = sim.moving_count + sim.wall_count
    x = sim.x
    assert x.shape == (n,) and not x.flags.writeable and not x.flags.owndata
    # The run driver lands on every output time (samples, snapshots, the profile, the end), each
    # interval's times summed as it sums them (the implicit scheme's variable BDF2 step carries a
    # one-ulp difference in a landing time into the results): so does this.
    r = poiseuille_run

    def ms(text):
        number, unit = text.split()
        assert unit == "ms"
        return float(number + "e-3")  # the reader's decimal shift: the double nearest the decimal

    def every(interval, end):
        t, out = interval, []
        while t < end * (1 + 1e-9):
            out.append(t)
            t += interval
        return out

    end = ms(r.case["time"]["end"])
    targets = (set(every(ms(r.case["time"]["sample_interval"]), end)) | set(every(ms(r.case["time"]["field_interval"]), end))
               | {r.summary["profile_time_s"], end})
    for t in sorted(targets):
        sim.advance_to(t)
    assert sim.time == pytest.approx(5e-6, rel=1e-12)
    assert sim.steps == poiseuille_run.summary["steps"]
    assert np.shares_memory(x, sim.x)  # the same buffer, no copy
    assert sim.diagnostics()["u_max_mps"] == poiseuille_run.summary["u_max_mps"]  # the same run, bit for bit
    assert sim.check() is None
    kinds = np.bincount(sim.kind, minlength=4)
    assert kinds[0] == sim.moving_count and kinds[3] == sim.wall_count
    assert sorted(sim.id) == list(range(n))


def test_simulation_reports_bad_input_as_a_case_error(cases):
    with pytest.raises(rbcflow.CaseError) as e:
        rbcflow.Simulation(rbcflow.Case(cases / "poiseuille.toml", set={"sph.spacing": "-1 um"}))
    assert e.value.key == "sph.spacing" and e.value.file == "command line (--set sph.spacing=-1 um)"
    assert "must be > 0" in e.value.message


def test_membrane_rest_shape_energy_and_exact_forces(cases):
    case = rbcflow.Case(cases / "stenosis_45um.toml")
    rest = rbcflow.membrane.rest_shape(case)
    assert rest["converged"]
    m = rbcflow.membrane.metrics(rest["nodes"])
    assert m["di"] == pytest.approx(0.2817, abs=1e-4)  # what `rbcflow membrane-rest` reports
    p = rbcflow.membrane.parameters(case)
    assert m["area_m2"] == pytest.approx(p.area_target, rel=1e-3)
    # Forces are -dE/dx: central differences of the energy on a perturbed shape.
    rng = np.random.default_rng(1)
    x = rest["nodes"] + 0.02e-6 * rng.standard_normal(rest["nodes"].shape)
    f, energies = rbcflow.membrane.forces(x, case)
    e = rbcflow.membrane.energy(x, case)
    assert e == pytest.approx(sum(energies.values()), rel=1e-12)
    h = 1e-12
    for i in (0, 17, 60):
        for k in (0, 1):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += h
            xm[i, k] -= h
            fd = -(rbcflow.membrane.energy(xp, case) - rbcflow.membrane.energy(xm, case)) / (2 * h)
            assert fd == pytest.approx(f[i, k], rel=1e-5, abs=1e-9 * np.abs(f).max())


# ---- the worked example (docs/examples/di_against_x.py) ---------------------------------

def test_the_worked_example_plots_di_against_x(cases, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    case = rbcflow.Case(cases / "stenosis_45um.toml",
                        set={"time.end": "0.004 ms", "time.sample_interval": "0.001 ms",
                             "output.shape_times": '["0.002 ms"]', "output.profile_time": "0.004 ms",
                             "output.fields": "false"})
    run = rbcflow.run(case, out=tmp_path / "A")
    example = Path(__file__).resolve().parents[2] / "docs" / "examples" / "di_against_x.py"
    png = tmp_path / "di_x.png"
    p = subprocess.run([sys.executable, str(example), str(run.path), str(png)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert f"peak DI {run.timeseries['di'].max():.4f}" in p.stdout
    assert png.stat().st_size > 10000
