#pragma once
/// \file
/// \brief The 2D cubic-spline kernel (Monaghan & Lattanzio 1985), support 2h.
///
///   W(q) = σ (1 − 3/2 q² + 3/4 q³)   0 ≤ q < 1
///        = σ/4 (2 − q)³               1 ≤ q < 2,   q = r/h, σ = 10/(7π h²)

#include <numbers>

namespace rbc::sph {

class CubicSpline2D {
 public:
  explicit CubicSpline2D(double h) : h_(h), inv_h_(1.0 / h), sigma_(10.0 / (7.0 * std::numbers::pi * h * h)) {}

  [[nodiscard]] double h() const { return h_; }
  [[nodiscard]] double support() const { return 2.0 * h_; }

  /// \brief W(r).
  [[nodiscard]] double w(double r) const {
    const double q = r * inv_h_;
    if (q < 1.0) return sigma_ * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    if (q < 2.0) {
      const double t = 2.0 - q;
      return 0.25 * sigma_ * t * t * t;
    }
    return 0.0;
  }

  /// \brief (1/r) dW/dr, finite at r = 0; ∇_i W_ij = (x_i − x_j) · this.
  [[nodiscard]] double grad_factor(double r) const {
    const double q = r * inv_h_;
    if (q < 1.0) return sigma_ * inv_h_ * inv_h_ * (-3.0 + 2.25 * q);
    if (q < 2.0) {
      const double t = 2.0 - q;
      return -0.75 * sigma_ * inv_h_ * t * t / r;
    }
    return 0.0;
  }

  /// \brief W and (1/r) dW/dr together (one q), the form the pair loop uses.
  void both(double r, double& w, double& f) const {
    const double q = r * inv_h_;
    if (q < 1.0) {
      w = sigma_ * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
      f = sigma_ * inv_h_ * inv_h_ * (-3.0 + 2.25 * q);
    } else if (q < 2.0) {
      const double t = 2.0 - q;
      w = 0.25 * sigma_ * t * t * t;
      f = -0.75 * sigma_ * inv_h_ * t * t / r;
    } else {
      w = 0.0;
      f = 0.0;
    }
  }

 private:
  double h_, inv_h_, sigma_;
};

}  // namespace rbc::sph
