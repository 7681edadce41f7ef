#pragma once
// HDF5 attributes shared by the io writers (not part of rbc_io's interface).

#include <hdf5.h>

#include <string>

namespace rbc::io::detail {

/// \brief Writes a string attribute (variable-length UTF-8: h5py reads it as str) on an HDF5 object; false on failure.
bool write_text_attribute(hid_t object, const std::string& name, const std::string& value);

/// \brief Stamps a file's root with `rbcflow_version` and `rbcflow_commit`; false on failure.
bool stamp_version(hid_t file);

}  // namespace rbc::io::detail
