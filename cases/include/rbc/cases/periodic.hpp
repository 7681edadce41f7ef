#pragma once
/// \file
/// \brief Positions in the channel, periodic in x with period L (MODEL.md §3).
/// The one place the wrapping is written; every site that wraps calls these.

#include <Eigen/Core>

#include <cmath>

namespace rbc::cases {

/// \brief x brought into [0, L) (std::fmod: exact).
[[nodiscard]] inline double wrap_periodic(double x, double length) {
  double w = std::fmod(x, length);
  if (w < 0.0) w += length;
  return w;
}

/// \brief The periodic image of x nearest `centre`.
[[nodiscard]] inline double nearest_image(double x, double centre, double length) {
  return x - length * std::round((x - centre) / length);
}

/// \brief A ring of points (2 × n, e.g. the membrane) shifted by the whole
/// periods that bring its leftmost point into [0, L): how both methods draw
/// the cell inside the channel.
[[nodiscard]] inline Eigen::Matrix2Xd drawn_in_period(Eigen::Matrix2Xd x, double length) {
  x.row(0).array() -= length * std::floor(x.row(0).minCoeff() / length);
  return x;
}

}  // namespace rbc::cases
