#pragma once
// The IB reference, loaded from its module (rbc/ib/module.hpp) the first time
// a command needs it; everything else in rbcflow runs without deal.II.

#include <rbc/cases/scene.hpp>
#include <rbc/run/driver.hpp>

namespace rbc::app {

/// The module's rbc::ib::run and rbc::ib::run_alone (rbc/ib/run.hpp). The first call
/// loads it: from beside the executable (a build tree), else from the install's
/// lib/rbcflow; throws std::runtime_error naming each file tried and why it failed.
run::RunResult ib_run(const cases::Scene& scene, const run::RunOptions& options);
run::RunResult ib_run_alone(const cases::Scene& scene, const run::RunOptions& options);
/// MPI and PETSc initialised by the module, as rbc::ib::initialise_mpi.
void ib_initialise_mpi();

}  // namespace rbc::app
