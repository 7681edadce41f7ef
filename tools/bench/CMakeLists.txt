# Benchmarks: separate programs that print numbers (docs/BENCHMARKS.md), not tests.
add_executable(bench_sph_poiseuille bench_sph_poiseuille.cpp)
target_link_libraries(bench_sph_poiseuille PRIVATE rbc_sph rbc_cases rbc_warnings)

add_executable(bench_stress bench_stress.cpp)
target_link_libraries(bench_stress PRIVATE rbc_sph rbc_cases rbc_membrane rbc_warnings)
if(TARGET rbc_ib)
  target_link_libraries(bench_stress PRIVATE rbc_ib)
  target_compile_definitions(bench_stress PRIVATE RBC_HAVE_IB)
endif()
target_compile_definitions(bench_stress PRIVATE RBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(RBC_BUILD_TESTS)
  # rbcflow bench runs these; its test needs them built.
  add_dependencies(test_cli bench_sph_poiseuille bench_stress)
  # The CI subsets of the stability stress suite (docs/STABILITY.md): every run
  # either completes physically or is caught by the blow-up detection.
  add_test(NAME StressSuite.QuickSubsetHasNoUncaughtNonPhysicalRun COMMAND bench_stress --quick)
  add_test(NAME StressSuite.ImplicitQuickSubsetHasNoUncaughtNonPhysicalRun COMMAND bench_stress --quick --scheme
                                                                                   implicit)
  add_test(NAME StressSuite.ImmersedQuickSubsetHasNoUncaughtNonPhysicalRun
           COMMAND bench_stress --quick --scheme implicit --coupling immersed)
  # The combined grid's CI subset (six of its 100 combinations, a coarse resolution).
  add_test(NAME StressSuite.GridSubsetHasNoUncaughtNonPhysicalRun COMMAND bench_stress --grid 100 --quick)
  # The same six by the product's default scheme and coupling.
  add_test(NAME StressSuite.DefaultGridSubsetHasNoUncaughtNonPhysicalRun
           COMMAND bench_stress --grid 100 --quick --scheme implicit --coupling immersed)
  set(_stress_tests
      StressSuite.QuickSubsetHasNoUncaughtNonPhysicalRun StressSuite.ImplicitQuickSubsetHasNoUncaughtNonPhysicalRun
      StressSuite.ImmersedQuickSubsetHasNoUncaughtNonPhysicalRun StressSuite.GridSubsetHasNoUncaughtNonPhysicalRun
      StressSuite.DefaultGridSubsetHasNoUncaughtNonPhysicalRun)
  if(TARGET rbc_ib)
    add_test(NAME StressSuite.IbQuickSubsetHasNoUncaughtNonPhysicalRun COMMAND bench_stress --quick --method ib)
    add_test(NAME StressSuite.IbGridSubsetHasNoUncaughtNonPhysicalRun COMMAND bench_stress --grid 100 --quick --method
                                                                              ib)
    list(APPEND _stress_tests StressSuite.IbQuickSubsetHasNoUncaughtNonPhysicalRun
         StressSuite.IbGridSubsetHasNoUncaughtNonPhysicalRun)
  endif()
  # One OpenMP thread each under ctest -j2, as the other tests (tests/CMakeLists.txt).
  set_tests_properties(${_stress_tests} PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1")
endif()
