# rbc_ib: the deal.II immersed-boundary reference (MODEL.md §7). Built only
# when deal.II 9.4 is found (top-level RBC_WITH_IB). deal.II brings MPI,
# PETSc (with MUMPS) and p4est, and links the Open MPI HDF5 the rest of the
# project uses, so one process loads one HDF5.
# The imported deal.II targets (with their MPI, PETSc, TBB ... link
# interface) are defined by this file, which deal.IIConfig.cmake only names.
if(NOT TARGET ${DEAL_II_TARGET_RELEASE})
  include(${DEAL_II_TARGET_CONFIG})
endif()
add_library(rbc_ib
  src/mesh.cpp
  src/solver.cpp
  src/run.cpp
  src/estimate.cpp)
add_library(rbc::ib ALIAS rbc_ib)
target_include_directories(rbc_ib PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(rbc_ib SYSTEM PUBLIC ${DEAL_II_INCLUDE_DIRS})
target_link_libraries(rbc_ib PUBLIC rbc_cases rbc_io rbc_run rbc_membrane Eigen3::Eigen ${DEAL_II_TARGET_RELEASE} MPI::MPI_C
                      PRIVATE nlohmann_json::nlohmann_json $<BUILD_INTERFACE:rbc_warnings>)
target_compile_options(rbc_ib PRIVATE -g -Wno-shadow -Wno-conversion)

# rbcflow_ib.so: the same reference as a module that rbcflow loads only when a
# run needs it (rbc/ib/module.hpp), so that SPH runs never load deal.II. It is
# written beside the rbcflow executable, where a build tree's rbcflow looks.
add_library(rbcflow_ib MODULE src/module.cpp)
set_target_properties(rbcflow_ib PROPERTIES PREFIX "" OUTPUT_NAME rbcflow_ib
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/apps/rbcflow)
target_link_libraries(rbcflow_ib PRIVATE rbc_ib rbc_warnings)
