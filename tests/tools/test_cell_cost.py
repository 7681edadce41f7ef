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
    assert cell_cost.bare_name(bicgstab) == ANON.replace("(anonymous namespace)", "") + "bicgstab::{lambda#2}::operatorcall"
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


SCRIPT = """rbcflow  8432 11512.955022:    1250000 cpu-clock:ppp: 
\t          1801b6 rbc::sph::BandLu::solve+0x336 (/work/rbcflow)
\t          1826a4 rbc::sph::(anonymous namespace)::ReducedMarkerSchur::solve+0x3e4 (/work/rbcflow)
\t          18717e rbc::sph::Simulation::step_implicit+0x87e (/work/rbcflow)

rbcflow  8432 11512.956271:    1250000 cpu-clock:ppp: 
\t          180173 _int_malloc+0x2f3 (/usr/lib/x86_64-linux-gnu/libc.so.6)
\t          180174 rbc::sph::(anonymous namespace)::ReducedMarkerSchur::factorize(rbc::sph::VelocitySystem const&)+0x10 (/work/rbcflow)

rbcflow  8432 11512.957531:    1250000 cpu-clock:ppp: 
\t          17f508 rbc::sph::(anonymous namespace)::apply_pairs+0x198 (/work/rbcflow)
\t          1816d4 rbc::sph::(anonymous namespace)::ReducedMarkerSchur::solve+0x2f4 (/work/rbcflow)

rbcflow  8432 11512.958531:    1250000 cpu-clock:ppp: 
\t          17f508 rbc::sph::VelocitySystem::apply+0x198 (/work/rbcflow)
\t          1816d4 rbc::sph::(anonymous namespace)::ReducedSystem::apply+0x2f4 (/work/rbcflow)
\t          1816d5 rbc::sph::(anonymous namespace)::bicgstab<rbc::sph::(anonymous namespace)::ReducedSystem, rbc::sph::(anonymous namespace)::ReducedMarkerSchur>+0x2f4 (/work/rbcflow)
\t          1816d6 [unknown] ([unknown])
"""


def test_a_sample_is_the_cells_when_its_innermost_named_function_is():
    stacks = list(cell_cost.stacks(SCRIPT))
    assert len(stacks) == 4
    assert stacks[0] == ["rbc::sph::BandLu::solve", ANON + "ReducedMarkerSchur::solve",
                         "rbc::sph::Simulation::step_implicit"]
    assert stacks[3][-1] == "[unknown]"
    # the cells' code and what it calls (malloc) are the cells'; each particle's
    # diagonal block applied inside the marker preconditioner, and the fluid's
    # product inside the solver templated on it, are the fluid's
    assert [cell_cost.is_cells_sample(s) for s in stacks] == [True, True, False, False]


def test_an_operators_brackets_are_part_of_its_name():
    assert cell_cost.bare_name("rbc::membrane::operator<(rbc::membrane::Node const&, rbc::membrane::Node const&)") \
        == "rbc::membrane::operatorlt"
    assert cell_cost.is_cells_code("rbc::membrane::operator<(rbc::membrane::Node const&, int)")
    # what follows an operator< is still seen: a cell function called from it is found
    assert cell_cost.bare_name("std::operator<< <char>(std::ostream&)::" + ANON + "ReducedMarkerSchur::solve") \
        == "std::operatorltlt ::rbc::sph::::ReducedMarkerSchur::solve"
    assert cell_cost.bare_name(ANON + "Group::operator()(int) const") == "rbc::sph::::Group::operatorcall const"


def test_the_cells_samples_are_split_by_their_innermost_cell_function():
    cells, total, by_function = cell_cost.split_samples(SCRIPT)
    assert (cells, total) == (2, 4)
    # BandLu::solve called from ReducedMarkerSchur::solve is BandLu's; malloc
    # called from the factorisation is the factorisation's; the fluid's two
    # samples are charged to no cell function
    assert dict(by_function) == {"rbc::sph::BandLu::solve": 1, "rbc::sph::::ReducedMarkerSchur::factorize": 1}
