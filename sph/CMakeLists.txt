# rbc_sph: the SPH solver (core: particles, neighbours, kernel, cell,
# simulation; run.cpp is the method adapter the run driver calls).
add_library(rbc_sph
  src/particles.cpp
  src/neighbours.cpp
  src/setup.cpp
  src/numbers.cpp
  src/cell.cpp
  src/simulation.cpp
  src/implicit.cpp
  src/linear_solver.cpp
  src/band_lu.cpp
  src/run.cpp)
add_library(rbc::sph ALIAS rbc_sph)
target_include_directories(rbc_sph PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(rbc_sph PUBLIC rbc_cases rbc_io rbc_run rbc_membrane Eigen3::Eigen OpenMP::OpenMP_CXX
                      PRIVATE nlohmann_json::nlohmann_json $<BUILD_INTERFACE:rbc_warnings>)
target_compile_options(rbc_sph PRIVATE -O3)
