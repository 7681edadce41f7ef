#pragma once
/// \file
/// \brief Which MPI rank prints and writes; MPI's C API alone, so that rbcflow,
/// which loads the IB reference only for an IB run (rbc/ib/module.hpp), asks it too.

#include <mpi.h>

namespace rbc::ib {

/// \brief True on the rank that prints and writes (rank 0, or no MPI yet).
[[nodiscard]] inline bool is_root() {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (initialised == 0) return true;
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  return rank == 0;
}

}  // namespace rbc::ib
