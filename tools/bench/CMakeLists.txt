# Benchmarks: separate programs that print numbers (docs/BENCHMARKS.md), not tests.
add_executable(bench_sph_poiseuille bench_sph_poiseuille.cpp)
target_link_libraries(bench_sph_poiseuille PRIVATE rbc_sph rbc_cases rbc_warnings)
