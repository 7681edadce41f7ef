# rbc_contract: the output contract (file names, columns, summary keys) that
# both methods write and the comparison reads; header only.
add_library(rbc_contract INTERFACE)
target_include_directories(rbc_contract INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# rbc_run: the run driver (one time loop for every method: schedule,
# checkpoints, signals, last good state, progress, summary) and the outputs
# of a run folder. Solver cores do not include it; their method adapters do.
add_library(rbc_run
  src/checkpoint.cpp
  src/driver.cpp
  src/outputs.cpp
  src/progress.cpp)
add_library(rbc::run ALIAS rbc_run)
target_link_libraries(rbc_run PUBLIC rbc_contract rbc_io rbc_cases rbc_membrane Eigen3::Eigen nlohmann_json::nlohmann_json
                      PRIVATE $<BUILD_INTERFACE:rbc_warnings>)
