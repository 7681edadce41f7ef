#include "hdf5_attributes.hpp"

#include <rbc/io/atomic_file.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/version.hpp>

#include <stdexcept>
#include <vector>

namespace rbc::io::detail {

bool write_text_attribute(hid_t object, const std::string& name, const std::string& value) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  if (type < 0) return false;
  bool ok = H5Tset_size(type, H5T_VARIABLE) >= 0 && H5Tset_cset(type, H5T_CSET_UTF8) >= 0;
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attr = ok && space >= 0 ? H5Acreate2(object, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT) : -1;
  const char* text = value.c_str();
  ok = attr >= 0 && H5Awrite(attr, type, &text) >= 0;
  if (attr >= 0) H5Aclose(attr);
  if (space >= 0) H5Sclose(space);
  H5Tclose(type);
  return ok;
}

void write_hdf5_atomic(const std::filesystem::path& path, const std::function<void(hid_t file)>& fill,
                       std::size_t userblock, const std::function<void(std::vector<char>& image)>& seal) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  if (fapl < 0 || H5Pset_fapl_core(fapl, std::size_t{1} << 20, 0) < 0) {
    if (fapl >= 0) H5Pclose(fapl);
    throw std::runtime_error("HDF5: cannot set up an in-memory file for " + path.string());
  }
  const hid_t fcpl = H5Pcreate(H5P_FILE_CREATE);
  if (fcpl < 0 || (userblock > 0 && H5Pset_userblock(fcpl, userblock) < 0)) {
    if (fcpl >= 0) H5Pclose(fcpl);
    H5Pclose(fapl);
    throw std::runtime_error("HDF5: cannot reserve the header of " + path.string());
  }
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl, fapl);
  H5Pclose(fcpl);
  H5Pclose(fapl);
  if (f < 0) throw std::runtime_error("HDF5: cannot create " + path.string() + " (in memory)");
  std::vector<char> image;
  try {
    fill(f);
    if (H5Fflush(f, H5F_SCOPE_GLOBAL) < 0) throw std::runtime_error("HDF5: cannot flush " + path.string());
    const ssize_t n = H5Fget_file_image(f, nullptr, 0);
    if (n <= 0) throw std::runtime_error("HDF5: no file image of " + path.string());
    image.resize(static_cast<std::size_t>(n));
    if (H5Fget_file_image(f, image.data(), image.size()) != n)
      throw std::runtime_error("HDF5: cannot read the file image of " + path.string());
  } catch (...) {
    H5Fclose(f);
    throw;
  }
  if (H5Fclose(f) < 0) throw std::runtime_error("HDF5: cannot close " + path.string() + " (in memory)");
  if (seal) seal(image);
  write_text_atomic(path, std::string_view(image.data(), image.size()));
}

bool stamp_version(hid_t file) {
  return write_text_attribute(file, "rbcflow_version", std::string(version())) &&
         write_text_attribute(file, "rbcflow_commit", std::string(git_commit()));
}

}  // namespace rbc::io::detail

namespace rbc::io {

void annotate_hdf5(const std::filesystem::path& file,
                   const std::vector<std::pair<std::string, std::string>>& attributes,
                   const std::vector<std::pair<std::string, std::string>>& units) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error("HDF5: cannot open " + file.string() + " to annotate it");
  std::string failed;
  if (!detail::stamp_version(f)) failed = "the version attributes";
  for (const auto& [k, v] : attributes) {
    if (failed.empty() && !detail::write_text_attribute(f, k, v)) failed = "the attribute " + k;
  }
  for (const auto& [name, unit] : units) {
    if (!failed.empty()) break;
    const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
    if (d < 0 || !detail::write_text_attribute(d, "units", unit)) failed = "the units of dataset " + name;
    if (d >= 0) H5Dclose(d);
  }
  if (H5Fclose(f) < 0 && failed.empty()) failed = "(closing)";
  if (!failed.empty()) throw std::runtime_error("HDF5: " + file.string() + ": cannot write " + failed);
}

}  // namespace rbc::io
