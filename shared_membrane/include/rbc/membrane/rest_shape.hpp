#pragma once
/// \file
/// \brief Rest shape: the minimum of E_l + E_b + E_s reached from a circle (MODEL.md §1).

#include <rbc/membrane/membrane.hpp>

#include <functional>
#include <string>

namespace rbc::membrane {

/// \brief When to stop the minimiser.
struct RestShapeOptions {
  /// Converged when max_i |F_i| < force_tolerance · K_l / l0 (a relative
  /// criterion on the force, not an iteration count).
  double force_tolerance = 1e-9;
  int max_iterations = 2'000'000;  ///< a safety net; hitting it is reported as not converged
  /// Called every `progress_every` iterations with the iteration and max_i |F_i| (N/m), so a
  /// long relaxation can show it is alive; empty: silent.
  std::function<void(int iteration, double max_force)> progress;
  int progress_every = 20'000;
};

/// \brief Outcome of the relaxation.
struct RestShapeResult {
  Nodes nodes;             ///< relaxed shape, long axis along y, centroid at the origin
  double energy = 0.0;     ///< E at the minimum
  double max_force = 0.0;  ///< max_i |F_i| at the end
  int iterations = 0;
  bool converged = false;
  /// Empty, or why the relaxation stopped early: a non-finite force, with
  /// the node and the iteration (the result is then not a shape).
  std::string failure;
};

/// \brief Minimises the membrane energy with FIRE (Bitzek et al., PRL 97, 170201, 2006).
///
/// Starting point: a circle of `radius` squeezed by 1 % along x, so that the
/// symmetric saddle of the perfect circle is left towards a biconcave shape
/// whose dimples face ±x. The result is rotated so its long axis is along y and
/// translated so its area centroid is at the origin.
[[nodiscard]] RestShapeResult relax_rest_shape(const Membrane& membrane, double radius,
                                               const RestShapeOptions& options = {});

/// \brief Rotates `x` about its area centroid so the long principal axis is along y,
/// then translates the centroid to the origin.
void orient_long_axis_along_y(Nodes& x);

}  // namespace rbc::membrane
