#pragma once
/// \file
/// \brief LU with partial pivoting of a matrix whose unknowns can be ordered
/// into a narrow band: LAPACK's banded LU (dgbtf2 and dgbtrs, column by
/// column), with the ordering chosen here for a ring.
///
/// The marker preconditioner of the immersed coupling factorises, every step
/// and for every cell, B = I + K G over the cell's markers (linear_solver.cpp).
/// B couples markers within a few places round the membrane, so in the
/// markers' order it is a band closed into a ring. Numbered zigzag round the
/// ring (0, 1, m−1, 2, m−2, …) it is an open band about twice as wide, which
/// this LU factorises in n·kl·(kl + ku) operations and solves in
/// n·(2 kl + ku), with no symbolic analysis and its storage contiguous.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <utility>
#include <vector>

namespace rbc::sph {

/// \brief Banded LU with partial pivoting under a symmetric permutation of the unknowns.
class BandLu {
 public:
  /// The zigzag order of a ring of `nodes` nodes with `per_node` unknowns each
  /// (consecutive per node): new unknown k is old unknown order[k]. Nodes at
  /// distance d round the ring end at most 2d + 1 places apart.
  static std::vector<int> ring_order(int nodes, int per_node);

  /// The inverse of a permutation: old → new for `order`'s new → old.
  static std::vector<int> inverse(const std::vector<int>& order);

  /// The lower and upper bandwidths of `a` in the order `order` (new → old).
  static std::pair<int, int> bandwidths(const Eigen::SparseMatrix<double>& a, const std::vector<int>& order);

  /// Factorises P a Pᵀ, P the permutation `order` (new → old), with
  /// bandwidths `kl`, `ku` (at least bandwidths() of the same pair: an entry
  /// outside them throws std::invalid_argument). False when a pivot column is
  /// zero (the matrix is singular).
  bool factorize(const Eigen::SparseMatrix<double>& a, const std::vector<int>& order, int kl, int ku);

  /// Zeroed storage for an n × n matrix of bandwidths `kl`, `ku` in the order
  /// `order` (new → old), to be filled by add() and then factorize().
  void reset(int n, std::vector<int> order, int kl, int ku);
  /// a(i, j) += v, i and j in a's own numbering. The caller keeps (i, j)
  /// within the bandwidths (not checked: this is the assembly's inner loop).
  void add(int i, int j, double v) {
    const int r = inv_[static_cast<std::size_t>(i)], c = inv_[static_cast<std::size_t>(j)];
    ab_[static_cast<std::size_t>(up_ + r - c) + static_cast<std::size_t>(c) * static_cast<std::size_t>(ld_)] += v;
  }
  /// Factorises what add() put in, once. False when a pivot column is zero.
  bool factorize();

  /// x ← a⁻¹ x, in a's own numbering, after a factorize() that returned
  /// true; `work` is scratch of the same size.
  void solve(Eigen::Ref<Eigen::VectorXd> x, Eigen::VectorXd& work) const;

 private:
  /// Column j of the factors from its diagonal: U's above at negative offsets, L's multipliers below.
  [[nodiscard]] const double* diagonal(int j) const {
    return ab_.data() + static_cast<std::size_t>(up_) + static_cast<std::size_t>(j) * static_cast<std::size_t>(ld_);
  }
  int n_ = 0, kl_ = 0, ku_ = 0, ld_ = 0;
  int up_ = 0;              ///< rows above the diagonal stored: kl + ku until factorize(), then U's last nonzero's
  std::vector<double> ab_;  ///< LAPACK's band storage: (i, j) at ab_[up + i − j + j · ld]
  std::vector<int> top_;    ///< U's last nonzero row above the diagonal, column by column
  std::vector<int> pivot_;  ///< row j swapped with pivot_[j] at step j (new numbering)
  std::vector<int> order_;  ///< new → old
  std::vector<int> inv_;    ///< old → new
};

}  // namespace rbc::sph
