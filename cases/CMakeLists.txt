# rbc_cases: case-file reader, units, channel geometry (no solver, no output).
add_library(rbc_cases
  src/units.cpp
  src/channel.cpp
  src/reader.cpp
  src/cell.cpp)
add_library(rbc::cases ALIAS rbc_cases)
target_include_directories(rbc_cases PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rbc_cases PUBLIC Eigen3::Eigen rbc_membrane PRIVATE PkgConfig::TOMLPP rbc_warnings)

# rbc_io: the output contract both methods share (CSV, JSON, HDF5 + XDMF).
add_library(rbc_io
  io/src/atomic_file.cpp
  io/src/checkpoint.cpp
  io/src/csv.cpp
  io/src/hdf5_fields.cpp
  io/src/record.cpp
  io/src/run_support.cpp)
add_library(rbc::io ALIAS rbc_io)
target_compile_definitions(rbc_io PRIVATE RBC_VERSION_STRING="${PROJECT_VERSION}")
target_include_directories(rbc_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/io/include)
target_link_libraries(rbc_io PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json rbc_membrane rbc_cases PRIVATE rbc_hdf5 rbc_warnings)
