#include <rbc/io/record.hpp>

#include "hdf5_attributes.hpp"

#include <hdf5.h>

#include <cstdint>
#include <cstdio>

namespace rbc::io {

std::vector<double> flatten(const Eigen::Matrix2Xd& x) { return {x.data(), x.data() + x.size()}; }

Eigen::Matrix2Xd unflatten(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::Matrix2Xd>(v.data(), 2, static_cast<Eigen::Index>(v.size() / 2));
}

namespace {

struct Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  Handle(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id(o.id), close(o.close) { o.id = -1; }
  Handle& operator=(Handle&&) = delete;
  ~Handle() {
    if (id >= 0) close(id);
  }
};

template <class T>
const T& find(const std::map<std::string, T>& m, const std::string& name, const char* what) {
  const auto it = m.find(name);
  if (it == m.end()) throw std::runtime_error(std::string("record has no ") + what + " '" + name + "'");
  return it->second;
}

void write_array(hid_t g, const std::string& name, hid_t type, const void* data, hsize_t n, const char* units) {
  const hsize_t dims = n;
  Handle space(H5Screate_simple(1, &dims, nullptr), H5Sclose);
  Handle set(H5Dcreate2(g, name.c_str(), type, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (set.id < 0 || (n > 0 && H5Dwrite(set.id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) ||
      !detail::write_text_attribute(set.id, "units", units)) {
    throw std::runtime_error("HDF5: cannot write " + name);
  }
}

template <class T>
std::vector<T> read_array(hid_t g, const std::string& name, hid_t type) {
  Handle set(H5Dopen2(g, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (set.id < 0) throw std::runtime_error("cannot open dataset " + name);
  Handle space(H5Dget_space(set.id), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(space.id);
  std::vector<T> v(static_cast<std::size_t>(n));
  if (n > 0 && H5Dread(set.id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0) {
    throw std::runtime_error("cannot read dataset " + name);
  }
  return v;
}

// Names of the members of a group.
std::vector<std::string> members(hid_t g) {
  std::vector<std::string> names;
  H5Literate(
      g, H5_INDEX_NAME, H5_ITER_INC, nullptr,
      [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->emplace_back(name);
        return 0;
      },
      &names);
  return names;
}

// Opens a record file read-only; throws naming the file when it is missing or not HDF5.
Handle open_record(const std::filesystem::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (!std::filesystem::exists(path)) throw std::runtime_error(path.string() + ": no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error(path.string() + ": not an HDF5 file (corrupt?)");
  Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (f.id < 0) throw std::runtime_error(path.string() + ": cannot open (corrupt?)");
  return f;
}

}  // namespace

const std::vector<double>& Record::real(const std::string& name) const { return find(reals, name, "array"); }
const std::vector<long long>& Record::integer(const std::string& name) const { return find(integers, name, "array"); }
double Record::scalar(const std::string& name) const { return find(scalars, name, "scalar"); }
const std::string& Record::text(const std::string& name) const { return find(texts, name, "text"); }

void write_record_atomic(const std::filesystem::path& path, const Record& r) {
  detail::write_hdf5_atomic(path, [&](hid_t f) {
    bool stamped = detail::stamp_version(f);
    for (const auto& [k, v] : r.attributes) stamped = stamped && detail::write_text_attribute(f, k, v);
    if (!stamped) throw std::runtime_error("cannot write the root attributes of " + path.string());
    for (const auto& [group, kind] : {std::pair{"reals", 0}, {"integers", 1}, {"scalars", 2}, {"texts", 3}}) {
      Handle g(H5Gcreate2(f, group, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      if (kind == 0) {
        for (const auto& [k, v] : r.reals) write_array(g.id, k, H5T_NATIVE_DOUBLE, v.data(), v.size(), "SI");
      } else if (kind == 1) {
        for (const auto& [k, v] : r.integers) write_array(g.id, k, H5T_NATIVE_LLONG, v.data(), v.size(), "1");
      } else if (kind == 2) {
        for (const auto& [k, v] : r.scalars) write_array(g.id, k, H5T_NATIVE_DOUBLE, &v, 1, "SI");
      } else {
        for (const auto& [k, v] : r.texts) write_array(g.id, k, H5T_NATIVE_CHAR, v.data(), v.size(), "text");
      }
    }
  });
}

Record read_record(const std::filesystem::path& path) {
  Handle f = open_record(path);
  Record r;
  try {
    for (const char* group : {"reals", "integers", "scalars", "texts"}) {
      Handle g(H5Gopen2(f.id, group, H5P_DEFAULT), H5Gclose);
      if (g.id < 0) throw std::runtime_error(std::string("missing group /") + group);
      for (const auto& name : members(g.id)) {
        const std::string_view gs(group);
        if (gs == "reals")
          r.reals[name] = read_array<double>(g.id, name, H5T_NATIVE_DOUBLE);
        else if (gs == "integers")
          r.integers[name] = read_array<long long>(g.id, name, H5T_NATIVE_LLONG);
        else if (gs == "scalars")
          r.scalars[name] = read_array<double>(g.id, name, H5T_NATIVE_DOUBLE).at(0);
        else {
          const auto c = read_array<char>(g.id, name, H5T_NATIVE_CHAR);
          r.texts[name] = std::string(c.begin(), c.end());
        }
      }
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": not a valid record: " + e.what());
  }
  return r;
}

std::string read_record_text(const std::filesystem::path& path, const std::string& name) {
  Handle f = open_record(path);
  Handle g(H5Gopen2(f.id, "texts", H5P_DEFAULT), H5Gclose);
  if (g.id < 0) throw std::runtime_error(path.string() + ": not a valid record: missing group /texts");
  try {
    const auto c = read_array<char>(g.id, name, H5T_NATIVE_CHAR);
    return {c.begin(), c.end()};
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
}

std::string fingerprint(const std::string& text) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace rbc::io
