#pragma once
/// \file
/// \brief Quantities with units: the only place in rbcflow where units are parsed.
///
/// "2.8 um", "0.85 ms", "1e7 Pa/m", "1e-3 Pa s", "1000 kg/m^3": a number,
/// optionally followed by a unit expression of factors joined by ' ', '*' or
/// '/', each factor a (prefixed) unit with an optional integer power ("m^3",
/// "m3", "s^-1"). Values are converted to SI. A bare number is SI.

#include <stdexcept>
#include <string>
#include <string_view>

namespace rbc::cases {

/// \brief Exponents of length, mass and time.
struct Dimension {
  int length = 0;
  int mass = 0;
  int time = 0;
  friend bool operator==(const Dimension&, const Dimension&) = default;
};

namespace dim {
inline constexpr Dimension none{0, 0, 0};
inline constexpr Dimension length{1, 0, 0};
inline constexpr Dimension area{2, 0, 0};
inline constexpr Dimension time{0, 0, 1};
inline constexpr Dimension velocity{1, 0, -1};
inline constexpr Dimension density{-3, 1, 0};
inline constexpr Dimension viscosity{-1, 1, -1};          // Pa·s
inline constexpr Dimension pressure_gradient{-2, 1, -2};  // Pa/m
inline constexpr Dimension energy_per_depth{1, 1, -2};    // J/m = N
inline constexpr Dimension force_per_depth{0, 1, -2};     // N/m
inline constexpr Dimension pressure{-1, 1, -2};
}  // namespace dim

/// \brief A value in SI with its dimension.
struct Quantity {
  double value = 0.0;
  Dimension dimension;
};

/// \brief Thrown for a malformed number or unit; the message says what was expected.
class UnitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// \brief Parses "number [unit]" into SI. Throws UnitError.
[[nodiscard]] Quantity parse_quantity(std::string_view text);

/// \brief `si_value` written in `unit` (e.g. "9.8 um"), with the shortest
/// digits that parse_quantity reads back as exactly `si_value` (for units that
/// are powers of ten of SI, i.e. all but minutes).
[[nodiscard]] std::string format_quantity(double si_value, std::string_view unit);

/// \brief Human-readable SI form of a dimension, e.g. "m", "kg m^-1 s^-1".
[[nodiscard]] std::string to_string(const Dimension& d);

}  // namespace rbc::cases
