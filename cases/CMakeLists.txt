# rbc_cases: case-file reader, units, channel geometry (no solver, no output).
add_library(rbc_cases
  src/units.cpp
  src/channel.cpp
  src/reader.cpp
  src/cell.cpp
  src/phase.cpp
  src/resources.cpp)
add_library(rbc::cases ALIAS rbc_cases)
target_include_directories(rbc_cases PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(rbc_cases PUBLIC Eigen3::Eigen rbc_membrane PRIVATE PkgConfig::TOMLPP $<BUILD_INTERFACE:rbc_warnings>)
