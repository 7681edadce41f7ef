cmake_minimum_required(VERSION 3.22)
project(rbcflow VERSION 0.2.0 LANGUAGES C CXX
        DESCRIPTION "A red blood cell through a stenosed capillary: SPH product, deal.II IB reference")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# The libraries are linked into the Python module (python/) as well as the
# programs, so they are position independent; without semantic interposition
# -fPIC keeps the same inlining as the executables' default -fPIE.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options(-fno-semantic-interposition)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RBC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(RBC_BUILD_BENCHMARKS "Build the benchmark programs" ON)
option(RBC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RBC_FUZZ "Build the libFuzzer target of the case reader (clang, with ASan/UBSan)" OFF)
if(RBC_SANITIZE OR RBC_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(RBC_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
set(RBC_WITH_IB "AUTO" CACHE STRING "Build the deal.II immersed-boundary reference: AUTO, ON or OFF")
set_property(CACHE RBC_WITH_IB PROPERTY STRINGS AUTO ON OFF)

# ---- dependencies (all Debian packages; tools/quickstart.sh installs them) --
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
include(cmake/Hdf5OpenMpi.cmake)   # the Open MPI HDF5 that deal.II links, for every target

# ---- warnings ---------------------------------------------------------------
add_library(rbc_warnings INTERFACE)
# -Wno-restrict (GCC): GCC 12 reports `"literal" + std::string` as an overlapping memcpy,
# a known false positive (GCC bug 105329).
target_compile_options(rbc_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       -Wno-sign-conversion $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>)

# The fuzz build is the case reader and the checkpoint reader (clang + libFuzzer).
if(RBC_FUZZ)
  add_subdirectory(shared_membrane)
  add_subdirectory(io)
  add_subdirectory(cases)
  add_subdirectory(tests/fuzz)
  return()
endif()
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

# ---- the libraries, in dependency order -------------------------------------
add_subdirectory(shared_membrane)   # rbc_membrane : Eigen only
add_subdirectory(io)                # rbc_io       : generic file formats (CSV, HDF5 records and fields, snapshot lists)
add_subdirectory(cases)             # rbc_cases    : reader, units, geometry (membrane)
add_subdirectory(run)               # rbc_run      : the run driver and its outputs (io + cases + membrane)
add_subdirectory(sph)               # rbc_sph      : core (membrane + cases) and its run adapter
add_subdirectory(comparison)        # rbc_comparison : output contract + io only

# The deal.II reference is optional: SPH users build without it.
set(RBC_HAVE_IB OFF)
if(NOT RBC_WITH_IB STREQUAL "OFF")
  find_package(deal.II 9.4 QUIET HINTS ${DEAL_II_DIR} $ENV{DEAL_II_DIR})
  if(deal.II_FOUND)
    set(RBC_HAVE_IB ON)
    message(STATUS "rbcflow: deal.II ${DEAL_II_PACKAGE_VERSION} found: building the IB reference")
  elseif(RBC_WITH_IB STREQUAL "ON")
    message(FATAL_ERROR "RBC_WITH_IB=ON but deal.II 9.4 was not found (apt-get install libdeal.ii-dev)")
  else()
    message(STATUS "rbcflow: deal.II not found: the IB reference (--method ib) is not built")
  endif()
endif()
if(RBC_HAVE_IB)
  add_subdirectory(ib_reference)
endif()

add_subdirectory(apps/rbcflow)
add_subdirectory(python)            # the Python package rbcflow (+ rbcflow._core with pybind11)

if(RBC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RBC_BUILD_BENCHMARKS)
  add_subdirectory(tools/bench)
endif()

include(cmake/Install.cmake)   # install rules, find_package(rbcflow) export, the .deb (CPack)

