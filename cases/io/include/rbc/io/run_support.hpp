#pragma once
/// \file
/// \brief Pieces of a run driver that both methods share: the progress line
/// with its ETA, and the cell's outputs (shapes.csv, throat_shape.csv,
/// channel.csv, the "cell" block of summary.json).

#include <rbc/cases/channel.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/io/csv.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace rbc::io {

/// \brief How a run is driven (either method).
struct RunOptions {
  std::filesystem::path out;
  bool progress = true;  ///< progress line with ETA on stderr
  bool resume = false;   ///< continue from out/checkpoint.h5 (scene must be out/case.used.toml)
  /// Draws the PNGs from the finished folder (the app passes the Python plotter).
  std::function<void(const std::filesystem::path&)> plot;
};

/// \brief How a run ended, and what it cost.
struct RunResult {
  std::string status;  ///< "completed", "unstable" or "interrupted"
  int signal = 0;      ///< the signal that interrupted the run
  std::string message;
  double wall_time_s = 0.0;
  long steps = 0;
  long long unknowns = 0;          ///< SPH: moving particles; IB: finite-element unknowns
  double unknown_steps_per_s = 0.0;
};

/// \brief "42s", "3m07s", "1h05m".
[[nodiscard]] std::string format_duration(double seconds);

/// \brief A progress line on stderr: redrawn twice a second on a terminal,
/// one line per tenth of the run otherwise (logs stay short).
class Progress {
 public:
  Progress(std::string tag, double t_start, double t_end, bool enabled);
  /// `detail` follows the time and percentage; the ETA comes from the
  /// simulated time per wall second so far.
  void update(double t, const std::string& detail);
  void finish();

 private:
  std::string tag_;
  double t0_, t_end_;
  bool enabled_, tty_;
  int last_decile_;
  std::chrono::steady_clock::time_point start_, last_print_;
};

/// \brief The measured shape of the cell (MODEL.md §5).
struct CellMetrics {
  Eigen::Vector2d centroid{0.0, 0.0};  ///< area centroid, x unwrapped
  double di = 0.0, length = 0.0, height = 0.0;
  double u_cell = 0.0;                 ///< mean x-velocity of the membrane nodes
  double area = 0.0, perimeter = 0.0;
  double gap = 0.0;                    ///< smallest node–wall distance
  [[nodiscard]] std::vector<double> row() const;  ///< in contract::col order (centroid_x … gap)
};

/// \brief Measures the ring `x` (MODEL.md §5); `signed_distance` is the channel's (positive in the fluid).
[[nodiscard]] CellMetrics measure_cell(const Eigen::Matrix2Xd& x, double u_cell,
                                       const std::function<double(const Eigen::Vector2d&)>& signed_distance);

/// \brief The timeseries.csv columns of the cell, in CellMetrics::row order.
[[nodiscard]] std::vector<std::string> cell_columns();

/// \brief The "cell" block of summary.json.
[[nodiscard]] nlohmann::json cell_json(const CellMetrics& m, double area_target, double perimeter_rest);

/// \brief shapes.csv at the requested times, throat_shape.csv once the
/// centroid passes the throat's middle, and channel.csv (the wall outline).
class CellOutputs {
 public:
  CellOutputs(const std::filesystem::path& out, const std::vector<Eigen::Vector2d>& upper_outline, bool append);
  void keep_shape(double t, const Eigen::Matrix2Xd& nodes);
  /// Writes throat_shape.csv the first time the wrapped centroid x reaches x_throat.
  void keep_throat_shape(double t, const Eigen::Matrix2Xd& nodes, double centroid_x, double x_throat, double length);
  bool throat_done = false;

 private:
  std::filesystem::path out_;
  std::optional<CsvWriter> shapes_;
};

/// \brief profile.csv: u(y) on vertical lines, 101 points each. With a cell,
/// the lines pass through its centroid and 10 um upstream of it; without one,
/// mid-channel (straight, with the start-up series solution as a column) or
/// upstream of the stenosis and in its throat. `probe` gives the velocity at a point.
/// An empty `file` probes every point without writing (the other MPI ranks of
/// a collective probe).
void write_profile(const std::filesystem::path& file, const cases::Scene& scene, const cases::ChannelGeometry& g,
                   std::optional<double> centroid_x, double t,
                   const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& probe);

}  // namespace rbc::io
