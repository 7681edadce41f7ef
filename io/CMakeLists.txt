# rbc_io: generic file formats (atomic files, CSV, HDF5 records, particle
# fields as HDF5 + XDMF, snapshot lists for ParaView). Knows nothing of cases,
# solvers or runs.
add_library(rbc_io
  src/atomic_file.cpp
  src/csv.cpp
  src/hdf5_fields.cpp
  src/record.cpp
  src/snapshots.cpp)
add_library(rbc::io ALIAS rbc_io)
target_include_directories(rbc_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rbc_io PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE rbc_hdf5 rbc_warnings)
