#pragma once
/// \file
/// \brief A complete IB run of a scene with the shared output contract
/// (rbc/run/contract.hpp), by the run driver (rbc/run/driver.hpp): case.used.toml, timeseries.csv, shapes.csv,
/// profile.csv, summary.json (with `dofs`), PNG plots, and the velocity and
/// pressure fields as VTU/PVTU with a PVD time record (fields.pvd).

#include <rbc/cases/scene.hpp>
#include <rbc/ib/root.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/run/driver.hpp>

namespace rbc::ib {

/// \brief Runs the scene to time.end on every rank of MPI_COMM_WORLD (MPI is
/// initialised here when the caller has not). Rank 0 writes the files. A
/// numerical failure gives status "unstable", a message saying what, where and
/// when, and the last good fields (last_good.pvd). SIGINT/SIGTERM stop the run
/// with status "interrupted" and complete outputs up to that time.
/// Throws cases::CaseError for a scene this method cannot run.
[[nodiscard]] run::RunResult run(const cases::Scene& scene, const run::RunOptions& options);

/// \brief The same run on this process alone (MPI_COMM_SELF): for a study whose values
/// are spread over MPI ranks, one value per rank.
[[nodiscard]] run::RunResult run_alone(const cases::Scene& scene, const run::RunOptions& options);
/// \brief Initialises MPI (and PETSc) once per process, if the caller has not; finalised at exit.
void initialise_mpi();

}  // namespace rbc::ib
