#pragma once
/// \file
/// \brief Particle fields in HDF5 with an XDMF sidecar (opens in ParaView).
///
/// Each snapshot is its own file `<stem>_NNNNN.h5` with the datasets
/// `position` (n×3, z = 0), `vertices` (0 … n−1, 32-bit: the polyvertex
/// connectivity, without which ParaView's Xdmf3 readers make no cells and draw
/// nothing) and any number of per-particle scalars (n) and vectors (n×3) and
/// integers (n, 32-bit), each with a `units` attribute, and root attributes `time` (s),
/// `rbcflow_version`, `rbcflow_commit` and the snapshot's own (method, case); `<stem>.xdmf` lists them as a
/// temporal collection of polyvertex grids. A snapshot may carry an outline (a
/// closed polyline, the membrane), written beside it as
/// `<stem>_membrane_NNNNN.vtp` and listed in `<stem>_membrane.pvd`, as the IB
/// reference does. A snapshot file is written under a
/// temporary name and renamed, and the list is rewritten atomically after it,
/// so a killed run leaves only complete files and a list that names only
/// them; and a snapshot costs the same however many came before (the earlier
/// files are never opened again).

#include <Eigen/Core>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace rbc::io {

/// \brief One snapshot's data: positions plus named fields.
struct ParticleSnapshot {
  double time = 0.0;
  const Eigen::Matrix2Xd* positions = nullptr;
  std::vector<std::pair<std::string, const Eigen::VectorXd*>> scalars;
  std::vector<std::pair<std::string, const Eigen::Matrix2Xd*>> vectors;
  std::vector<std::pair<std::string, const Eigen::VectorXi*>> integers;  ///< written as 32-bit integers
  const Eigen::Matrix2Xd* outline = nullptr;                             ///< a closed polyline (the membrane), or none
  const Eigen::Matrix2Xd* outline_velocity = nullptr;                    ///< its nodes' velocity (with outline)
  /// Several cells: every ring as its own closed polyline of one outline file
  /// (instead of `outline`), each with its nodes' velocity.
  const std::vector<Eigen::Matrix2Xd>* rings = nullptr;
  const std::vector<Eigen::Matrix2Xd>* ring_velocities = nullptr;
  /// The unit of every scalar, vector and integer field by name ("Pa", "m/s", "1"), written
  /// as the dataset's `units` attribute (position: "m"); a field without one is an error.
  std::vector<std::pair<std::string, std::string>> units;
  /// Text attributes of the file's root (the method, the case text); the version and
  /// commit are always added.
  std::vector<std::pair<std::string, std::string>> attributes;
};

/// \brief Writes snapshots to `<dir>/<stem>_NNNNN.h5`, listed in `<dir>/<stem>.xdmf`.
class ParticleFieldWriter {
 public:
  /// Starts a new series (removing the files of an earlier one of the same
  /// stem), unless `keep` (then call resume()).
  ParticleFieldWriter(std::filesystem::path dir, std::string stem = "fields", bool keep = false);
  /// \brief Appends one snapshot as its own file (closed before this returns).
  void write(const ParticleSnapshot& s);
  [[nodiscard]] int count() const { return static_cast<int>(entries_.size()); }
  /// \brief For a resumed run: adopts the snapshot files already there up to
  /// time t_max, deletes any later ones, and continues after them.
  void resume(double t_max);
  /// \brief One snapshot alone: `<dir>/<stem>.h5` and `<dir>/<stem>.xdmf`
  /// (and `<dir>/<stem>_membrane.vtp` with an outline).
  static void write_single(const std::filesystem::path& dir, const std::string& stem, const ParticleSnapshot& s);

 private:
  struct Entry {
    double time;
    std::string file;  ///< the HDF5 file, relative to dir_
    long n;
    std::vector<std::string> scalars, vectors, integers;
    std::string outline;  ///< the outline's VTP file, relative to dir_, or empty
  };
  [[nodiscard]] std::vector<std::filesystem::path> series_files() const;
  [[nodiscard]] std::vector<std::filesystem::path> outline_files() const;
  [[nodiscard]] std::string outline_name(const std::string& h5) const;
  static Entry write_file(const std::filesystem::path& dir, const std::string& file, const std::string& outline,
                          const ParticleSnapshot& s);
  // The lists: <stem>.xdmf, and <stem>_membrane.pvd when a snapshot has an outline.
  void write_lists() const;
  static void write_xdmf(const std::filesystem::path& path, const std::vector<Entry>& entries);

  std::filesystem::path dir_;
  std::string stem_;
  std::vector<Entry> entries_;
};

/// \brief A dataset read back as doubles: rows × cols, row-major (cols = 1 for one value per row).
struct Dataset {
  std::size_t rows = 0, cols = 0;
  std::vector<double> data;
  std::string units;  ///< its `units` attribute, or empty
  [[nodiscard]] double at(std::size_t r, std::size_t c = 0) const { return data[r * cols + c]; }
};

/// \brief Reads root datasets of an HDF5 file (any numeric type, converted to double);
/// throws std::runtime_error naming the file and a dataset that is missing or not 1D/2D.
[[nodiscard]] std::map<std::string, Dataset> read_datasets(const std::filesystem::path& file,
                                                           const std::vector<std::string>& names);

/// \brief The snapshots an XDMF temporal collection lists (rbcflow's SPH fields or
/// deal.II's): (time, HDF5 file as written, relative to the XDMF file), in time order;
/// throws naming the file when it cannot be read.
[[nodiscard]] std::vector<std::pair<double, std::string>> xdmf_snapshots(const std::filesystem::path& xdmf);

/// \brief Annotates an existing HDF5 file (one written by another library, such as
/// deal.II's field files): root attributes `rbcflow_version`, `rbcflow_commit` and
/// `attributes`, and a `units` attribute on each named root dataset; throws naming the
/// file (and a dataset that is not there).
void annotate_hdf5(const std::filesystem::path& file,
                   const std::vector<std::pair<std::string, std::string>>& attributes,
                   const std::vector<std::pair<std::string, std::string>>& units);

}  // namespace rbc::io
