#include <rbc/io/atomic_file.hpp>
#include <rbc/io/snapshots.hpp>

#include <sstream>

namespace rbc::io {

void SnapshotSeries::add(Entry e, bool write) {
  entries_.push_back(std::move(e));
  if (write) write_lists();
}

void SnapshotSeries::put(Record& r) const {
  std::vector<double>& times = r.reals[name_ + ".times"];
  times.clear();
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    times.push_back(entries_[i].t);
    const std::string k = name_ + "." + std::to_string(i);
    r.texts[k + ".pvtu"] = entries_[i].vtu;
    r.texts[k + ".vtp"] = entries_[i].vtp;
    r.texts[k + ".xdmf"] = entries_[i].xdmf;
  }
}

void SnapshotSeries::get(const Record& r) {
  entries_.clear();
  const std::vector<double>& times = r.real(name_ + ".times");
  for (std::size_t i = 0; i < times.size(); ++i) {
    const std::string k = name_ + "." + std::to_string(i);
    entries_.push_back({times[i], r.text(k + ".pvtu"), r.text(k + ".vtp"), r.text(k + ".xdmf")});
  }
}

std::string pvd_text(const std::vector<std::pair<double, std::string>>& list) {
  std::ostringstream os;
  os << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" ByteOrder=\"LittleEndian\">\n"
     << "  <Collection>\n";
  os.precision(12);
  for (const auto& [t, file] : list) {
    os << "    <DataSet timestep=\"" << t << "\" group=\"\" part=\"0\" file=\"" << file << "\"/>\n";
  }
  os << "  </Collection>\n</VTKFile>\n";
  return os.str();
}

void SnapshotSeries::write_lists() const {
  std::vector<std::pair<double, std::string>> vtu, vtp;
  std::string xdmf =
      "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n  <Domain>\n"
      "    <Grid Name=\"CellTime\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const Entry& e : entries_) {
    if (!e.vtu.empty()) vtu.emplace_back(e.t, e.vtu);
    if (!e.vtp.empty()) vtp.emplace_back(e.t, e.vtp);
    xdmf += e.xdmf;
  }
  xdmf += "    </Grid>\n  </Domain>\n</Xdmf>\n";
  if (!vtu.empty()) write_text_atomic(dir_ / (name_ + ".pvd"), pvd_text(vtu));
  write_text_atomic(dir_ / (name_ + ".xdmf"), xdmf);
  if (!vtp.empty()) write_text_atomic(dir_ / (name_ + "_membrane.pvd"), pvd_text(vtp));
}

void write_polylines_vtp(const std::filesystem::path& file, const std::vector<Eigen::Matrix2Xd>& lines, bool closed,
                         const std::string& field, const std::vector<Eigen::Matrix2Xd>& values) {
  Eigen::Index n = 0;
  for (const auto& l : lines) n += l.cols();
  std::ostringstream f;
  f << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\">\n<PolyData>\n"
    << "<Piece NumberOfPoints=\"" << n << "\" NumberOfLines=\"" << lines.size() << "\">\n<Points>\n"
    << "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  f.precision(10);
  for (const auto& l : lines) {
    for (Eigen::Index k = 0; k < l.cols(); ++k) f << l(0, k) << ' ' << l(1, k) << " 0\n";
  }
  f << "</DataArray>\n</Points>\n";
  if (!field.empty()) {
    f << "<PointData Vectors=\"" << field << "\">\n"
      << "<DataArray type=\"Float64\" Name=\"" << field << "\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const auto& v : values) {
      for (Eigen::Index k = 0; k < v.cols(); ++k) f << v(0, k) << ' ' << v(1, k) << " 0\n";
    }
    f << "</DataArray>\n</PointData>\n";
  }
  f << "<Lines>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  Eigen::Index first = 0, offset = 0;
  std::ostringstream offsets;
  for (const auto& l : lines) {
    const Eigen::Index m = l.cols();
    for (Eigen::Index k = 0; k < m; ++k) f << first + k << ' ';
    if (closed && m > 0) f << first << ' ';
    offset += m + (closed && m > 0 ? 1 : 0);
    offsets << (first > 0 ? " " : "") << offset;
    first += m;
  }
  f << "\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">" << offsets.str()
    << "</DataArray>\n</Lines>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  write_text_atomic(file, f.str());
}

void write_ring_vtp(const std::filesystem::path& file, const Eigen::Matrix2Xd& x, const std::string& field,
                    const Eigen::Matrix2Xd& v) {
  write_polylines_vtp(file, {x}, true, field, {v});
}

}  // namespace rbc::io
