#pragma once
/// \file
/// \brief The progress line of a run, with its ETA.

#include <chrono>
#include <string>

namespace rbc::run {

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

}  // namespace rbc::run
