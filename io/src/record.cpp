#include <rbc/io/record.hpp>

#include "hdf5_attributes.hpp"

#include <hdf5.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>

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

// The record header in the file's first kHeader bytes (HDF5's userblock).
constexpr std::size_t kHeader = 512;
constexpr std::string_view kMagic = "rbcflow record 1\n";

std::uint64_t fnv1a(std::string_view bytes) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ULL;
  }
  return h;
}

std::string header_text(std::string_view payload) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.*spayload %zu\nfnv1a64 %016llx\n", static_cast<int>(kMagic.size()), kMagic.data(),
                payload.size(), static_cast<unsigned long long>(fnv1a(payload)));
  return buf;
}

std::string read_bytes(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path.string() + ": no such file");
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) throw std::runtime_error(path.string() + ": cannot be read");
  return bytes;
}

// Opens a record image read-only in memory, after checking its header and hash;
// throws naming the file when it is damaged or not HDF5. The core driver takes
// the image from the superblock on, as it gave it (the userblock stays out).
Handle open_record(std::string_view bytes, const std::string& name) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (const auto why = record_image_problem(bytes)) throw std::runtime_error(name + ": " + *why);
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (fapl.id < 0 || H5Pset_fapl_core(fapl.id, std::size_t{1} << 20, 0) < 0 ||
      H5Pset_file_image(fapl.id, const_cast<char*>(bytes.data() + kHeader), bytes.size() - kHeader) < 0) {
    throw std::runtime_error(name + ": cannot set up an in-memory file");
  }
  // A name no file has: the core driver refuses an image named after an existing file.
  Handle f(H5Fopen("rbcflow record image (in memory)", H5F_ACC_RDONLY, fapl.id), H5Fclose);
  if (f.id < 0) throw std::runtime_error(name + ": not an HDF5 file past its header (corrupt?)");
  return f;
}

}  // namespace

const std::vector<double>& Record::real(const std::string& name) const { return find(reals, name, "array"); }
const std::vector<long long>& Record::integer(const std::string& name) const { return find(integers, name, "array"); }
double Record::scalar(const std::string& name) const { return find(scalars, name, "scalar"); }
const std::string& Record::text(const std::string& name) const { return find(texts, name, "text"); }

std::optional<std::string> record_image_problem(std::string_view bytes) {
  if (bytes.empty()) return "empty file (cut off?)";
  if (bytes.size() < kHeader || bytes.substr(0, kMagic.size()) != kMagic) {
    if (bytes.size() >= 8 && bytes.substr(0, 8) == "\x89HDF\r\n\x1a\n")
      return std::string(
          "an HDF5 file without an rbcflow record header (written by rbcflow 0.2.0 or earlier, or not "
          "by rbcflow); it cannot be resumed, start the run anew");
    return std::string(bytes.size() < kHeader ? "too short for an rbcflow record (cut off?)"
                                              : "not an rbcflow record (no header)");
  }
  const std::string_view payload = bytes.substr(kHeader);
  const std::string_view header = bytes.substr(0, kHeader);
  const std::string expected = header_text(payload);
  if (header.substr(0, expected.size()) != expected ||
      header.find_first_not_of('\0', expected.size()) != std::string_view::npos) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "damaged: its contents (%zu bytes) do not match its header's size and hash",
                  payload.size());
    return std::string(buf);
  }
  return std::nullopt;
}

void write_record_atomic(const std::filesystem::path& path, const Record& r) {
  // The core driver's image starts at the superblock; the file reserves the
  // userblock before it (base address kHeader), so the header is put in front.
  auto seal = [](std::vector<char>& image) {
    const std::string head = header_text(std::string_view(image.data(), image.size()));
    image.insert(image.begin(), kHeader, '\0');
    std::memcpy(image.data(), head.data(), head.size());
  };
  detail::write_hdf5_atomic(
      path,
      [&](hid_t f) {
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
      },
      kHeader, seal);
}

Record read_record(const std::filesystem::path& path) { return parse_record(read_bytes(path), path.string()); }

Record parse_record(std::string_view bytes, const std::string& file) {
  Handle f = open_record(bytes, file);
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
    throw std::runtime_error(file + ": not a valid record: " + e.what());
  }
  return r;
}

std::string read_record_text(const std::filesystem::path& path, const std::string& name) {
  const std::string bytes = read_bytes(path);
  Handle f = open_record(bytes, path.string());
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
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(fnv1a(text)));
  return buf;
}

}  // namespace rbc::io
