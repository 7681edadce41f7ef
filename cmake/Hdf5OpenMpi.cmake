# deal.II on Debian links the Open MPI build of HDF5. One process must never
# load two HDF5 libraries, so every rbcflow target uses that same build, found
# by its fixed Debian location (override with -DRBC_HDF5_ROOT=...).
set(RBC_HDF5_ROOT "/usr/lib/x86_64-linux-gnu/hdf5/openmpi" CACHE PATH
    "Prefix of the Open MPI HDF5 build (holds libhdf5.so and include/)")
find_package(MPI REQUIRED COMPONENTS C)
find_library(RBC_HDF5_LIBRARY NAMES hdf5 PATHS ${RBC_HDF5_ROOT} ${RBC_HDF5_ROOT}/lib NO_DEFAULT_PATH)
find_path(RBC_HDF5_INCLUDE_DIR NAMES hdf5.h
          PATHS ${RBC_HDF5_ROOT}/include /usr/include/hdf5/openmpi NO_DEFAULT_PATH)
if(NOT RBC_HDF5_LIBRARY OR NOT RBC_HDF5_INCLUDE_DIR)
  message(FATAL_ERROR "Open MPI HDF5 not found under ${RBC_HDF5_ROOT} (apt-get install libhdf5-openmpi-dev)")
endif()
add_library(rbc_hdf5 INTERFACE)
target_include_directories(rbc_hdf5 SYSTEM INTERFACE ${RBC_HDF5_INCLUDE_DIR})
target_link_libraries(rbc_hdf5 INTERFACE ${RBC_HDF5_LIBRARY} MPI::MPI_C)
message(STATUS "rbcflow: HDF5 (Open MPI build): ${RBC_HDF5_LIBRARY}")
