# Benchmarks: separate programs that print numbers (docs/BENCHMARKS.md), not tests.
add_executable(bench_sph_poiseuille bench_sph_poiseuille.cpp)
target_link_libraries(bench_sph_poiseuille PRIVATE rbc_sph rbc_cases rbc_warnings)

add_executable(bench_stress bench_stress.cpp)
target_link_libraries(bench_stress PRIVATE rbc_sph rbc_cases rbc_membrane rbc_warnings)
target_compile_definitions(bench_stress PRIVATE RBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
