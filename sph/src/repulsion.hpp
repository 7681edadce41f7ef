#pragma once
// The penetration-control repulsion of the SPH solver (simulation.cpp), in
// one place for the explicit forces and the implicit step's stiffness.
//
// Lennard-Jones-like, acting closer than r0 (r the distance):
//   a(r) = D (q⁴ − q²) / r² · r_vec,   q² = r0² / r²,   D = c0²,
// an acceleration along r_vec (away from the wall particle or the membrane
// segment) of magnitude g(r) = D (r0⁴/r⁵ − r0²/r³), which is zero at r0.
// Its normal stiffness k = −dg/dr = D (5 q⁴ − 3 q²) / r² is positive
// everywhere inside r0 (q² > 1).

namespace rbc::sph::repulsion {

/// a(r) / r: the acceleration per unit of the offset vector r_vec (r² < r0²).
[[nodiscard]] inline double acceleration(double d_rep, double r0_sq, double r2) {
  const double q2 = r0_sq / r2;
  return d_rep * (q2 * q2 - q2) / r2;
}

/// −dg/dr, the stiffness along the offset (r² < r0²).
[[nodiscard]] inline double stiffness(double d_rep, double r0_sq, double r2) {
  const double q2 = r0_sq / r2;
  return d_rep * (5.0 * q2 * q2 - 3.0 * q2) / r2;
}

}  // namespace rbc::sph::repulsion
