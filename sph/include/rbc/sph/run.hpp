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
  bool resume = false;   ///< continue from out/checkpoint.h5 (scene must be out/case.used.toml)
  /// Draws the PNGs from the finished folder (the app passes the Python plotter).
  std::function<void(const std::filesystem::path&)> plot;
};

struct RunResult {
  std::string status;  ///< "completed", "unstable" or "interrupted"
  int signal = 0;      ///< the signal that interrupted the run
  std::string message;
  double wall_time_s = 0.0;
  long steps = 0;
  int particles = 0;
  double particle_steps_per_s = 0.0;
};

/// \brief Runs the scene to time.end. Never throws for a numerical failure: a
/// blow-up gives status "unstable", a message saying what, where and when, and
/// the last good state in last_good.h5/.xdmf and last_good_checkpoint.h5.
/// Checkpoints (checkpoint.h5, atomic) are written every
/// output.checkpoint_interval, at the end, and on SIGINT/SIGTERM, which stop
/// the run with status "interrupted". Throws std::runtime_error for a
/// checkpoint that cannot be resumed (corrupt, other version, other case).
[[nodiscard]] RunResult run(const cases::Scene& scene, const RunOptions& options);

}  // namespace rbc::sph
