#pragma once
/// \file
/// \brief The product of a compressed-row matrix with a vector, each row's sum
/// in the row's own order (bit for bit the plain one-row loop), several rows at
/// a time.
///
/// The implicit step's solves spend most of their time in such products (the
/// pressure's S p and the velocity's S ⊗ I₂ v, about 30 entries a row). The
/// one-row loop waits on every addition for the one before it; summing four
/// rows side by side lets those additions overlap. No bit of any result
/// changes; study A's velocity solves took 5-20 % less time (docs/BENCHMARKS.md 14).

#include <rbc/sph/linear_solver.hpp>

#include <algorithm>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace rbc::sph {

// Rows [r, r + count) of a compressed-row product, y_r = Σ_k val_k x[inner_k]
// for C = 1, and (Σ val_k x[2 inner_k], Σ val_k x[2 inner_k + 1]) into
// y[2r], y[2r + 1] for C = 2 (a scalar matrix applied to both components of
// interleaved unknowns). Each row's sum is added in the row's own order from
// +0, bit for bit the one-row loop's; four rows are summed side by side over
// their common length, so that the additions of different rows overlap instead
// of each waiting for the one before; fewer than four, one by one.
template <int C>
inline void row_product_block(const int* outer, const int* inner, const double* val, const double* x, double* y, int r,
                              int count) {
  static_assert(C == 1 || C == 2);
  if (count < 4) {
    for (int q = r; q < r + count; ++q) {
      double s0 = 0.0, s1 = 0.0;
      for (int k = outer[q]; k < outer[q + 1]; ++k) {
        s0 += val[k] * x[C * inner[k]];
        if constexpr (C == 2) s1 += val[k] * x[2 * inner[k] + 1];
      }
      y[C * q] = s0;
      if constexpr (C == 2) y[2 * q + 1] = s1;
    }
    return;
  }
  const int b0 = outer[r], b1 = outer[r + 1], b2 = outer[r + 2], b3 = outer[r + 3], b4 = outer[r + 4];
  const int common = std::min(std::min(b1 - b0, b2 - b1), std::min(b3 - b2, b4 - b3));
#if defined(__SSE2__)
  if constexpr (C == 2) {  // a row's two sums in one register: each lane's product and sum as the scalar ones
    __m128d s0 = _mm_setzero_pd(), s1 = _mm_setzero_pd(), s2 = _mm_setzero_pd(), s3 = _mm_setzero_pd();
    for (int t = 0; t < common; ++t) {
      s0 = _mm_add_pd(s0, _mm_mul_pd(_mm_set1_pd(val[b0 + t]), _mm_loadu_pd(x + 2 * inner[b0 + t])));
      s1 = _mm_add_pd(s1, _mm_mul_pd(_mm_set1_pd(val[b1 + t]), _mm_loadu_pd(x + 2 * inner[b1 + t])));
      s2 = _mm_add_pd(s2, _mm_mul_pd(_mm_set1_pd(val[b2 + t]), _mm_loadu_pd(x + 2 * inner[b2 + t])));
      s3 = _mm_add_pd(s3, _mm_mul_pd(_mm_set1_pd(val[b3 + t]), _mm_loadu_pd(x + 2 * inner[b3 + t])));
    }
    const __m128d sums[4] = {s0, s1, s2, s3};
    const int begin[5] = {b0, b1, b2, b3, b4};
    for (int q = 0; q < 4; ++q) {  // each row's rest, in its order
      __m128d u = sums[q];
      for (int k = begin[q] + common; k < begin[q + 1]; ++k)
        u = _mm_add_pd(u, _mm_mul_pd(_mm_set1_pd(val[k]), _mm_loadu_pd(x + 2 * inner[k])));
      _mm_storeu_pd(y + 2 * (r + q), u);
    }
    return;
  }
#endif
  double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;  // the first component's four sums
  double c0 = 0.0, c1 = 0.0, c2 = 0.0, c3 = 0.0;  // the second's (C = 2)
  for (int t = 0; t < common; ++t) {
    const int j0 = C * inner[b0 + t], j1 = C * inner[b1 + t], j2 = C * inner[b2 + t], j3 = C * inner[b3 + t];
    const double v0 = val[b0 + t], v1 = val[b1 + t], v2 = val[b2 + t], v3 = val[b3 + t];
    a0 += v0 * x[j0];
    a1 += v1 * x[j1];
    a2 += v2 * x[j2];
    a3 += v3 * x[j3];
    if constexpr (C == 2) {
      c0 += v0 * x[j0 + 1];
      c1 += v1 * x[j1 + 1];
      c2 += v2 * x[j2 + 1];
      c3 += v3 * x[j3 + 1];
    }
  }
  double* const sa[4] = {&a0, &a1, &a2, &a3};
  double* const sc[4] = {&c0, &c1, &c2, &c3};
  const int begin[5] = {b0, b1, b2, b3, b4};
  for (int q = 0; q < 4; ++q) {  // each row's rest, in its order
    double u = *sa[q], w = *sc[q];
    for (int k = begin[q] + common; k < begin[q + 1]; ++k) {
      u += val[k] * x[C * inner[k]];
      if constexpr (C == 2) w += val[k] * x[2 * inner[k] + 1];
    }
    y[C * (r + q)] = u;
    if constexpr (C == 2) y[2 * (r + q) + 1] = w;
  }
}

/// \brief y = A x for a compressed-row A: C = 1, or C = 2 for A ⊗ I₂ on
/// interleaved (x, y) unknowns (y holds 2 × rows). Threads take groups of four
/// rows; each row is summed in its own order, so the result does not depend on
/// the thread count either. A must be compressed (Eigen's makeCompressed(),
/// as every matrix the solvers build is).
template <int C>
void row_product(const SparseMatrix& a, const double* x, double* y) {
  const auto n = static_cast<int>(a.rows());
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  const int groups = (n + 3) / 4;
#pragma omp parallel for schedule(static)
  for (int g = 0; g < groups; ++g) row_product_block<C>(outer, inner, val, x, y, 4 * g, std::min(4, n - 4 * g));
}

}  // namespace rbc::sph
