#include <rbc/cases/phase.hpp>
#include <rbc/sph/kernel.hpp>
#include <rbc/sph/setup.hpp>

#include <algorithm>
#include <cmath>

namespace rbc::sph {

namespace {

// Points every ~`spacing` of arc length along the curve at distance `d` behind
// the upper wall (outside the fluid; d < 0: in front of it), over one period.
std::vector<Eigen::Vector2d> offset_layer(const cases::ChannelGeometry& g, double d, double spacing) {
  const double length = g.length();
  const int m = std::max(4000, static_cast<int>(100 * length / spacing));
  const double fd = 1e-3 * spacing;
  auto point = [&](double x) -> Eigen::Vector2d {
    const double slope = (g.half_height(x + fd) - g.half_height(x - fd)) / (2 * fd);
    const Eigen::Vector2d n = Eigen::Vector2d(-slope, 1.0).normalized();  // outward normal of the upper wall
    return Eigen::Vector2d(x, g.half_height(x)) + d * n;
  };
  std::vector<double> xs(m + 1), s(m + 1, 0.0);
  Eigen::Vector2d prev = point(0.0);
  for (int k = 0; k <= m; ++k) {
    xs[k] = length * k / m;
    const Eigen::Vector2d q = point(xs[k]);
    if (k > 0) s[k] = s[k - 1] + (q - prev).norm();
    prev = q;
  }
  const int n = std::max(1, static_cast<int>(std::lround(s[m] / spacing)));
  std::vector<Eigen::Vector2d> out;
  out.reserve(n);
  int k = 0;
  for (int i = 0; i < n; ++i) {
    const double target = (i + 0.5) * s[m] / n;
    while (s[k + 1] < target) ++k;
    const double a = (target - s[k]) / (s[k + 1] - s[k]);
    Eigen::Vector2d q = point(xs[k] + a * (xs[k + 1] - xs[k]));
    q.x() = g.wrap_x(q.x());
    out.push_back(q);
  }
  return out;
}

}  // namespace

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
  const int layers = static_cast<int>(std::ceil(wall_depth / lat.dy - 1e-9));
  const bool fitted = g.is_stenosed();
  // Curved walls: the fluid within the kernel support of a wall (as many
  // layers as the wall has) lies on body-fitted layers at (k + 1/2) dy in
  // front of it, the mirror of the wall layers, and the lattice fills the
  // rest from `layers` dy on. A lattice cut at half a spacing from a curved
  // wall leaves a staircase of gaps there (1.6 % of the area of the CI case
  // at dx = 0.2 um): the particles' volumes then overstate the fluid next
  // to the wall, its friction is underestimated and the flux through the
  // stenosis came out 3.6 % above the converged IB flux, drifting down as
  // the particles slowly filled the gaps (docs/BENCHMARKS.md 17). In the
  // straight parts the layers take the places of the first lattice rows.
  const double fluid_margin = fitted ? layers * lat.dy * (1.0 - 1e-9) : 0.0;
  // Rows beyond the wall layers hold nothing: j from -(layers + 1) to ny + layers.
  const int j0 = -(layers + 1), j1 = ny + layers;
  cases::Phase phase("filling the channel with " + std::to_string(nx) + " x " + std::to_string(ny) + " lattice points");
  for (int j = j0; j <= j1; ++j) {
    phase.tick("row " + std::to_string(j - j0) + " of " + std::to_string(j1 - j0 + 1), (j - j0) / (j1 - j0 + 1.0));
    const double y = -half + (j + 0.5) * lat.dy;
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector2d p((i + 0.5) * lat.dx, y);
      const double sd = g.signed_distance(p);
      if (sd > fluid_margin) {
        lat.fluid.push_back(p);
      } else if (!fitted && sd >= -wall_depth) {
        lat.wall.push_back(p);
        lat.wall_velocity_x.push_back(y > 0.0 ? top_wall_velocity : 0.0);
      }
    }
  }
  if (fitted) {
    // Body-fitted wall layers at (k + 1/2) dy behind each wall (a smooth wall,
    // not a staircase of lattice points), and the fluid's in front of it.
    for (int k = 0; k < layers; ++k) {
      for (const Eigen::Vector2d& q : offset_layer(g, -(k + 0.5) * lat.dy, lat.dx)) {
        if (q.y() < 0.5 * lat.dy) continue;  // a throat narrower than the layers: they would cross
        lat.fluid.push_back(q);
        lat.fluid.emplace_back(q.x(), -q.y());
      }
      for (const Eigen::Vector2d& q : offset_layer(g, (k + 0.5) * lat.dy, lat.dx)) {
        lat.wall.push_back(q);
        lat.wall_velocity_x.push_back(top_wall_velocity);
        lat.wall.emplace_back(q.x(), -q.y());
        lat.wall_velocity_x.push_back(0.0);
      }
    }
  }
  return lat;
}

LatticeCount count_channel(const cases::ChannelGeometry& g, double spacing, double wall_depth) {
  // The same lattice as fill_channel, in doubles (an absurd spacing must not overflow a count).
  const double length = g.length(), h1 = g.inlet_height();
  const double nx = std::max(1.0, std::round(length / spacing));
  const double ny = std::max(1.0, std::round(h1 / spacing));
  const double dx = length / nx, dy = h1 / ny;
  const double layers = std::ceil(wall_depth / dy - 1e-9);
  LatticeCount c;
  c.dx = dx;
  c.dy = dy;
  if (!g.is_stenosed()) {
    c.fluid = nx * ny;
    c.wall = 2.0 * layers * nx;
    return c;
  }
  // Curved walls: the fluid fills the channel's area at one point per dx dy
  // (body-fitted layers near the walls, the lattice beyond), and the
  // body-fitted wall layers are spaced dx along the wall's arc.
  const double columns = std::min(nx, 2e4);
  const double step = length / columns;
  double area = 0.0, arc = 0.0;
  double prev = g.half_height(0.0);
  for (double i = 0.0; i < columns; i += 1.0) {
    const double x = (i + 0.5) * step;
    const double hh = g.half_height(x);
    area += 2.0 * hh * step;
    arc += std::hypot(step, hh - prev);
    prev = hh;
  }
  c.fluid = std::round(area / (dx * dy));
  c.wall = 2.0 * layers * std::round(arc / dx);
  return c;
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
