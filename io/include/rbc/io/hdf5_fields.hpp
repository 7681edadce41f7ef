#pragma once
/// \file
/// \brief Particle fields in HDF5 with an XDMF sidecar (opens in ParaView).
///
/// One file `fields.h5` holds a group `/step_NNNNNN` per snapshot with the
/// datasets `position` (n×3, z = 0), and any number of per-particle scalars
/// (n) and vectors (n×3). `fields.xdmf` is rewritten atomically after each
/// snapshot and describes a temporal collection of polyvertex grids.

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

namespace rbc::io {

/// \brief One snapshot's data: positions plus named fields.
struct ParticleSnapshot {
  double time = 0.0;
  const Eigen::Matrix2Xd* positions = nullptr;
  std::vector<std::pair<std::string, const Eigen::VectorXd*>> scalars;
  std::vector<std::pair<std::string, const Eigen::Matrix2Xd*>> vectors;
};

/// \brief Writes snapshots to `<dir>/<stem>.h5` and `<dir>/<stem>.xdmf`.
class ParticleFieldWriter {
 public:
  /// Starts a new file, unless `keep` (then call resume()).
  ParticleFieldWriter(std::filesystem::path dir, std::string stem = "fields", bool keep = false);
  /// \brief Appends one snapshot (the HDF5 file is closed again afterwards, so
  /// everything written so far is on disk).
  void write(const ParticleSnapshot& s);
  [[nodiscard]] int count() const { return static_cast<int>(entries_.size()); }
  /// \brief For a resumed run: adopts the snapshots already in the file up to
  /// time t_max, deletes any later ones, and continues after them.
  void resume(double t_max);

 private:
  struct Entry {
    double time;
    std::string group;
    long n;
    std::vector<std::string> scalars, vectors;
  };
  void write_xdmf() const;

  std::filesystem::path dir_;
  std::string stem_;
  std::vector<Entry> entries_;
};

}  // namespace rbc::io
