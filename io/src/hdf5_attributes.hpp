#pragma once
// HDF5 attributes shared by the io writers (not part of rbc_io's interface).

#include <hdf5.h>

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace rbc::io::detail {

/// \brief Writes a string attribute (variable-length UTF-8: h5py reads it as str) on an HDF5 object; false on failure.
bool write_text_attribute(hid_t object, const std::string& name, const std::string& value);

/// \brief Builds an HDF5 file in memory (the core driver, no backing store), lets
/// `fill` write its contents, then writes the file's image to `path` through a temporary
/// and a rename (io::write_text_atomic). A full disk or the file-size limit therefore
/// fails in rbcflow's own write, with its reason, and never inside HDF5 (whose
/// clean-up at exit crashes on a file it could not close). `fill` throws on failure.
/// With `userblock` > 0 the file starts with that many bytes HDF5 leaves alone,
/// and `seal` may write them (a header over the rest of the image) before it is written.
void write_hdf5_atomic(const std::filesystem::path& path, const std::function<void(hid_t file)>& fill,
                       std::size_t userblock = 0, const std::function<void(std::vector<char>& image)>& seal = {});

/// \brief Stamps a file's root with `rbcflow_version` and `rbcflow_commit`; false on failure.
bool stamp_version(hid_t file);

}  // namespace rbc::io::detail
