#pragma once
/// \file
/// \brief The 2D cubic-spline kernel (Monaghan & Lattanzio 1985), support 2h.
///
///   W(q) = σ (1 − 3/2 q² + 3/4 q³)   0 ≤ q < 1
///        = σ/4 (2 − q)³               1 ≤ q < 2,   q = r/h, σ = 10/(7π h²)

#include <bit>
#include <cmath>
#include <cstdint>
#include <numbers>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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
  /// \brief Whether r lies within the support, by both_within()'s test.
  [[nodiscard]] bool within(double r) const { return r * inv_h_ < 2.0; }

  /// \brief both_within(√r2[k], w[k], f[k]) for k < n, returning how many
  /// lie within. On x86-64 two pairs at a time (SSE2, part of every x86-64
  /// CPU), each operation the one both_within() does, in its order: every
  /// result is the same to the bit.
  int values_within(int n, const double* __restrict r2, double* __restrict w, double* __restrict f) const {
    int hits = 0, k = 0;
#if defined(__SSE2__)
    // both_within()'s products of constants, formed as its expressions form them (left to right).
    const __m128d inv_h = _mm_set1_pd(inv_h_), sigma = _mm_set1_pd(sigma_);
    const __m128d one = _mm_set1_pd(1.0), two = _mm_set1_pd(2.0);
    const __m128d c15 = _mm_set1_pd(1.5), c075 = _mm_set1_pd(0.75), c225 = _mm_set1_pd(2.25);
    const __m128d m3 = _mm_set1_pd(-3.0);
    const __m128d f_in = _mm_set1_pd(sigma_ * inv_h_ * inv_h_);
    const __m128d w_out = _mm_set1_pd(0.25 * sigma_);
    const __m128d f_out = _mm_set1_pd(-0.75 * sigma_ * inv_h_);
    for (; k + 1 < n; k += 2) {
      const __m128d r = _mm_sqrt_pd(_mm_loadu_pd(r2 + k));
      const __m128d q = _mm_mul_pd(r, inv_h);
      const __m128d t = _mm_sub_pd(two, q);
      // σ ((1 − (1.5 q) q) + ((0.75 q) q) q)
      const __m128d wi = _mm_mul_pd(sigma, _mm_add_pd(_mm_sub_pd(one, _mm_mul_pd(_mm_mul_pd(c15, q), q)),
                                                      _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(c075, q), q), q)));
      const __m128d fi = _mm_mul_pd(f_in, _mm_add_pd(m3, _mm_mul_pd(c225, q)));  // ((σ/h)/h) (−3 + 2.25 q)
      const __m128d wo = _mm_mul_pd(_mm_mul_pd(_mm_mul_pd(w_out, t), t), t);     // (((σ/4) t) t) t
      const __m128d fo = _mm_div_pd(_mm_mul_pd(_mm_mul_pd(f_out, t), t), r);     // (((−3σ/4)/h) t) t / r
      const __m128d inner = _mm_cmplt_pd(q, one);
      _mm_storeu_pd(w + k, _mm_or_pd(_mm_and_pd(inner, wi), _mm_andnot_pd(inner, wo)));
      _mm_storeu_pd(f + k, _mm_or_pd(_mm_and_pd(inner, fi), _mm_andnot_pd(inner, fo)));
      const int within = _mm_movemask_pd(_mm_cmplt_pd(q, two));
      hits += (within & 1) + (within >> 1);
    }
#endif
    for (; k < n; ++k) hits += static_cast<int>(both_within(std::sqrt(r2[k]), w[k], f[k]));
    return hits;
  }

 private:
  double h_, inv_h_, sigma_;
};

}  // namespace rbc::sph
