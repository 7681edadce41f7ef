#include <rbc/membrane/metrics.hpp>
#include <rbc/membrane/rest_shape.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <string>

namespace rbc::membrane {

namespace {
double max_node_norm(const Nodes& f) { return f.colwise().norm().maxCoeff(); }
}  // namespace

void orient_long_axis_along_y(Nodes& x) {
  const Eigen::Vector2d c = centroid(x);
  x.colwise() -= c;
  const Eigen::Matrix2d m = x * x.transpose();  // second moment of the nodes
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(m);
  const Eigen::Vector2d major = eig.eigenvectors().col(1);  // largest eigenvalue
  // Rotate `major` onto +y.
  const double angle = std::atan2(major.x(), major.y());
  const Eigen::Matrix2d rot = Eigen::Rotation2Dd(angle).toRotationMatrix();
  x = rot * x;
  x.colwise() -= centroid(x);
}

RestShapeResult relax_rest_shape(const Membrane& membrane, double radius, const RestShapeOptions& options) {
  const MembraneParameters& p = membrane.parameters();
  // FIRE works in reduced units: lengths in l0, forces in K_l/l0 (so energies
  // in K_l), unit node masses. Then the stable step is O(1) for any SI scale.
  const double len = p.l0;
  const double force_unit = p.kl / p.l0;

  Nodes x = circle(p.nodes, radius);
  x.row(0) *= 0.99;  // leave the symmetric saddle of the perfect circle
  Nodes v = Nodes::Zero(2, p.nodes);
  Nodes f(2, p.nodes);

  // FIRE parameters as recommended by Bitzek et al. (2006).
  constexpr int n_min = 5;
  constexpr double f_inc = 1.1, f_dec = 0.5, alpha_start = 0.1, f_alpha = 0.99;
  double dt = 0.02;
  const double dt_max = 0.2;
  double alpha = alpha_start;
  int n_positive = 0;

  RestShapeResult r;
  auto reduced_forces = [&](const Nodes& xr) {
    membrane.forces(xr * len, f);
    f /= force_unit;
  };
  Nodes xr = x / len;
  reduced_forces(xr);
  for (r.iterations = 0; r.iterations < options.max_iterations; ++r.iterations) {
    if (!f.allFinite()) {
      Eigen::Index bad = 0;
      while (bad + 1 < f.cols() && f.col(bad).allFinite()) ++bad;
      r.failure = "the membrane force became non-finite at node " + std::to_string(bad) + " after " +
                  std::to_string(r.iterations) + " FIRE iterations (the springs started at " +
                  std::to_string(perimeter(x) / (p.nodes * p.l0)) +
                  " times their rest length; the parameters admit no rest shape near that circle)";
      break;
    }
    r.max_force = max_node_norm(f) * force_unit;
    if (options.progress && r.iterations > 0 && r.iterations % options.progress_every == 0) {
      options.progress(r.iterations, r.max_force);
    }
    if (r.max_force < options.force_tolerance * force_unit) {
      r.converged = true;
      break;
    }
    const double power = (f.array() * v.array()).sum();
    if (power > 0.0) {
      const double vn = v.norm();
      const double fn = f.norm();
      v = (1.0 - alpha) * v + (alpha * vn / fn) * f;
      if (++n_positive > n_min) {
        dt = std::min(dt * f_inc, dt_max);
        alpha *= f_alpha;
      }
    } else {
      xr -= 0.5 * dt * v;  // step back half a step (FIRE 2.0 correction)
      v.setZero();
      dt *= f_dec;
      alpha = alpha_start;
      n_positive = 0;
    }
    // Semi-implicit Euler.
    v += dt * f;
    xr += dt * v;
    reduced_forces(xr);
  }
  r.nodes = xr * len;
  if (!r.failure.empty()) {
    r.max_force = std::numeric_limits<double>::infinity();
    return r;
  }
  orient_long_axis_along_y(r.nodes);
  r.energy = membrane.energy(r.nodes);
  r.max_force = max_node_norm(f) * force_unit;
  return r;
}

}  // namespace rbc::membrane
