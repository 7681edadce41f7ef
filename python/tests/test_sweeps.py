"""Studies beyond one machine: one value alone (--value, a job array's task),
`rbcflow collect`, and the values spread over MPI ranks by mpirun."""
import filecmp
import os
import shutil
import subprocess

import pytest

import rbcflow

MPI_ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMP_NUM_THREADS="1")


def study_case(cases, tmp_path):
    text = (cases / "poiseuille.toml").read_text()
    path = tmp_path / "study.toml"
    path.write_text(text + '\n[study]\nparameter = "driving.pressure_gradient"\n'
                    'values = ["1e7 Pa/m", "2e7 Pa/m", "3e7 Pa/m"]\n')
    return path


def cli(*args, env=None):
    return subprocess.run([rbcflow.executable(), *map(str, args)], capture_output=True, text=True, env=env or MPI_ENV)


def run_args(case, out, method="sph"):
    return ["run", case, "--set", "time.end=0.002 ms", "--method", method, "--out", out, "--no-plots", "--quiet"]


@pytest.fixture(scope="module")
def serial(cases, tmp_path_factory):
    """The whole study in one process: the reference every other way must equal."""
    tmp = tmp_path_factory.mktemp("serial")
    case = study_case(cases, tmp)
    p = cli(*run_args(case, tmp / "out"))
    assert p.returncode == 0, p.stderr
    return case, rbcflow.load(tmp / "out")


def same_runs(a, b):
    for ra, rb in zip(a, b):
        assert filecmp.cmp(ra.path / "timeseries.csv", rb.path / "timeseries.csv", shallow=False)
        assert ra.path.name == rb.path.name


def test_values_run_alone_then_collected_equal_the_whole_study(serial, tmp_path):
    case, whole = serial
    out = tmp_path / "jobs"
    for k in ("2", "0", "2e7 Pa/m"):  # a job array's tasks, by index or by value, in any order
        p = cli(*run_args(case, out), "--value", k)
        assert p.returncode == 0, p.stderr
    assert not (out / "study.json").exists()
    p = cli("collect", out, "--no-plots")
    assert p.returncode == 0, p.stderr
    s = rbcflow.load(out)
    assert isinstance(s, rbcflow.Study) and s.values == whole.values
    same_runs(s, whole)


def test_collect_names_the_values_still_missing(serial, tmp_path):
    case, _ = serial
    out = tmp_path / "partial"
    assert cli(*run_args(case, out), "--value", "1").returncode == 0
    p = cli("collect", out, "--no-plots")
    assert p.returncode == 1
    assert "1e7 Pa/m" in p.stderr and "3e7 Pa/m" in p.stderr and "2e7 Pa/m (" not in p.stderr
    assert not (out / "study.json").exists()


def test_a_value_that_is_not_in_the_study_is_refused(serial, tmp_path):
    case, _ = serial
    p = cli(*run_args(case, tmp_path / "x"), "--value", "7")
    assert p.returncode == 2 and "study.values" in p.stderr and "0: 1e7 Pa/m" in p.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")
def test_mpirun_spreads_the_values_over_the_ranks(serial, tmp_path):
    case, whole = serial
    out = tmp_path / "mpi"
    p = subprocess.run(["mpirun", "-np", "2", "--oversubscribe", rbcflow.executable(), *map(str, run_args(case, out))],
                       capture_output=True, text=True, env=MPI_ENV)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "[rank 0 of 2]" in p.stdout and "[rank 1 of 2]" in p.stdout
    s = rbcflow.load(out)
    assert s.values == whole.values
    same_runs(s, whole)


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")
def test_mpirun_spreads_an_ib_study_one_rank_per_value(cases, serial, tmp_path):
    if "estimate" not in rbcflow.Case(cases / "poiseuille.toml").check().get("ib", {}):
        pytest.skip("this build has no IB reference")
    case, _ = serial
    ref = tmp_path / "ib_serial"
    p = cli(*run_args(case, ref, "ib"))
    assert p.returncode == 0, p.stderr
    out = tmp_path / "ib_mpi"
    p = subprocess.run(["mpirun", "-np", "2", "--oversubscribe", rbcflow.executable(),
                        *map(str, run_args(case, out, "ib"))], capture_output=True, text=True, env=MPI_ENV)
    assert p.returncode == 0, p.stdout + p.stderr
    s = rbcflow.load(out)
    assert all(r.summary["mpi_ranks"] == 1 for r in s)
    same_runs(s, rbcflow.load(ref))
