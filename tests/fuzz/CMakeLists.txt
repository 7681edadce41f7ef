# The case-reader fuzz target: clang only (-DRBC_FUZZ=ON with CXX=clang++).
add_executable(fuzz_case_reader fuzz_case_reader.cpp)
target_link_libraries(fuzz_case_reader PRIVATE rbc_cases)
target_compile_options(fuzz_case_reader PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_case_reader PRIVATE -fsanitize=fuzzer)
