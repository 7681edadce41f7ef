#include <rbc/sph/kernel.hpp>
#include <rbc/sph/setup.hpp>

#include <cmath>

namespace rbc::sph {

ChannelLattice fill_channel(const cases::ChannelGeometry& g, double spacing, double wall_depth,
                            double top_wall_velocity) {
  ChannelLattice lat;
  const double length = g.length();
  const int nx = std::max(1, static_cast<int>(std::lround(length / spacing)));
  lat.dx = length / nx;
  // An integer number of rows across the inlet, y = −h1/2 + (j + 1/2) dy, so
  // both straight walls lie exactly midway between a fluid and a wall row.
  const double half = 0.5 * g.inlet_height();
  const int ny = std::max(1, static_cast<int>(std::lround(g.inlet_height() / spacing)));
  lat.dy = g.inlet_height() / ny;
  const int jmax = ny + static_cast<int>(std::ceil(wall_depth / lat.dy)) + 1;
  for (int j = -jmax; j <= jmax; ++j) {
    const double y = -half + (j + 0.5) * lat.dy;
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector2d p((i + 0.5) * lat.dx, y);
      const double sd = g.signed_distance(p);
      if (sd > 0.0) {
        lat.fluid.push_back(p);
      } else if (sd >= -wall_depth) {
        lat.wall.push_back(p);
        lat.wall_velocity_x.push_back(y > 0.0 ? top_wall_velocity : 0.0);
      }
    }
  }
  return lat;
}

double lattice_kernel_sum(double dx, double dy, double h) {
  const CubicSpline2D k(h);
  const int nx = static_cast<int>(std::ceil(k.support() / dx)) + 1;
  const int ny = static_cast<int>(std::ceil(k.support() / dy)) + 1;
  double s = 0.0;
  for (int j = -ny; j <= ny; ++j) {
    for (int i = -nx; i <= nx; ++i) s += k.w(std::hypot(i * dx, j * dy));
  }
  return s;
}

}  // namespace rbc::sph
