"""Checking and running cases through the rbcflow program."""
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ._errors import Error, from_exit
from ._read import load


def executable():
    """The rbcflow program this package belongs to.

    RBCFLOW_EXECUTABLE if set; else the one installed with the package
    (<prefix>/lib/python3/dist-packages/rbcflow -> <prefix>/bin/rbcflow); else the
    build tree's (named in _build_tree.txt beside this file, never installed);
    else `rbcflow` on the PATH.
    """
    env = os.environ.get("RBCFLOW_EXECUTABLE")
    if env:
        return env
    here = Path(__file__).resolve().parent
    installed = here.parents[3] / "bin" / "rbcflow" if len(here.parents) > 3 else None
    if installed is not None and installed.is_file():
        return str(installed)
    marker = here / "_build_tree.txt"
    if marker.exists():
        for line in marker.read_text().splitlines():
            key, _, value = line.partition("=")
            if key == "rbcflow" and Path(value).is_file():
                return value
    found = shutil.which("rbcflow")
    if found:
        return found
    raise Error("the rbcflow program was not found (set RBCFLOW_EXECUTABLE, or install rbcflow)")


def _call(args, quiet=True):
    """Runs rbcflow with args; raises the exception of its exit code with its message."""
    p = subprocess.run([executable(), *args], capture_output=quiet, text=True)
    if p.returncode != 0:
        message = (p.stderr or "").strip() if quiet else f"rbcflow {' '.join(args)} exited with {p.returncode}"
        errors = [line for line in message.splitlines() if line.startswith("error:")]
        raise from_exit(p.returncode, "\n".join(errors) if errors else message)
    return p.stdout


class Case:
    """A case file with overrides: Case(path, set={"membrane.kb": "5e-9 J/m"}).

    Nothing is read until check() or run(); a bad value is then reported as a
    CaseError naming the file and the key.
    """

    def __init__(self, path, set=None):  # noqa: A002 - the command line's --set
        self.path = Path(path)
        if not self.path.exists():
            raise Error(f"{self.path}: no such case file")
        self.overrides = dict(set or {})

    def settings(self):
        """The overrides as the command line takes them: ["key=value", ...]."""
        return [f"{key}={value}" for key, value in self.overrides.items()]

    def _set_args(self):
        return [arg for setting in self.settings() for arg in ("--set", setting)]

    def check(self, memory_gib=None):
        """The numbers `rbcflow check` prints, as a dict (SI units; sph/ib blocks per method)."""
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "check.json"
            args = ["check", str(self.path), *self._set_args(), "--json", str(out)]
            if memory_gib is not None:
                args += ["--memory-gib", str(memory_gib)]
            _call(args)
            return json.loads(out.read_text())

    def __repr__(self):
        return f"rbcflow.Case({str(self.path)!r}, set={self.overrides!r})"


def run(case, method="sph", out=None, plots=False, progress=False):
    """Runs a case (a Case or a path) by `method` into `out`; returns the loaded Run or Study.

    Raises CaseError (bad input), UnstableRunError (the run stopped on a numerical
    failure and kept its last good state in `out`) or RunError.
    """
    if not isinstance(case, Case):
        case = Case(case)
    if out is None:
        raise Error("run: give the output folder (out=...)")
    args = ["run", str(case.path), *case._set_args(), "--method", method, "--out", str(out)]
    if not plots:
        args.append("--no-plots")
    if not progress:
        args.append("--quiet")
    _call(args, quiet=not progress)
    return load(out)
