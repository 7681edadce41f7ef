"""The shared membrane library on (n, 2) node arrays (SI units)."""
from . import _core
from ._scene import scene

MembraneParameters = _core.MembraneParameters
Membrane = _core.Membrane


def parameters(case):
    """The membrane parameters of a case's cell (N, K_l, K_b, K_s, l0, s_e)."""
    return _core.membrane_parameters(scene(case))


def of(case):
    """The Membrane of a case's cell."""
    return Membrane(parameters(case))


def energy(nodes, case):
    """E_l + E_b + E_s (J/m) of an (n, 2) node array with a case's membrane parameters."""
    return of(case).energy(nodes)


def forces(nodes, case):
    """(F, energies): F_i = -dE/dx_i as an (n, 2) array (N/m) and the energy of each term."""
    return of(case).forces(nodes)


def rest_shape(case):
    """The relaxed rest shape of a case's cell: dict with nodes (n, 2), energy, iterations, converged."""
    return _core.relaxed_cell(scene(case))


def metrics(nodes):
    """DI, area, perimeter, length, height and centroid of an (n, 2) node array."""
    return _core.cell_metrics(nodes)
