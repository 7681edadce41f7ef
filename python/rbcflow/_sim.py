"""The SPH simulation stepped from Python."""
from . import _core
from ._scene import scene


class Simulation(_core.Simulation):
    """SPH on a case: Simulation(Case(...)) or Simulation("case.toml").

    sim.step(), sim.advance_to(t); sim.time, sim.steps, sim.dt;
    sim.x, sim.y, sim.vx, sim.vy, sim.density, sim.pressure, sim.kind, sim.id:
    read-only numpy views of the solver's arrays (no copy; moving particles first,
    walls after; re-sorted at neighbour-list rebuilds, so match particles by id);
    sim.diagnostics(), sim.cell(), sim.membrane_nodes(), sim.check().
    """

    def __init__(self, case):
        super().__init__(scene(case))
