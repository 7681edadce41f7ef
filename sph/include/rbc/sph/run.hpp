#pragma once
/// \file
/// \brief A complete SPH run of a scene with the shared output contract
/// (io/contract.hpp): case.used.toml, timeseries.csv, fields.h5 + fields.xdmf,
/// profile.csv, summary.json and PNG plots.

#include <rbc/cases/scene.hpp>

#include <filesystem>
#include <functional>
#include <string>

namespace rbc::sph {

struct RunOptions {
  std::filesystem::path out;
  bool progress = true;  ///< progress line with ETA on stderr
  /// Draws the PNGs from the finished folder (the app passes the Python plotter).
  std::function<void(const std::filesystem::path&)> plot;
};

struct RunResult {
  std::string status;  ///< "completed" or "unstable"
  std::string message;
  double wall_time_s = 0.0;
  long steps = 0;
  int particles = 0;
  double particle_steps_per_s = 0.0;
};

/// \brief Runs the scene to time.end. Never throws for a numerical failure: a
/// blow-up gives status "unstable", a message saying what, where and when, and
/// the last good state in last_good.h5/.xdmf.
[[nodiscard]] RunResult run(const cases::Scene& scene, const RunOptions& options);

}  // namespace rbc::sph
