#pragma once
/// \file
/// \brief Initial particles: a lattice cut by the channel walls.

#include <rbc/cases/channel.hpp>

#include <Eigen/Core>

#include <vector>

namespace rbc::sph {

/// \brief Lattice points of a channel: fluid inside, wall layers behind each wall.
struct ChannelLattice {
  std::vector<Eigen::Vector2d> fluid;
  std::vector<Eigen::Vector2d> wall;
  std::vector<double> wall_velocity_x;  ///< prescribed wall velocity of each wall point
  double dx = 0.0;                      ///< spacing along x (L / round(L/dx), so the lattice tiles the period)
  double dy = 0.0;  ///< spacing along y (h1 / round(h1/dx), so the straight walls sit midway between rows)
};

/// \brief Fills the channel. The spacings are adjusted (by less than half a
/// spacing over the period or the inlet height) so that the lattice tiles the
/// period and both straight walls lie exactly midway between the last fluid row
/// and the first wall row.
/// \param wall_depth thickness of the wall layer (at least the kernel support)
/// \param top_wall_velocity x-velocity prescribed on the upper wall (plane Couette)
[[nodiscard]] ChannelLattice fill_channel(const cases::ChannelGeometry& g, double spacing, double wall_depth,
                                          double top_wall_velocity = 0.0);

/// \brief How many points fill_channel would place, from the geometry alone
/// (no lattice is built; O(columns) work, columns sampled beyond 2e4): exact
/// for a straight channel, within a few per cent where the walls are curved.
struct LatticeCount {
  double fluid = 0.0;
  double wall = 0.0;
  double dx = 0.0, dy = 0.0;  ///< the spacings fill_channel adjusts to (ChannelLattice::dx, dy)
};
[[nodiscard]] LatticeCount count_channel(const cases::ChannelGeometry& g, double spacing, double wall_depth);

/// \brief Σ_j W(|r_j|) over an infinite rectangular lattice (dx, dy), self included:
/// the summation density of a full lattice is m times this.
[[nodiscard]] double lattice_kernel_sum(double dx, double dy, double h);

}  // namespace rbc::sph
