#include <rbc/io/atomic_file.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/io/snapshots.hpp>

#include "hdf5_attributes.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace rbc::io {

namespace {

// Closes an HDF5 handle on scope exit.
struct H5Handle {
  hid_t id;
  herr_t (*close)(hid_t);
  ~H5Handle() {
    if (id >= 0) close(id);
  }
};

template <class T>
void write_dataset(hid_t group, const std::string& name, const T* data, hsize_t rows, hsize_t cols,
                   const std::string& units, const std::filesystem::path& file) {
  const hsize_t dims[2] = {rows, cols};
  const hid_t type = std::is_same_v<T, int> ? H5T_NATIVE_INT : H5T_NATIVE_DOUBLE;
  H5Handle space{H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr), H5Sclose};
  H5Handle set{H5Dcreate2(group, name.c_str(), type, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose};
  if (set.id < 0 || H5Dwrite(set.id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0 ||
      !detail::write_text_attribute(set.id, "units", units)) {
    throw std::runtime_error("HDF5: cannot write dataset " + name + " in " + file.string());
  }
}

// n×3 row-major buffer with z = 0 from a 2×n column-major matrix.
std::vector<double> xyz(const Eigen::Matrix2Xd& m) {
  std::vector<double> b(static_cast<std::size_t>(m.cols()) * 3, 0.0);
  for (Eigen::Index i = 0; i < m.cols(); ++i) {
    b[3 * i] = m(0, i);
    b[3 * i + 1] = m(1, i);
  }
  return b;
}

}  // namespace

namespace {

// The files <dir>/<prefix>NNNNN<suffix> (five or more digits), in name order.
std::vector<std::filesystem::path> numbered_files(const std::filesystem::path& dir, const std::string& prefix,
                                                  const std::string& suffix) {
  std::vector<std::filesystem::path> out;
  if (!std::filesystem::is_directory(dir)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() < prefix.size() + suffix.size() + 5 || name.compare(0, prefix.size(), prefix) != 0 ||
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
    if (digits.find_first_not_of("0123456789") == std::string::npos) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::vector<std::filesystem::path> ParticleFieldWriter::series_files() const {
  return numbered_files(dir_, stem_ + "_", ".h5");
}

std::vector<std::filesystem::path> ParticleFieldWriter::outline_files() const {
  return numbered_files(dir_, stem_ + "_membrane_", ".vtp");
}

std::string ParticleFieldWriter::outline_name(const std::string& h5) const {
  // <stem>_NNNNN.h5 -> <stem>_membrane_NNNNN.vtp
  return stem_ + "_membrane_" + h5.substr(stem_.size() + 1, h5.size() - stem_.size() - 4) + ".vtp";
}

ParticleFieldWriter::ParticleFieldWriter(std::filesystem::path dir, std::string stem, bool keep)
    : dir_(std::move(dir)), stem_(std::move(stem)) {
  if (keep) return;
  for (const auto& f : series_files()) std::filesystem::remove(f);
  for (const auto& f : outline_files()) std::filesystem::remove(f);
  std::filesystem::remove(dir_ / (stem_ + "_membrane.pvd"));
  std::filesystem::remove(dir_ / (stem_ + ".h5"));  // the single-file layout of rbcflow 0.1
}

void ParticleFieldWriter::resume(double t_max) {
  entries_.clear();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  for (const auto& file : series_files()) {
    double t = 0.0;
    Entry e{0.0, file.filename().string(), 0, {}, {}, {}, {}};
    {
      H5Handle f{H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
      if (f.id < 0) throw std::runtime_error("HDF5: cannot reopen " + file.string());
      {
        H5Handle a{H5Aopen(f.id, "time", H5P_DEFAULT), H5Aclose};
        if (a.id < 0 || H5Aread(a.id, H5T_NATIVE_DOUBLE, &t) < 0)
          throw std::runtime_error("HDF5: " + file.string() + " has no time");
      }
      std::vector<std::string> sets;
      H5Literate(f.id, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &sets);
      for (const auto& name : sets) {
        H5Handle d{H5Dopen2(f.id, name.c_str(), H5P_DEFAULT), H5Dclose};
        H5Handle sp{H5Dget_space(d.id), H5Sclose};
        hsize_t dims[2] = {0, 0};
        const int rank = H5Sget_simple_extent_dims(sp.id, dims, nullptr);
        H5Handle type{H5Dget_type(d.id), H5Tclose};
        if (name == "position") {
          e.n = static_cast<long>(dims[0]);
        } else if (name == "vertices") {
          continue;
        } else if (H5Tget_class(type.id) == H5T_INTEGER) {
          e.integers.push_back(name);
        } else if (rank == 2) {
          e.vectors.push_back(name);
        } else {
          e.scalars.push_back(name);
        }
      }
    }
    if (t > t_max) {
      std::filesystem::remove(file);
      continue;
    }
    e.time = t;
    if (std::filesystem::exists(dir_ / outline_name(e.file))) e.outline = outline_name(e.file);
    entries_.push_back(std::move(e));
  }
  // Outlines whose snapshot is gone (later than t_max, or killed before its file was renamed).
  for (const auto& f : outline_files()) {
    const std::string name = f.filename().string();
    if (std::none_of(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.outline == name; }))
      std::filesystem::remove(f);
  }
  write_lists();
}

ParticleFieldWriter::Entry ParticleFieldWriter::write_file(const std::filesystem::path& dir, const std::string& name,
                                                           const std::string& outline, const ParticleSnapshot& s) {
  const auto file = dir / name;
  // The outline first: a snapshot file under its final name always has its outline.
  if (s.rings)
    write_polylines_vtp(dir / outline, *s.rings, true, "velocity", *s.ring_velocities);
  else if (s.outline)
    write_ring_vtp(dir / outline, *s.outline, "velocity", *s.outline_velocity);
  // Written in memory, then as one file through a rename: a process killed mid-write
  // leaves no partial file under the final name, a full disk no crash inside HDF5.
  const auto n = static_cast<hsize_t>(s.positions->cols());
  Entry e{s.time, name, static_cast<long>(n), {}, {}, {}, s.outline || s.rings ? outline : std::string()};
  detail::write_hdf5_atomic(file, [&](hid_t f) {
    auto unit_of = [&](const std::string& label) {
      for (const auto& [field, unit] : s.units) {
        if (field == label) return unit;
      }
      throw std::logic_error("particle fields: no unit given for '" + label + "'");
    };
    write_dataset(f, "position", xyz(*s.positions).data(), n, 3, "m", file);
    std::vector<int> vertices(n);
    std::iota(vertices.begin(), vertices.end(), 0);
    write_dataset(f, "vertices", vertices.data(), n, 1, "1", file);
    for (const auto& [label, v] : s.scalars) {
      write_dataset(f, label, v->data(), n, 1, unit_of(label), file);
      e.scalars.push_back(label);
    }
    for (const auto& [label, v] : s.vectors) {
      write_dataset(f, label, xyz(*v).data(), n, 3, unit_of(label), file);
      e.vectors.push_back(label);
    }
    for (const auto& [label, v] : s.integers) {
      write_dataset(f, label, v->data(), n, 1, unit_of(label), file);
      e.integers.push_back(label);
    }
    const hsize_t one = 1;
    H5Handle sp{H5Screate_simple(1, &one, nullptr), H5Sclose};
    H5Handle a{H5Acreate2(f, "time", H5T_NATIVE_DOUBLE, sp.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
    bool ok = a.id >= 0 && H5Awrite(a.id, H5T_NATIVE_DOUBLE, &s.time) >= 0 && detail::stamp_version(f);
    for (const auto& [k, v] : s.attributes) ok = ok && detail::write_text_attribute(f, k, v);
    if (!ok) throw std::runtime_error("HDF5: cannot write the attributes of " + file.string());
  });
  return e;
}

void ParticleFieldWriter::write(const ParticleSnapshot& s) {
  char name[64];
  std::snprintf(name, sizeof name, "_%05d.h5", count());
  const std::string h5 = stem_ + name;
  entries_.push_back(write_file(dir_, h5, outline_name(h5), s));
  write_lists();
}

void ParticleFieldWriter::write_lists() const {
  write_xdmf(dir_ / (stem_ + ".xdmf"), entries_);
  std::vector<std::pair<double, std::string>> outlines;
  for (const Entry& e : entries_) {
    if (!e.outline.empty()) outlines.emplace_back(e.time, e.outline);
  }
  if (!outlines.empty()) write_text_atomic(dir_ / (stem_ + "_membrane.pvd"), pvd_text(outlines));
}

void ParticleFieldWriter::write_single(const std::filesystem::path& dir, const std::string& stem,
                                       const ParticleSnapshot& s) {
  write_xdmf(dir / (stem + ".xdmf"), {write_file(dir, stem + ".h5", stem + "_membrane.vtp", s)});
}

void ParticleFieldWriter::write_xdmf(const std::filesystem::path& path, const std::vector<Entry>& entries) {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n <Domain>\n"
    << "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const Entry& e = entries[k];
    const std::string& h5 = e.file;
    x << "   <Grid Name=\"snapshot_" << k << "\" GridType=\"Uniform\">\n"
      << "    <Time Value=\"" << e.time << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << e.n << "\" NodesPerElement=\"1\">\n"
      << "     <DataItem Dimensions=\"" << e.n << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5
      << ":/vertices</DataItem>\n    </Topology>\n"
      << "    <Geometry GeometryType=\"XYZ\">\n"
      << "     <DataItem Dimensions=\"" << e.n << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
      << ":/position</DataItem>\n    </Geometry>\n";
    for (const auto& s : e.scalars) {
      x << "    <Attribute Name=\"" << s << "\" AttributeType=\"Scalar\" Center=\"Node\">\n"
        << "     <DataItem Dimensions=\"" << e.n << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
        << ":/" << s << "</DataItem>\n    </Attribute>\n";
    }
    for (const auto& s : e.integers) {
      x << "    <Attribute Name=\"" << s << "\" AttributeType=\"Scalar\" Center=\"Node\">\n"
        << "     <DataItem Dimensions=\"" << e.n << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5
        << ":/" << s << "</DataItem>\n    </Attribute>\n";
    }
    for (const auto& v : e.vectors) {
      x << "    <Attribute Name=\"" << v << "\" AttributeType=\"Vector\" Center=\"Node\">\n"
        << "     <DataItem Dimensions=\"" << e.n << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
        << ":/" << v << "</DataItem>\n    </Attribute>\n";
    }
    x << "   </Grid>\n";
  }
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  write_text_atomic(path, x.str());
}

// ---- reading back (rbcflow probe) ------------------------------------------------------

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

}  // namespace rbc::io
