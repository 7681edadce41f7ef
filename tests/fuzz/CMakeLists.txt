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
