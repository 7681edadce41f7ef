#pragma once
/// \file
/// \brief The exact Jacobian ∂F/∂x of the membrane forces, for implicit time
/// integration (the linearisation F(x + δx) ≈ F(x) + J δx).
///
/// Unknowns are interleaved, (x_0, y_0, x_1, y_1, …): entry (2i + c, 2j + d) is
/// ∂F_i,c / ∂x_j,d. J = −∇²E is symmetric. Stretching and bending reach two
/// nodes either side and the area term's curvature part one; they form the
/// banded part. The area term's other part, −κ g gᵀ with g = ∇s and
/// κ = K_s/s_e², couples every node to every other and is kept as a rank-one
/// factor (apply it with the Sherman–Morrison formula, or densely).
///
/// Stretching and area are differentiated by hand; bending by forward-mode
/// automatic differentiation (Eigen's AutoDiffScalar) of the analytic
/// gradient of tan²(θ/2), so every entry is exact to round-off.

#include <rbc/membrane/membrane.hpp>

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace rbc::membrane {

/// \brief J = band − kappa · g gᵀ (see the file comment).
struct ForceJacobian {
  Eigen::SparseMatrix<double> band;  ///< 2N × 2N, symmetric
  double kappa = 0.0;                ///< K_s / s_e²
  Eigen::VectorXd g;                 ///< ∇s, interleaved

  /// \brief The whole Jacobian as a dense matrix (for small N and for tests).
  [[nodiscard]] Eigen::MatrixXd dense() const;
  /// \brief J v.
  [[nodiscard]] Eigen::VectorXd apply(const Eigen::VectorXd& v) const;
};

/// \brief The exact Jacobian of Membrane::forces at x. Nodes at a fold
/// (θ = ±π exactly, where the bending energy is infinite) contribute no
/// bending entries, as they contribute no bending force.
[[nodiscard]] ForceJacobian force_jacobian(const Membrane& m, const Nodes& x);

/// \brief ∇s of the enclosed polygon area, interleaved (2N).
[[nodiscard]] Eigen::VectorXd area_gradient(const Nodes& x);

}  // namespace rbc::membrane
