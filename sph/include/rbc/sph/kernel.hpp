#pragma once
/// \file
/// \brief The 2D cubic-spline kernel (Monaghan & Lattanzio 1985), support 2h.
///
///   W(q) = σ (1 − 3/2 q² + 3/4 q³)   0 ≤ q < 1
///        = σ/4 (2 − q)³               1 ≤ q < 2,   q = r/h, σ = 10/(7π h²)

#include <bit>
#include <cstdint>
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

  /// \brief W and (1/r) dW/dr together (one q) for 0 < r, both branches
  /// evaluated and one selected, without a branch on q for the pair pass's loop (where q < 1 or
  /// not is unpredictable in a disordered flow). True when q < 2: then w and f
  /// are w()'s and grad_factor()'s; otherwise they are not the kernel's and are to be ignored.
  bool both_within(double r, double& w, double& f) const {
    const double q = r * inv_h_;
    const double t = 2.0 - q;
    const double w_inner = sigma_ * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    const double f_inner = sigma_ * inv_h_ * inv_h_ * (-3.0 + 2.25 * q);
    const double w_outer = 0.25 * sigma_ * t * t * t;
    const double f_outer = -0.75 * sigma_ * inv_h_ * t * t / r;
    // The selection by bit mask: a conditional on the values let the compiler
    // branch again (it keeps the division to one side of the branch).
    const std::uint64_t inner = -static_cast<std::uint64_t>(q < 1.0);
    w = std::bit_cast<double>((inner & std::bit_cast<std::uint64_t>(w_inner)) |
                              (~inner & std::bit_cast<std::uint64_t>(w_outer)));
    f = std::bit_cast<double>((inner & std::bit_cast<std::uint64_t>(f_inner)) |
                              (~inner & std::bit_cast<std::uint64_t>(f_outer)));
    return q < 2.0;
  }

 private:
  double h_, inv_h_, sigma_;
};

}  // namespace rbc::sph
