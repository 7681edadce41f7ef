"""Shared fixtures: the example cases and a short SPH run made once per session."""
import os
from pathlib import Path

import pytest

import rbcflow

CASES = Path(os.environ.get("RBCFLOW_CASES_DIR", Path(__file__).resolve().parents[2] / "cases"))


@pytest.fixture(scope="session")
def cases():
    return CASES


@pytest.fixture(scope="session")
def poiseuille_run(tmp_path_factory):
    """The plane Poiseuille case run by SPH to 5 us through rbcflow.run (two field snapshots)."""
    out = tmp_path_factory.mktemp("runs") / "poiseuille"
    case = rbcflow.Case(CASES / "poiseuille.toml", set={"time.end": "0.005 ms", "time.field_interval": "0.0025 ms"})
    return rbcflow.run(case, method="sph", out=out)
