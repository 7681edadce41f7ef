find_package(GTest REQUIRED)
include(GoogleTest)

# ctest runs tests side by side (-j2 on 2 cores): one OpenMP thread each is
# faster than two threads fighting for one core (static schedules wait at
# every barrier for the thread that lost the core).
set(RBC_TEST_ENV "OMP_NUM_THREADS=1")

file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
function(rbc_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main rbc_warnings)
  # RBC_TEST_TMP: the tests' scratch folders, inside this build tree, so that two builds
  # (or a CI clone beside a working copy) testing at once never share one.
  target_compile_definitions(${name} PRIVATE RBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             RBC_BINARY="$<TARGET_FILE:rbcflow>" RBC_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "${RBC_TEST_ENV}")
endfunction()

rbc_test(test_membrane test_membrane.cpp)
target_link_libraries(test_membrane PRIVATE rbc_membrane)

rbc_test(test_cases test_units.cpp test_channel.cpp test_reader.cpp)
target_link_libraries(test_cases PRIVATE rbc_cases rbc_membrane)

rbc_test(test_cells test_cells.cpp)
target_link_libraries(test_cells PRIVATE rbc_cases rbc_membrane)

rbc_test(test_driver test_driver.cpp)
target_link_libraries(test_driver PRIVATE rbc_run rbc_io rbc_cases nlohmann_json::nlohmann_json)

rbc_test(test_cli test_cli.cpp)
target_link_libraries(test_cli PRIVATE rbc_io nlohmann_json::nlohmann_json)
add_dependencies(test_cli rbcflow)
if(TARGET rbc_ib)
  target_compile_definitions(test_cli PRIVATE RBC_HAVE_IB)
endif()

rbc_test(test_sph test_sph.cpp)
target_link_libraries(test_sph PRIVATE rbc_sph rbc_cases)

rbc_test(test_sph_cell test_sph_cell.cpp)
target_link_libraries(test_sph_cell PRIVATE rbc_sph rbc_cases rbc_membrane)

rbc_test(test_resources test_resources.cpp)
target_link_libraries(test_resources PRIVATE rbc_sph rbc_cases)
if(TARGET rbc_ib)
  target_link_libraries(test_resources PRIVATE rbc_ib)
  target_compile_definitions(test_resources PRIVATE RBC_HAVE_IB)
endif()

rbc_test(test_resume test_resume.cpp)
target_link_libraries(test_resume PRIVATE rbc_io nlohmann_json::nlohmann_json)
add_dependencies(test_resume rbcflow)
if(TARGET rbc_ib)
  target_compile_definitions(test_resume PRIVATE RBC_HAVE_IB)
endif()

# The CI subsets of the stability stress suite are registered with the
# benchmark program, in tools/bench/CMakeLists.txt (added after this folder).

# The IB reference (only when deal.II was found).
if(TARGET rbc_ib)
  add_executable(test_ib test_ib.cpp)
  target_link_libraries(test_ib PRIVATE rbc_ib rbc_cases rbc_membrane GTest::gtest rbc_warnings)
  target_compile_options(test_ib PRIVATE -Wno-shadow -Wno-conversion)
  target_compile_definitions(test_ib PRIVATE RBC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(test_ib DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "${RBC_TEST_ENV}")
endif()
if(TARGET rbc_ib)
  rbc_test(test_compare test_compare.cpp)
  target_link_libraries(test_compare PRIVATE rbc_io nlohmann_json::nlohmann_json)
  add_dependencies(test_compare rbcflow)
  add_test(NAME IbMpi.TwoRanksGiveTheDiCurveOfOneAndResumeOnOne
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ib_mpi_same_di.sh $<TARGET_FILE:rbcflow> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/ib_mpi)
endif()

# What a ParaView user sees (issue #19): ParaView's own readers on a short run's
# files, and a rendered picture. Needs ParaView (Debian: paraview,
# python3-paraview, xvfb; `tools/quickstart.sh paraview` installs them);
# skipped without it unless RBC_REQUIRE_PARAVIEW=1 is set (CI sets it).
if(TARGET rbc_ib)
  set(rbc_pv_ib 1)
else()
  set(rbc_pv_ib 0)
endif()
add_test(NAME ParaView.DefaultReadersShowParticlesMeshMembraneAndWalls
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/paraview/run_check.sh $<TARGET_FILE:rbcflow> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/paraview_check ${rbc_pv_ib})
set_tests_properties(ParaView.DefaultReadersShowParticlesMeshMembraneAndWalls PROPERTIES
                     SKIP_RETURN_CODE 77 ENVIRONMENT "${RBC_TEST_ENV}")

# rbcflow installed (issue #14): the install tree moved to another place runs,
# finds its scripts, draws plots and serves find_package(rbcflow) to a consumer
# project; the Debian package holds what it should, depends on what it links,
# and runs unpacked into a scratch root.
add_test(NAME Install.MovedPrefixRunsDrawsPlotsAndServesAConsumerProject
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/install_check.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/install_check ${PROJECT_VERSION})
add_test(NAME Package.DebHoldsTheInstallDependsOnItsLibrariesAndRunsUnpacked
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/deb_check.sh ${PROJECT_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/deb_check ${PROJECT_VERSION})
set_tests_properties(Install.MovedPrefixRunsDrawsPlotsAndServesAConsumerProject PROPERTIES ENVIRONMENT "${RBC_TEST_ENV}")
set(_rbc_deb_env "")
if(TARGET rbc_ib)
  list(APPEND _rbc_deb_env "RBC_DEB_EXPECT_IB=1")
endif()
if(RBC_HAVE_PYTHON_CORE)
  list(APPEND _rbc_deb_env "RBC_DEB_EXPECT_PYTHON_CORE=1")
endif()
set_tests_properties(Package.DebHoldsTheInstallDependsOnItsLibrariesAndRunsUnpacked PROPERTIES
                     ENVIRONMENT "${_rbc_deb_env}")

# The Python package (issue #14): pytest on the build tree's copy of it.
if(RBC_PYTHON)
  execute_process(COMMAND ${RBC_PYTHON} -c "import pytest, h5py" RESULT_VARIABLE _rbc_pytest OUTPUT_QUIET ERROR_QUIET)
  if(_rbc_pytest EQUAL 0 AND RBC_HAVE_PYTHON_CORE)
    add_test(NAME Python.PackageReadsRunsChecksCasesStepsSphAndTheMembrane
             COMMAND ${RBC_PYTHON} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/python/tests)
    set_tests_properties(Python.PackageReadsRunsChecksCasesStepsSphAndTheMembrane PROPERTIES
                         ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;RBCFLOW_CASES_DIR=${PROJECT_SOURCE_DIR}/cases;OMP_NUM_THREADS=1")
  else()
    message(STATUS "rbcflow: the Python package's tests need python3-pytest, python3-h5py and pybind11-dev")
  endif()
  # The tools' own tests: the third estimate of the plasma flux (issue #15;
  # tools/stokes_check.py, numpy and scipy), cell_cost.py's split of perf samples,
  # blockage.py's "stopped", cell_speed.py's window speed and fit, and the DI
  # measures of rbc_plotlib (DI(x); DI(t) split into timing and shape, di_split.py)
  # and viscous_moment.py's lattice sums.
  execute_process(COMMAND ${RBC_PYTHON} -c "import pytest, numpy, scipy" RESULT_VARIABLE _rbc_scipy OUTPUT_QUIET
                  ERROR_QUIET)
  if(_rbc_scipy EQUAL 0)
    add_test(NAME Tools.StokesCheckCellCostAndBlockageTestThemselves
             COMMAND ${RBC_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tools)
    set_tests_properties(Tools.StokesCheckCellCostAndBlockageTestThemselves PROPERTIES
                         ENVIRONMENT "RBC_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  else()
    message(STATUS "rbcflow: the tools' tests (tools/stokes_check.py) need python3-scipy")
  endif()
  # Real faults (issue #16): a full disk, SIGKILL mid-checkpoint, a read-only folder, the
  # file-size limit, signals. The mounts need root; RBC_REQUIRE_FAULTS=1 (CI) makes a
  # skip for want of root a failure.
  if(_rbc_pytest EQUAL 0)
    add_test(NAME Faults.EachLeavesAFolderThatResumesOrSaysWhyItCannot
             COMMAND ${RBC_PYTHON} -m pytest -q -p no:cacheprovider -rs ${CMAKE_CURRENT_SOURCE_DIR}/faults)
    set_tests_properties(Faults.EachLeavesAFolderThatResumesOrSaysWhyItCannot PROPERTIES
                         ENVIRONMENT "RBCFLOW=$<TARGET_FILE:rbcflow>;RBCFLOW_CASES_DIR=${PROJECT_SOURCE_DIR}/cases")
  endif()
endif()
