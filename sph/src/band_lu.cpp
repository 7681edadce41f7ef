#include <rbc/sph/band_lu.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <utility>

namespace rbc::sph {

std::vector<int> BandLu::ring_order(int nodes, int per_node) {
  std::vector<int> node_order;
  node_order.reserve(static_cast<std::size_t>(nodes));
  if (nodes > 0) node_order.push_back(0);
  for (int lo = 1, hi = nodes - 1; lo <= hi; ++lo, --hi) {
    node_order.push_back(lo);
    if (hi != lo) node_order.push_back(hi);
  }
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(nodes) * static_cast<std::size_t>(per_node));
  for (const int k : node_order)
    for (int c = 0; c < per_node; ++c) order.push_back(k * per_node + c);
  return order;
}

std::vector<int> BandLu::inverse(const std::vector<int>& order) {
  std::vector<int> inv(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) inv[static_cast<std::size_t>(order[k])] = static_cast<int>(k);
  return inv;
}

std::pair<int, int> BandLu::bandwidths(const Eigen::SparseMatrix<double>& a, const std::vector<int>& order) {
  const std::vector<int> inv = inverse(order);
  int kl = 0, ku = 0;
  for (int col = 0; col < a.outerSize(); ++col) {
    const int j = inv[static_cast<std::size_t>(col)];
    for (Eigen::SparseMatrix<double>::InnerIterator it(a, col); it; ++it) {
      const int i = inv[static_cast<std::size_t>(it.row())];
      kl = std::max(kl, i - j);
      ku = std::max(ku, j - i);
    }
  }
  return {kl, ku};
}

void BandLu::reset(int n, std::vector<int> order, int kl, int ku) {
  n_ = n;
  kl_ = kl;
  ku_ = ku;
  ld_ = 2 * kl + ku + 1;  // kl rows above the band hold the fill of the row exchanges
  up_ = kl + ku;
  order_ = std::move(order);
  inv_ = inverse(order_);
  ab_.assign(static_cast<std::size_t>(ld_) * static_cast<std::size_t>(n_), 0.0);
}

bool BandLu::factorize(const Eigen::SparseMatrix<double>& a, const std::vector<int>& order, int kl, int ku) {
  reset(static_cast<int>(a.rows()), order, kl, ku);
  for (int col = 0; col < a.outerSize(); ++col)
    for (Eigen::SparseMatrix<double>::InnerIterator it(a, col); it; ++it) {
      const int d = inv_[static_cast<std::size_t>(it.row())] - inv_[static_cast<std::size_t>(col)];
      if (d > kl || -d > ku)
        throw std::invalid_argument("BandLu::factorize: an entry lies outside the bandwidths given");
      add(static_cast<int>(it.row()), col, it.value());
    }
  return factorize();
}

bool BandLu::factorize() {
  const int kl = kl_, ku = ku_, kv = kl + ku;
  pivot_.assign(static_cast<std::size_t>(n_), 0);
  auto at = [this, kv](int i, int j) -> double& {
    return ab_[static_cast<std::size_t>(kv + i - j) + static_cast<std::size_t>(j) * static_cast<std::size_t>(ld_)];
  };
  // dgbtf2: column j's pivot among its kl rows below, the exchange over the
  // columns it reaches (ju), then the multipliers and the rank-one update.
  int ju = 0;
  for (int j = 0; j < n_; ++j) {
    const int km = std::min(kl, n_ - 1 - j);
    double* cj = &at(j, j);  // column j from its diagonal down
    int jp = 0;
    for (int r = 1; r <= km; ++r)
      if (std::abs(cj[r]) > std::abs(cj[jp])) jp = r;
    pivot_[static_cast<std::size_t>(j)] = j + jp;
    if (cj[jp] == 0.0) return false;
    ju = std::max(ju, std::min(j + ku + jp, n_ - 1));
    if (jp != 0)
      for (int c = j; c <= ju; ++c) std::swap(at(j, c), at(j + jp, c));
    const double inv_pivot = 1.0 / cj[0];
    for (int r = 1; r <= km; ++r) cj[r] *= inv_pivot;
    for (int c = j + 1; c <= ju; ++c) {
      double* cc = &at(j, c);  // column c from row j down
      const double t = cc[0];
      if (t == 0.0) continue;
      for (int r = 1; r <= km; ++r) cc[r] -= cj[r] * t;
    }
  }
  // The exchanges fill U only a little beyond ku (a few rows, measured on the
  // cells' B): the factors are packed down to U's last nonzero row, and each
  // column's solve stops at its own, which leaves the results as they were
  // (only exact zeros are skipped) and the solve's reads a third shorter.
  top_.assign(static_cast<std::size_t>(n_), 0);
  int up = 0;
  for (int j = 0; j < n_; ++j) {
    const double* cj = &at(j, j);
    int& top = top_[static_cast<std::size_t>(j)];
    for (int r = std::min(j, kv); r > 0 && top == 0; --r)
      if (cj[-r] != 0.0) top = r;
    up = std::max(up, top);
  }
  const int ld = kl + up + 1;
  for (int j = 0; j < n_; ++j)  // column j's rows kv − up .. kv + kl to up .. up + kl, in place (ld ≤ ld_)
    std::copy_n(&at(j, j) - up, up + kl + 1, ab_.data() + static_cast<std::size_t>(j) * static_cast<std::size_t>(ld));
  ab_.resize(static_cast<std::size_t>(ld) * static_cast<std::size_t>(n_));
  ld_ = ld;
  up_ = up;
  return true;
}

void BandLu::solve(Eigen::Ref<Eigen::VectorXd> x, Eigen::VectorXd& work) const {
  work.resize(n_);
  for (int k = 0; k < n_; ++k) work[k] = x[order_[static_cast<std::size_t>(k)]];
  double* b = work.data();
  // L: the exchanges and multipliers of each column in turn (dgbtrs).
  for (int j = 0; j + 1 < n_; ++j) {
    const int l = pivot_[static_cast<std::size_t>(j)];
    if (l != j) std::swap(b[l], b[j]);
    const int km = std::min(kl_, n_ - 1 - j);
    const double* cj = diagonal(j);
    const double bj = b[j];
    for (int r = 1; r <= km; ++r) b[j + r] -= cj[r] * bj;
  }
  // U, column by column from the last, each to its last nonzero row.
  for (int j = n_ - 1; j >= 0; --j) {
    const double* cj = diagonal(j);
    b[j] /= cj[0];
    const double bj = b[j];
    const int lm = top_[static_cast<std::size_t>(j)];
    for (int r = 1; r <= lm; ++r) b[j - r] -= cj[-r] * bj;
  }
  for (int k = 0; k < n_; ++k) x[order_[static_cast<std::size_t>(k)]] = work[k];
}

}  // namespace rbc::sph
