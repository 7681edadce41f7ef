"""tools/cell_cost.py's split of perf samples (docs/BENCHMARKS.md §18): which
symbols are the cells' own code. A solver templated on the cells'
preconditioner is the fluid's iteration, whatever its template arguments name."""

import os
import sys

sys.path.insert(0, os.path.join(os.environ["RBC_SOURCE_DIR"], "tools"))

import cell_cost  # noqa: E402

ANON = "rbc::sph::(anonymous namespace)::"


def test_template_arguments_and_parameters_do_not_make_a_symbol_the_cells():
    bicgstab = (ANON + "bicgstab<" + ANON + "ReducedSystem, " + ANON + "ReducedMarkerSchur>(" + ANON +
                "ReducedSystem const&, " + ANON + "ReducedMarkerSchur const&, Eigen::Matrix<double, -1, 1, 0, -1, 1> "
                "const&, Eigen::Matrix<double, -1, 1, 0, -1, 1>&, double, int)::{lambda(Eigen::Matrix<double, -1, 1, "
                "0, -1, 1> const&, Eigen::Matrix<double, -1, 1, 0, -1, 1> const&)#2}::operator()")
    assert cell_cost.bare_name(bicgstab) == ANON.replace("(anonymous namespace)", "") + "bicgstab::{lambda#2}::operator"
    assert not cell_cost.is_cells_code(bicgstab)
    assert not cell_cost.is_cells_code(ANON + "bicgstab<" + ANON + "ReducedSystem, " + ANON + "ReducedMarkerSchur>")
    assert not cell_cost.is_cells_code("rbc::sph::VelocitySystem::apply")
    assert not cell_cost.is_cells_code(ANON + "conjugate_gradients")


def test_the_cells_own_code_is_found_by_its_own_name():
    for sym in [ANON + "ReducedMarkerSchur::solve(Eigen::Matrix<double, -1, 1, 0, -1, 1> const&, "
                "Eigen::Matrix<double, -1, 1, 0, -1, 1>&) const",
                ANON + "ReducedMarkerSchur::factorize(rbc::sph::VelocitySystem const&)::{lambda(" + ANON +
                "ReducedMarkerSchur::Group const&)#2}::operator()",
                "Eigen::internal::SparseLUImpl<double, int>::panel_bmod",
                "Eigen::internal::MappedSuperNodalMatrix<double, int>::solveInPlace<Eigen::Matrix<double, -1, 1, 0, "
                "-1, 1> >",
                "rbc::membrane::BendingTerm::add_forces",
                "rbc::sph::VelocitySystem::expand"]:
        assert cell_cost.is_cells_code(sym), sym
