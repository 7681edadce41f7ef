# rbc_io: generic file formats (atomic files, CSV, HDF5 records, particle
# fields as HDF5 + XDMF, snapshot lists for ParaView) and the version every
# file is stamped with. Knows nothing of cases, solvers or runs.

# The version and git commit (rbc/version.hpp), regenerated at every build:
# the file is rewritten only when the commit changes.
set(RBC_VERSION_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/version.cpp)
add_custom_target(rbc_version_stamp
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${RBC_VERSION_CPP} -DVERSION=${PROJECT_VERSION}
          -P ${PROJECT_SOURCE_DIR}/cmake/GitCommit.cmake
  BYPRODUCTS ${RBC_VERSION_CPP}
  COMMENT "rbcflow version and git commit"
  VERBATIM)

add_library(rbc_io
  src/atomic_file.cpp
  src/csv.cpp
  src/hdf5_attributes.cpp
  src/hdf5_fields.cpp
  src/record.cpp
  src/snapshots.cpp
  ${RBC_VERSION_CPP})
add_dependencies(rbc_io rbc_version_stamp)
add_library(rbc::io ALIAS rbc_io)
target_include_directories(rbc_io PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(rbc_io PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE rbc_hdf5
                      $<BUILD_INTERFACE:rbc_warnings>)
