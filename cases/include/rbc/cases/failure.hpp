#pragma once
/// \file
/// \brief A run of a scene that failed numerically: what, where, when. The one
/// failure type of every method (the SPH check, the IB step) and of the run
/// driver that reports it.

#include <Eigen/Core>

#include <cstdio>
#include <optional>
#include <string>

namespace rbc::cases {

struct Failure {
  std::string what;   ///< what went wrong (for the IB, with where)
  double time = 0.0;  ///< s
  long step = 0;
  std::optional<int> particle;         ///< the particle's id, where one particle is at fault
  Eigen::Vector2d position{0.0, 0.0};  ///< where, with `particle`, m

  /// \brief "WHAT at particle I, position (X, Y) um, t = T ms, step N", or
  /// "WHAT (t = T ms, step N)" without a particle.
  [[nodiscard]] std::string message() const {
    char buf[160];
    if (particle) {
      std::snprintf(buf, sizeof buf, " at particle %d, position (%.4g, %.4g) um, t = %.6g ms, step %ld", *particle,
                    position.x() * 1e6, position.y() * 1e6, time * 1e3, step);
    } else {
      std::snprintf(buf, sizeof buf, " (t = %g ms, step %ld)", time * 1e3, step);
    }
    return what + buf;
  }
};

}  // namespace rbc::cases
