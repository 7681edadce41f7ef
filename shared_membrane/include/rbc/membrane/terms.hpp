#pragma once
/// \file
/// \brief The three energy terms of the 2D spring-network membrane (MODEL.md §1).
///
/// Each term is a small parameter struct with a `const` energy and an exact
/// force (minus the analytic gradient of that energy). The core is unit-free:
/// it works in whatever consistent units the caller uses (SI everywhere in
/// rbcflow). Nodes form a closed ring stored column-wise in a 2×N matrix.

#include <Eigen/Core>

#include <optional>

namespace rbc::membrane {

/// Node positions (or velocities, or forces) of a closed ring: column i is node i.
using Nodes = Eigen::Matrix2Xd;

/// \brief A fold: a turning angle so close to ±π that tan²(θ/2) is (nearly) singular.
struct FoldReport {
  int node = -1;       ///< index of the node with the largest |θ|
  double angle = 0.0;  ///< its turning angle θ in radians
};

/// \brief Stretching: E_l = ½ K_l Σ_i ((l_i − l0)/l0)², spring i joins node i and i+1.
struct StretchingTerm {
  double kl = 0.0;  ///< K_l, energy per unit depth
  double l0 = 0.0;  ///< rest length of every spring

  [[nodiscard]] double energy(const Nodes& x) const;
  /// Adds −∂E_l/∂x to `f` and returns E_l.
  double add_forces(const Nodes& x, Nodes& f) const;
};

/// \brief Bending: E_b = ½ K_b Σ_i tan²(θ_i/2), θ_i the turning angle at node i.
///
/// With a = x_i − x_{i−1}, b = x_{i+1} − x_i: tan(θ/2) = (a×b)/(|a||b| + a·b),
/// which is exact and avoids any inverse trigonometric function.
struct BendingTerm {
  double kb = 0.0;  ///< K_b, energy per unit depth
  /// |θ| beyond this is reported as a fold (the run has failed); the force is
  /// still finite there. Default 0.95π, where tan²(θ/2) ≈ 162.
  double fold_angle = 0.95 * 3.14159265358979323846;

  [[nodiscard]] double energy(const Nodes& x) const;
  /// Adds −∂E_b/∂x to `f`, returns E_b. Nodes with |θ| > fold_angle are
  /// reported through `fold` (the worst one); a node at exactly θ = π, where
  /// the energy is infinite, contributes no force rather than NaN.
  double add_forces(const Nodes& x, Nodes& f, std::optional<FoldReport>* fold = nullptr) const;
};

/// \brief Area penalty: E_s = ½ K_s ((s − s_e)/s_e)², s the enclosed polygon area.
struct AreaTerm {
  double ks = 0.0;           ///< K_s, energy per unit depth
  double area_target = 0.0;  ///< s_e

  [[nodiscard]] double energy(const Nodes& x) const;
  /// Adds −∂E_s/∂x to `f` and returns E_s.
  double add_forces(const Nodes& x, Nodes& f) const;
};

/// \brief Turning angle θ_i in (−π, π] at every node (positive = turning left).
[[nodiscard]] Eigen::VectorXd turning_angles(const Nodes& x);

}  // namespace rbc::membrane
