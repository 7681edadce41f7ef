# A Python with matplotlib draws the PNG plots (Debian's python3-matplotlib).
# Found at configure time; plots are skipped with a warning when there is none.
set(RBC_PYTHON "" CACHE FILEPATH "Python interpreter with matplotlib for the PNG plots")
if(NOT RBC_PYTHON)
  foreach(candidate /usr/bin/python3 python3)
    find_program(_rbc_py NAMES ${candidate} NO_CACHE)
    if(_rbc_py)
      execute_process(COMMAND ${_rbc_py} -c "import matplotlib, numpy" RESULT_VARIABLE _rbc_py_ok
                      OUTPUT_QUIET ERROR_QUIET)
      if(_rbc_py_ok EQUAL 0)
        set(RBC_PYTHON ${_rbc_py} CACHE FILEPATH "" FORCE)
        break()
      endif()
    endif()
    unset(_rbc_py)
  endforeach()
endif()
message(STATUS "rbcflow: plotting with: ${RBC_PYTHON}")

add_executable(rbcflow main.cpp commands.cpp plots.cpp probe.cpp)
target_compile_definitions(rbcflow PRIVATE RBC_PYTHON="${RBC_PYTHON}")
# In the build tree rbcflow finds its scripts, benchmarks and cases through this
# file beside it; an installed rbcflow finds them relative to itself (cmake/Install.cmake).
file(GENERATE OUTPUT $<TARGET_FILE_DIR:rbcflow>/rbcflow-build-tree.txt
     CONTENT "tools=${PROJECT_SOURCE_DIR}/tools\nbench=${PROJECT_BINARY_DIR}/tools/bench\ncases=${PROJECT_SOURCE_DIR}/cases\n")
target_link_libraries(rbcflow PRIVATE rbc_cases rbc_io rbc_run rbc_membrane rbc_comparison CLI11::CLI11 MPI::MPI_C
                      rbc_warnings)
if(TARGET rbc_sph)
  target_link_libraries(rbcflow PRIVATE rbc_sph)
  target_compile_definitions(rbcflow PRIVATE RBC_HAVE_SPH=1)
endif()
if(TARGET rbc_ib)
  # The IB reference is the module rbcflow_ib.so (ib_reference/CMakeLists.txt),
  # loaded when a run needs it: rbcflow itself links neither deal.II nor PETSc.
  # Its estimate (formulas, no deal.II) is compiled in; the module binds to
  # rbcflow's own copies of the project's libraries, which rbcflow exports.
  target_sources(rbcflow PRIVATE ${PROJECT_SOURCE_DIR}/ib_reference/src/estimate.cpp ib_module.cpp)
  target_include_directories(rbcflow PRIVATE ${PROJECT_SOURCE_DIR}/ib_reference/include)
  target_link_libraries(rbcflow PRIVATE ${CMAKE_DL_LIBS})
  set_target_properties(rbcflow PROPERTIES ENABLE_EXPORTS ON)
  add_dependencies(rbcflow rbcflow_ib)
  # From the installed executable to the installed module (cmake/Install.cmake).
  include(GNUInstallDirs)
  file(RELATIVE_PATH _rbc_bin_to_module /p/${CMAKE_INSTALL_BINDIR} /p/${CMAKE_INSTALL_LIBDIR}/rbcflow)
  target_compile_definitions(rbcflow PRIVATE RBC_HAVE_IB=1 RBC_IB_MODULE_FROM_BIN="${_rbc_bin_to_module}")
  # MPI's C API only (deal.II had brought the Open MPI C++ bindings' library).
  target_compile_definitions(rbcflow PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
endif()
