#pragma once
/// \file
/// \brief Positions in the channel, periodic in x with period L (MODEL.md §3).
/// The one place the wrapping is written; every site that wraps calls these.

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

}  // namespace rbc::cases
