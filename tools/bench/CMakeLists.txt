# Benchmarks: separate programs that print numbers (docs/BENCHMARKS.md), not tests.
add_executable(bench_sph_poiseuille bench_sph_poiseuille.cpp)
target_link_libraries(bench_sph_poiseuille PRIVATE rbc_sph rbc_cases rbc_warnings)

add_executable(bench_stress bench_stress.cpp)
target_link_libraries(bench_stress PRIVATE rbc_sph rbc_cases rbc_io rbc_membrane rbc_warnings)
if(TARGET rbc_ib)
  target_link_libraries(bench_stress PRIVATE rbc_ib)
  target_compile_definitions(bench_stress PRIVATE RBC_HAVE_IB)
endif()
target_compile_definitions(bench_stress PRIVATE RBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# rbcflow bench runs these; its test needs them built.
if(TARGET test_cli)
  add_dependencies(test_cli bench_sph_poiseuille bench_stress)
endif()
