# The Python package `rbcflow` (Debian's python3 only): reading run folders and
# running cases through the rbcflow program (pure Python, python/rbcflow), and
# the compiled part rbcflow._core (pybind11: the SPH simulation with its arrays
# as numpy views, the membrane library, the case reader).
#
# Build tree: ${PROJECT_BINARY_DIR}/python is an importable copy of the package
# (PYTHONPATH=build/python), _build_tree.txt names the build's rbcflow.
# Install: <prefix>/lib/python3/dist-packages/rbcflow (on sys.path for /usr).
set(RBC_PY_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/rbcflow)
set(RBC_PY_INSTALL_DIR lib/python3/dist-packages/rbcflow)
file(GLOB _rbc_py_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rbcflow/*.py)
set(_rbc_py_copies "")
foreach(src IN LISTS _rbc_py_sources)
  get_filename_component(_name ${src} NAME)
  add_custom_command(OUTPUT ${RBC_PY_PACKAGE_DIR}/${_name} COMMAND ${CMAKE_COMMAND} -E copy ${src} ${RBC_PY_PACKAGE_DIR}/${_name}
                     DEPENDS ${src} VERBATIM)
  list(APPEND _rbc_py_copies ${RBC_PY_PACKAGE_DIR}/${_name})
endforeach()
add_custom_target(rbc_python_package ALL DEPENDS ${_rbc_py_copies})
file(GENERATE OUTPUT ${RBC_PY_PACKAGE_DIR}/_build_tree.txt CONTENT "rbcflow=$<TARGET_FILE:rbcflow>\n")
install(FILES ${_rbc_py_sources} DESTINATION ${RBC_PY_INSTALL_DIR})

set(RBC_HAVE_PYTHON_CORE OFF PARENT_SCOPE)
if(NOT TARGET rbc_sph)
  return()
endif()
# pybind11 for the interpreter the plots use (/usr/bin/python3 on Debian).
set(PYBIND11_FINDPYTHON ON)
set(Python_EXECUTABLE ${RBC_PYTHON})
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "rbcflow: pybind11 not found: rbcflow._core (Simulation, membrane) is not built (apt-get install pybind11-dev python3-dev)")
  return()
endif()
message(STATUS "rbcflow: Python package with rbcflow._core for ${Python_EXECUTABLE} (pybind11 ${pybind11_VERSION})")
pybind11_add_module(rbc_python_core MODULE NO_EXTRAS src/core.cpp)
set_target_properties(rbc_python_core PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${RBC_PY_PACKAGE_DIR})
target_link_libraries(rbc_python_core PRIVATE rbc_sph rbc_cases rbc_membrane rbc_io rbc_warnings)
add_dependencies(rbc_python_core rbc_python_package)
install(TARGETS rbc_python_core LIBRARY DESTINATION ${RBC_PY_INSTALL_DIR})
set(RBC_HAVE_PYTHON_CORE ON PARENT_SCOPE)
