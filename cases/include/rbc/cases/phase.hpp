#pragma once
/// \file
/// \brief The phase a run is in (filling the channel, relaxing the rest shape,
/// building the mesh, time stepping), for two users: a phase that takes long
/// shows progress on stderr, so a slow start is not mistaken for a hang; and
/// an allocation that fails is reported as "out of memory while <phase>".
///
/// Phases nest (the innermost is current) and live on the thread that sets up
/// a run; worker threads only read `current_phase()` after they have joined.

#include <chrono>
#include <string>

namespace rbc::cases {

class Phase {
 public:
  /// \param what names the phase as a sentence continues it: "relaxing the rest shape of 88 nodes"
  explicit Phase(std::string what);
  ~Phase();
  Phase(const Phase&) = delete;
  Phase& operator=(const Phase&) = delete;

  /// \brief Reports `detail` ("120000 iterations, max|F| 3e-7 N/m") when the
  /// phase has run over two seconds, at most every five; cheap otherwise.
  void tick(const std::string& detail);
  /// \brief As tick, with the fraction done (0..1) for an ETA.
  void tick(const std::string& detail, double fraction);

  /// \brief Whether phases print at all (`--quiet` turns them off; on by default).
  static void set_reporting(bool on);

 private:
  [[nodiscard]] bool due();
  std::string what_;
  const Phase* outer_;
  std::chrono::steady_clock::time_point start_, last_;
  int exceptions_;  // uncaught exceptions when the phase began
  bool printed_ = false;
};

/// \brief The innermost open phase ("setting up the run" when none is), or,
/// after an exception unwound phases, the innermost one it left: what a catch
/// block names as the phase that failed.
[[nodiscard]] std::string current_phase();

}  // namespace rbc::cases
