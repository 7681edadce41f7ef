#include <rbc/io/atomic_file.hpp>
#include <rbc/io/hdf5_fields.hpp>

#include <hdf5.h>

#include <cstdio>
#include <sstream>
#include <stdexcept>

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

void write_dataset(hid_t group, const std::string& name, const double* data, hsize_t rows, hsize_t cols,
                   const std::filesystem::path& file) {
  const hsize_t dims[2] = {rows, cols};
  H5Handle space{H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr), H5Sclose};
  H5Handle set{H5Dcreate2(group, name.c_str(), H5T_NATIVE_DOUBLE, space.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
               H5Dclose};
  if (set.id < 0 || H5Dwrite(set.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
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

ParticleFieldWriter::ParticleFieldWriter(std::filesystem::path dir, std::string stem, bool keep)
    : dir_(std::move(dir)), stem_(std::move(stem)) {
  if (!keep) std::filesystem::remove(dir_ / (stem_ + ".h5"));
}

void ParticleFieldWriter::resume(double t_max) {
  entries_.clear();
  const auto file = dir_ / (stem_ + ".h5");
  if (!std::filesystem::exists(file)) return;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  H5Handle f{H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose};
  if (f.id < 0) throw std::runtime_error("HDF5: cannot reopen " + file.string());
  std::vector<std::string> groups;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  H5Literate(f.id, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &groups);
  for (const auto& name : groups) {
    H5Handle g{H5Gopen2(f.id, name.c_str(), H5P_DEFAULT), H5Gclose};
    double t = 0.0;
    {
      H5Handle a{H5Aopen(g.id, "time", H5P_DEFAULT), H5Aclose};
      if (a.id < 0 || H5Aread(a.id, H5T_NATIVE_DOUBLE, &t) < 0)
        throw std::runtime_error("HDF5: " + name + " has no time");
    }
    if (t > t_max) {
      H5Ldelete(f.id, name.c_str(), H5P_DEFAULT);
      continue;
    }
    Entry e{t, name, 0, {}, {}};
    std::vector<std::string> sets;
    H5Literate(g.id, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &sets);
    for (const auto& s : sets) {
      H5Handle d{H5Dopen2(g.id, s.c_str(), H5P_DEFAULT), H5Dclose};
      H5Handle sp{H5Dget_space(d.id), H5Sclose};
      hsize_t dims[2] = {0, 0};
      const int rank = H5Sget_simple_extent_dims(sp.id, dims, nullptr);
      if (s == "position") {
        e.n = static_cast<long>(dims[0]);
      } else if (rank == 2) {
        e.vectors.push_back(s);
      } else {
        e.scalars.push_back(s);
      }
    }
    entries_.push_back(std::move(e));
  }
  write_xdmf();
}

void ParticleFieldWriter::write(const ParticleSnapshot& s) {
  const auto file = dir_ / (stem_ + ".h5");
  // Write then rename: the snapshot goes into a copy of the file, which then
  // replaces it, so a process killed mid-write leaves the previous complete file.
  const auto tmp = dir_ / (stem_ + ".h5.tmp");
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors are reported by exceptions, not printed
  const bool exists = std::filesystem::exists(file);
  if (exists) std::filesystem::copy_file(file, tmp, std::filesystem::copy_options::overwrite_existing);
  {
    H5Handle f{exists ? H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT)
                      : H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
               H5Fclose};
    if (f.id < 0) throw std::runtime_error("HDF5: cannot open " + tmp.string());
    char name[32];
    std::snprintf(name, sizeof name, "step_%06d", count());
    H5Handle g{H5Gcreate2(f.id, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    if (g.id < 0) throw std::runtime_error("HDF5: cannot create group " + std::string(name) + " in " + file.string());
    const auto n = static_cast<hsize_t>(s.positions->cols());
    Entry e{s.time, name, static_cast<long>(n), {}, {}};
    write_dataset(g.id, "position", xyz(*s.positions).data(), n, 3, file);
    for (const auto& [label, v] : s.scalars) {
      write_dataset(g.id, label, v->data(), n, 1, file);
      e.scalars.push_back(label);
    }
    for (const auto& [label, v] : s.vectors) {
      write_dataset(g.id, label, xyz(*v).data(), n, 3, file);
      e.vectors.push_back(label);
    }
    {
      const hsize_t one = 1;
      H5Handle sp{H5Screate_simple(1, &one, nullptr), H5Sclose};
      H5Handle a{H5Acreate2(g.id, "time", H5T_NATIVE_DOUBLE, sp.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose};
      H5Awrite(a.id, H5T_NATIVE_DOUBLE, &s.time);
    }
    H5Fflush(f.id, H5F_SCOPE_GLOBAL);
    entries_.push_back(std::move(e));
  }
  std::filesystem::rename(tmp, file);
  write_xdmf();
}

void ParticleFieldWriter::write_xdmf() const {
  std::ostringstream x;
  const std::string h5 = stem_ + ".h5";
  x << "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n <Domain>\n"
    << "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const auto& e : entries_) {
    x << "   <Grid Name=\"" << e.group << "\" GridType=\"Uniform\">\n"
      << "    <Time Value=\"" << e.time << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << e.n << "\" NodesPerElement=\"1\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">\n"
      << "     <DataItem Dimensions=\"" << e.n << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
      << ":/" << e.group << "/position</DataItem>\n    </Geometry>\n";
    for (const auto& s : e.scalars) {
      x << "    <Attribute Name=\"" << s << "\" AttributeType=\"Scalar\" Center=\"Node\">\n"
        << "     <DataItem Dimensions=\"" << e.n << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
        << ":/" << e.group << "/" << s << "</DataItem>\n    </Attribute>\n";
    }
    for (const auto& v : e.vectors) {
      x << "    <Attribute Name=\"" << v << "\" AttributeType=\"Vector\" Center=\"Node\">\n"
        << "     <DataItem Dimensions=\"" << e.n << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
        << ":/" << e.group << "/" << v << "</DataItem>\n    </Attribute>\n";
    }
    x << "   </Grid>\n";
  }
  x << "  </Grid>\n </Domain>\n</Xdmf>\n";
  write_text_atomic(dir_ / (stem_ + ".xdmf"), x.str());
}

}  // namespace rbc::io
