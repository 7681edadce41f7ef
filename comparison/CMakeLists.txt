# rbc_comparison: SPH against IB on one case (reads the run folders; needs
# neither solver to be built).
add_library(rbc_comparison src/compare.cpp)
add_library(rbc::comparison ALIAS rbc_comparison)
target_include_directories(rbc_comparison PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(rbc_comparison PUBLIC rbc_cases nlohmann_json::nlohmann_json PRIVATE rbc_contract rbc_io $<BUILD_INTERFACE:rbc_warnings>)
