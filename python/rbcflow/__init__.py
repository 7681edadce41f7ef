"""rbcflow from Python: read runs, check and run cases, step SPH, use the membrane.

Reading (numpy, h5py):
    r = rbcflow.load("runs/A")            # a run folder (SPH or IB) or a study folder
    r.summary, r.case, r.method           # summary.json, case.used.toml (parsed), "sph" / "ib"
    r.timeseries["di"]                    # timeseries.csv as numpy arrays, keyed by column
    r.shapes[t]                           # the membrane nodes (n x 2, m) at each shape time
    r.fields(0.3e-3)                      # the particle or node arrays of the snapshot nearest t

Running (through the rbcflow program this package was installed with):
    case = rbcflow.Case("cases/stenosis_45um.toml", set={"membrane.kb": "5e-9 J/m"})
    case.check()                          # the numbers `rbcflow check` prints, as a dict
    r = rbcflow.run(case, method="sph", out="runs/stiff")

In-process (the compiled part, rbcflow._core, when it was built):
    sim = rbcflow.Simulation(case)        # SPH; sim.step(), sim.x / sim.vx ... numpy views, no copy
    rbcflow.membrane.rest_shape(case)     # energy, forces and rest shape of a node array

Errors are exceptions carrying the command line's message (file, key, what was expected).
"""
from ._errors import CaseError, Error, RunError, UnstableRunError
from ._read import Run, Study, load
from ._run import Case, executable, run

__all__ = ["load", "Run", "Study", "Case", "run", "executable", "Error", "CaseError", "RunError",
           "UnstableRunError"]

try:  # the compiled module (pybind11): present when rbcflow was built with it
    from . import _core
    from ._core import version, git_commit
    from ._sim import Simulation
    from . import membrane
    __all__ += ["Simulation", "membrane", "version", "git_commit"]
except ImportError:  # pragma: no cover - a build without pybind11
    _core = None
