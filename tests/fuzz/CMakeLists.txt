# The case-reader fuzz target: clang only (-DRBC_FUZZ=ON with CXX=clang++).
# It also runs the resource estimates, which need no solver: the SPH numbers
# (sph/src/numbers.cpp with the lattice counting of setup.cpp) and the IB
# estimate (ib_reference/src/estimate.cpp, no deal.II), compiled in here.
add_executable(fuzz_case_reader fuzz_case_reader.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/numbers.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/setup.cpp
  ${PROJECT_SOURCE_DIR}/ib_reference/src/estimate.cpp)
target_include_directories(fuzz_case_reader PRIVATE ${PROJECT_SOURCE_DIR}/sph/include
                           ${PROJECT_SOURCE_DIR}/ib_reference/include)
target_link_libraries(fuzz_case_reader PRIVATE rbc_cases)
target_compile_options(fuzz_case_reader PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_case_reader PRIVATE -fsanitize=fuzzer)

# The checkpoint-reader fuzz target: the SPH solver's core compiled in (no
# OpenMP: one thread), the record reader (rbc_io, HDF5) and the checkpoint
# stamp and cursor (run/src/checkpoint.cpp).
add_executable(fuzz_checkpoint_reader fuzz_checkpoint_reader.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/particles.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/neighbours.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/setup.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/numbers.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/cell.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/simulation.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/implicit.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/linear_solver.cpp
  ${PROJECT_SOURCE_DIR}/sph/src/band_lu.cpp
  ${PROJECT_SOURCE_DIR}/run/src/checkpoint.cpp)
target_include_directories(fuzz_checkpoint_reader PRIVATE ${PROJECT_SOURCE_DIR}/sph/include
                           ${PROJECT_SOURCE_DIR}/run/include)
target_link_libraries(fuzz_checkpoint_reader PRIVATE rbc_cases rbc_io rbc_membrane)
# float-cast-overflow is not in -fsanitize=undefined: a state thrown far by a
# damaged value must not convert an out-of-range double to an integer either.
target_compile_options(fuzz_checkpoint_reader PRIVATE -fsanitize=fuzzer,float-cast-overflow -Wno-unknown-pragmas)
target_link_options(fuzz_checkpoint_reader PRIVATE -fsanitize=fuzzer,float-cast-overflow)
