# Installation, the exported CMake package and the Debian package.
#
#   cmake --install build --prefix P      installs
#     P/bin/rbcflow                        the command line
#     P/lib/rbcflow/rbcflow_ib.so          the IB reference, loaded by rbcflow when a run needs it
#     P/libexec/rbcflow/bench_*            the benchmark programs (rbcflow bench)
#     P/share/rbcflow/{tools,cases}        plot and benchmark scripts, example cases
#                                          (found by rbcflow relative to itself)
#     P/share/doc/rbcflow                  README and docs
#     P/include/rbc/...  P/lib/librbc_*.a  the libraries and headers
#     P/lib/cmake/rbcflow                  find_package(rbcflow 0.2): rbcflow::membrane,
#                                          rbcflow::cases, rbcflow::io, rbcflow::run,
#                                          rbcflow::sph, rbcflow::comparison, rbcflow::ib
#   cpack --config build/CPackConfig.cmake makes rbcflow_<version>_<arch>.deb (prefix /usr).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(RBC_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/rbcflow)
set(RBC_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/rbcflow)

# ---- the libraries and their headers -------------------------------------------
set(_rbc_libraries rbc_membrane rbc_io rbc_cases rbc_contract rbc_run rbc_comparison rbc_hdf5)
set(_rbc_headers shared_membrane io cases run comparison)
if(TARGET rbc_sph)
  list(APPEND _rbc_libraries rbc_sph)
  list(APPEND _rbc_headers sph)
endif()
if(TARGET rbc_ib)
  list(APPEND _rbc_libraries rbc_ib)
  list(APPEND _rbc_headers ib_reference)
endif()
foreach(lib IN LISTS _rbc_libraries)
  string(REPLACE "rbc_" "" _name ${lib})
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${_name})
endforeach()
install(TARGETS ${_rbc_libraries} EXPORT rbcflowTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT development
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(dir IN LISTS _rbc_headers)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          COMPONENT development)
endforeach()
install(EXPORT rbcflowTargets NAMESPACE rbcflow:: DESTINATION ${RBC_INSTALL_CMAKEDIR} COMPONENT development)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/rbcflowConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/rbcflowConfig.cmake INSTALL_DESTINATION ${RBC_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the interface, so 0.2 accepts 0.2.* only.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rbcflowConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rbcflowConfig.cmake ${PROJECT_BINARY_DIR}/rbcflowConfigVersion.cmake
        DESTINATION ${RBC_INSTALL_CMAKEDIR} COMPONENT development)

# ---- the programs, their scripts and the example cases -------------------------
install(TARGETS rbcflow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET rbcflow_ib)  # the IB reference, loaded by rbcflow when a run needs it (rbc/ib/module.hpp)
  install(TARGETS rbcflow_ib LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/rbcflow)
endif()
foreach(bench bench_sph_poiseuille bench_stress)
  if(TARGET ${bench})
    install(TARGETS ${bench} RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/rbcflow)
  endif()
endforeach()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/tools/ DESTINATION ${RBC_INSTALL_DATADIR}/tools
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE PATTERN "bench" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/cases/ DESTINATION ${RBC_INSTALL_DATADIR}/cases FILES_MATCHING PATTERN "*.toml"
        PATTERN "include" EXCLUDE PATTERN "src" EXCLUDE)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})

# ---- the Debian package ------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME rbcflow)
set(CPACK_PACKAGE_VENDOR "rbcflow developers")
set(CPACK_PACKAGE_CONTACT "rbcflow developers <rbcflow@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# The shared libraries the programs link (deal.II, the Open MPI HDF5, OpenMP, toml++ ...)
# are found by dpkg-shlibdeps; the plots need Python with matplotlib; building against
# the installed libraries needs the headers of the dependencies.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "python3, python3-numpy, python3-matplotlib, python3-h5py")
if(RBC_HAVE_PYTHON_CORE)
  # rbcflow._core is built for one Python minor version.
  execute_process(COMMAND ${RBC_PYTHON} -c "import sys; print(f'{sys.version_info[0]}.{sys.version_info[1]}')"
                  OUTPUT_VARIABLE _rbc_pyver OUTPUT_STRIP_TRAILING_WHITESPACE)
  string(REPLACE "." ";" _rbc_pyparts ${_rbc_pyver})
  list(GET _rbc_pyparts 1 _rbc_pyminor)
  math(EXPR _rbc_pynext "${_rbc_pyminor} + 1")
  set(CPACK_DEBIAN_PACKAGE_DEPENDS
      "python3 (>= ${_rbc_pyver}~), python3 (<< 3.${_rbc_pynext}), python3-numpy, python3-matplotlib, python3-h5py")
endif()
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS
    "libeigen3-dev, nlohmann-json3-dev, libtomlplusplus-dev, libhdf5-openmpi-dev, libopenmpi-dev, cmake, g++")
if(TARGET rbc_ib)
  # OpenBLAS for MUMPS's factorisations (1.6x faster than the reference BLAS with eight cells).
  set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "${CPACK_DEBIAN_PACKAGE_RECOMMENDS}, libdeal.ii-dev, libopenblas0-serial")
endif()
include(CPack)
