#include "hdf5_attributes.hpp"

#include <rbc/io/atomic_file.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/version.hpp>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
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

void write_hdf5_atomic(const std::filesystem::path& path, const std::function<void(hid_t file)>& fill) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  if (fapl < 0 || H5Pset_fapl_core(fapl, std::size_t{1} << 20, 0) < 0) {
    if (fapl >= 0) H5Pclose(fapl);
    throw std::runtime_error("HDF5: cannot set up an in-memory file for " + path.string());
  }
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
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
  write_text_atomic(path, std::string_view(image.data(), image.size()));
}

bool stamp_version(hid_t file) {
  return write_text_attribute(file, "rbcflow_version", std::string(version())) &&
         write_text_attribute(file, "rbcflow_commit", std::string(git_commit()));
}

}  // namespace rbc::io::detail

namespace rbc::io {

std::map<std::string, Dataset> read_datasets(const std::filesystem::path& file, const std::vector<std::string>& names) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (!std::filesystem::exists(file)) throw std::runtime_error(file.string() + ": no such file");
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error(file.string() + ": not an HDF5 file (corrupt?)");
  std::map<std::string, Dataset> out;
  std::string failed;
  for (const auto& name : names) {
    const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
    if (d < 0) {
      failed = "has no dataset '" + name + "'";
      break;
    }
    const hid_t space = H5Dget_space(d);
    hsize_t dims[2] = {0, 1};
    const int rank = H5Sget_simple_extent_ndims(space);
    Dataset ds;
    if (rank == 1 || rank == 2) {
      H5Sget_simple_extent_dims(space, dims, nullptr);
      ds.rows = dims[0];
      ds.cols = rank == 2 ? dims[1] : 1;
      ds.data.resize(ds.rows * ds.cols);
      if (!ds.data.empty() && H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, ds.data.data()) < 0)
        failed = "cannot read dataset '" + name + "'";
    } else {
      failed = "dataset '" + name + "' is not 1D or 2D";
    }
    if (failed.empty() && H5Aexists(d, "units") > 0) {
      const hid_t a = H5Aopen(d, "units", H5P_DEFAULT);
      const hid_t type = H5Aget_type(a);
      if (H5Tis_variable_str(type) > 0) {
        char* text = nullptr;
        const hid_t mem = H5Tget_native_type(type, H5T_DIR_ASCEND);
        if (H5Aread(a, mem, &text) >= 0 && text != nullptr) {
          ds.units = text;
          H5free_memory(text);
        }
        H5Tclose(mem);
      }
      H5Tclose(type);
      H5Aclose(a);
    }
    H5Sclose(space);
    H5Dclose(d);
    if (!failed.empty()) break;
    out.emplace(name, std::move(ds));
  }
  H5Fclose(f);
  if (!failed.empty()) throw std::runtime_error(file.string() + ": " + failed);
  return out;
}

std::vector<std::pair<double, std::string>> xdmf_snapshots(const std::filesystem::path& xdmf) {
  std::ifstream in(xdmf);
  if (!in) throw std::runtime_error(xdmf.string() + ": cannot be read");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  std::vector<std::pair<double, std::string>> out;
  const std::string time_tag = "<Time Value=\"", hdf_tag = "Format=\"HDF\">";
  for (std::size_t at = text.find(time_tag); at != std::string::npos; at = text.find(time_tag, at + 1)) {
    const std::size_t v = at + time_tag.size();
    const double t = std::stod(text.substr(v, text.find('"', v) - v));
    const std::size_t h = text.find(hdf_tag, v);
    if (h == std::string::npos) throw std::runtime_error(xdmf.string() + ": a snapshot without an HDF5 data item");
    std::size_t b = h + hdf_tag.size();
    while (b < text.size() && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
    out.emplace_back(t, text.substr(b, text.find(':', b) - b));
  }
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  return out;
}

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
