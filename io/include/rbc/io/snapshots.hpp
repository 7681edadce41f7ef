#pragma once
/// \file
/// \brief A time series of snapshot files that ParaView opens as one: each
/// snapshot is written as its own files (by whoever owns the data), and this
/// keeps the lists that name them, `name.pvd` (VTK collection of the VTU/PVTU
/// files), `name.xdmf` (XDMF temporal collection of the HDF5 grids) and
/// `name_membrane.pvd` (the polylines). The lists are rewritten atomically
/// after each snapshot, so a snapshot costs the same however many came before
/// and a killed run leaves lists that name only complete files. The entries go
/// into checkpoints, so a resumed run carries on the same lists.

#include <rbc/io/record.hpp>

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

namespace rbc::io {

class SnapshotSeries {
 public:
  /// \brief The files of one snapshot (names relative to the series' folder;
  /// an empty name is not listed).
  struct Entry {
    double t = 0.0;
    std::string vtu;   ///< VTU or PVTU file, listed in name.pvd
    std::string vtp;   ///< polyline VTP file, listed in name_membrane.pvd
    std::string xdmf;  ///< this snapshot's <Grid> element, listed in name.xdmf
  };

  SnapshotSeries(std::filesystem::path dir, std::string name) : dir_(std::move(dir)), name_(std::move(name)) {}

  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }
  [[nodiscard]] const std::string& name() const { return name_; }
  [[nodiscard]] std::size_t size() const { return entries_.size(); }

  /// \brief Adds a snapshot whose files are written; with `write_lists`
  /// (the writing MPI rank) the lists are rewritten.
  void add(Entry e, bool write_lists);
  /// \brief The entries, into a checkpoint record and back.
  void put(Record& r) const;
  void get(const Record& r);

 private:
  void write_lists() const;
  std::filesystem::path dir_;
  std::string name_;
  std::vector<Entry> entries_;
};

/// \brief A VTK collection (.pvd) text listing (time, file) pairs.
[[nodiscard]] std::string pvd_text(const std::vector<std::pair<double, std::string>>& list);

/// \brief Writes polylines (z = 0), each closed back to its first point if
/// `closed`, as VTK PolyData (.vtp, ASCII), atomically; with a `field` name,
/// `values` holds a vector per point of each line.
void write_polylines_vtp(const std::filesystem::path& file, const std::vector<Eigen::Matrix2Xd>& lines, bool closed,
                         const std::string& field = {}, const std::vector<Eigen::Matrix2Xd>& values = {});

/// \brief Writes a closed polyline (a ring of points, z = 0) with one vector
/// field per point as VTK PolyData (.vtp, ASCII), atomically.
void write_ring_vtp(const std::filesystem::path& file, const Eigen::Matrix2Xd& x, const std::string& field,
                    const Eigen::Matrix2Xd& values);

}  // namespace rbc::io
