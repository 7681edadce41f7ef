#include <rbc/sph/linear_solver.hpp>

#include <rbc/sph/band_lu.hpp>
#include <rbc/sph/row_product.hpp>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/LU>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseLU>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <span>
#include <tuple>

namespace rbc::sph {

namespace {

// Marker–fluid weights above which the markers' maps P and Pᵀ run over
// threads (a few cells' worth; one cell's 1 800 cost less than the threads).
constexpr std::size_t kThreadedWeights = 4096;

// Inverts a 2 × 2 block stored row-major in place: (a b; c d)⁻¹ = (d −b; −c a)/(ad − bc);
// a singular block falls back to its diagonal.
void invert_pair(double* e) {
  const double a00 = e[0], a01 = e[1], a10 = e[2], a11 = e[3];
  const double det = a00 * a11 - a01 * a10;
  if (det != 0.0 && std::abs(det) > 1e-14 * std::abs(a00 * a11)) {
    e[0] = a11 / det;
    e[1] = -a01 / det;
    e[2] = -a10 / det;
    e[3] = a00 / det;
  } else {
    e[0] = a00 != 0.0 ? 1.0 / a00 : 1.0;
    e[1] = e[2] = 0.0;
    e[3] = a11 != 0.0 ? 1.0 / a11 : 1.0;
  }
}

// For n unknowns: the block holding each and its place in it ({−1, −1}: none), and each block's matrix, zeroed.
void index_blocks(const CoupledBlocks& blocks, std::size_t n, std::vector<std::pair<int, int>>& where,
                  std::vector<Eigen::MatrixXd>& dense) {
  where.assign(n, {-1, -1});
  dense.resize(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto nb = static_cast<Eigen::Index>(blocks[b].size());
    dense[b] = Eigen::MatrixXd::Zero(nb, nb);
    for (std::size_t k = 0; k < blocks[b].size(); ++k)
      where[static_cast<std::size_t>(blocks[b][k])] = {static_cast<int>(b), static_cast<int>(k)};
  }
}

// Overwrites x on each coupled block's unknowns with solve_one(j, b on block j),
// that block's solve of b.
template <class Rhs, class SolveOne>
void solve_blocks(const CoupledBlocks& blocks, const Rhs& b, Eigen::VectorXd& x, SolveOne&& solve_one) {
  Eigen::VectorXd bb;
  for (std::size_t j = 0; j < blocks.size(); ++j) {
    const CoupledBlock& block = blocks[j];
    if (block.empty()) continue;
    bb.resize(static_cast<Eigen::Index>(block.size()));
    for (std::size_t k = 0; k < block.size(); ++k) bb[static_cast<Eigen::Index>(k)] = b[block[k]];
    const Eigen::VectorXd xb = solve_one(j, bb);
    for (std::size_t k = 0; k < block.size(); ++k) x[block[k]] = xb[static_cast<Eigen::Index>(k)];
  }
}

// Eigen preconditioner for interleaved (x, y) unknowns: each pair (2q, 2q + 1)
// is inverted as its 2 × 2 diagonal block (a wall repulsion ties a particle's
// two components), except on disjoint blocks of unknowns whose submatrices
// are factorised densely, each alone (their couplings to the rest are left out).
class BlockJacobi {
 public:
  using StorageIndex = int;
  enum { ColsAtCompileTime = Eigen::Dynamic, MaxColsAtCompileTime = Eigen::Dynamic };
  BlockJacobi() = default;
  void set_blocks(const CoupledBlocks& b) { blocks_ = b; }
  template <class M>
  BlockJacobi& analyzePattern(const M&) {
    return *this;
  }
  template <class M>
  BlockJacobi& factorize(const M& a) {
    const Eigen::Index n = a.rows();
    pairs_.assign(static_cast<std::size_t>(2 * n + 2), 0.0);  // row r: (A_r,2q, A_r,2q+1), q = r / 2
    std::vector<std::pair<int, int>> where;
    std::vector<Eigen::MatrixXd> dense;
    index_blocks(blocks_, static_cast<std::size_t>(n), where, dense);
    for (Eigen::Index r = 0; r < a.outerSize(); ++r) {
      for (typename M::InnerIterator it(a, r); it; ++it) {
        const auto row = it.row(), col = it.col();
        if (row / 2 == col / 2 && (n % 2 == 0 || row < n - 1))
          pairs_[static_cast<std::size_t>(2 * row + col % 2)] += it.value();
        const auto [br, pr] = where[static_cast<std::size_t>(row)];
        const auto [bc, pc] = where[static_cast<std::size_t>(col)];
        if (br >= 0 && br == bc) dense[static_cast<std::size_t>(br)](pr, pc) += it.value();
      }
    }
    // Invert each pair's block in place: (a b; c d)⁻¹ = (d −b; −c a)/(ad − bc); a single
    // trailing unknown (odd n) or a singular block falls back to the diagonal.
    for (Eigen::Index q = 0; 2 * q < n; ++q) {
      double* e = pairs_.data() + 4 * q;
      if (2 * q + 1 >= n) {
        const double d = a.coeff(2 * q, 2 * q);
        e[0] = d != 0.0 ? 1.0 / d : 1.0;
        continue;
      }
      invert_pair(e);
    }
    lu_.resize(blocks_.size());
    for (std::size_t b = 0; b < blocks_.size(); ++b)
      if (!blocks_[b].empty()) lu_[b].compute(dense[b]);
    return *this;
  }
  template <class M>
  BlockJacobi& compute(const M& a) {
    return factorize(a);
  }
  template <class Rhs>
  Eigen::VectorXd solve(const Rhs& b) const {
    const Eigen::Index n = b.size();
    Eigen::VectorXd x(n);
    for (Eigen::Index q = 0; 2 * q < n; ++q) {
      const double* e = pairs_.data() + 4 * q;
      if (2 * q + 1 >= n) {
        x[2 * q] = e[0] * b[2 * q];
        continue;
      }
      x[2 * q] = e[0] * b[2 * q] + e[1] * b[2 * q + 1];
      x[2 * q + 1] = e[2] * b[2 * q] + e[3] * b[2 * q + 1];
    }
    solve_blocks(blocks_, b, x,
                 [&](std::size_t j, const Eigen::VectorXd& bb) -> Eigen::VectorXd { return lu_[j].solve(bb); });
    return x;
  }
  [[nodiscard]] Eigen::ComputationInfo info() const { return Eigen::Success; }

 private:
  CoupledBlocks blocks_;
  std::vector<double> pairs_;                             ///< the inverted 2 × 2 blocks, row-major, 4 per pair
  std::vector<Eigen::PartialPivLU<Eigen::MatrixXd>> lu_;  ///< one per coupled block
};

// Two-level preconditioner for a symmetric positive definite M-matrix-like
// system (the implicit step's pressure: an SPH Laplacian plus a small mass
// term). Jacobi CG needs O(√κ) iterations because the smooth, long modes
// along the channel converge slowly; a coarse space of aggregates carries
// them. Additive, so that one application costs no product with A and stays
// symmetric positive definite (a sum of two such operators):
//   z = D⁻¹ b + P A_c⁻¹ Pᵀ b,
// P the piecewise-constant prolongation of the aggregates (plain aggregation,
// Vaněk, Mandel & Brezina 1996: a root and its strong neighbours when all are
// still free, then the rest joined to their strongest aggregated neighbour),
// A_c = Pᵀ A P factorised by sparse LDLᵀ. Measured on study A's pressure
// (docs/BENCHMARKS.md §14): 23 CG iterations instead of 81; the
// multiplicative form (Jacobi before and after the coarse solve) took 13 but
// two more products with A each, and was slower.
class TwoLevel {
 public:
  void factorize(const SparseMatrix& a) {
    n_ = static_cast<int>(a.rows());
    outer_ = a.outerIndexPtr();
    inner_ = a.innerIndexPtr();
    val_ = a.valuePtr();
    const auto un = static_cast<std::size_t>(n_);
    inv_diag_.assign(un, 1.0);
    std::vector<double> strongest(un);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < n_; ++r) {
      double s = 0.0;
      for (int k = outer_[r]; k < outer_[r + 1]; ++k) {
        if (inner_[k] == r)
          inv_diag_[static_cast<std::size_t>(r)] = val_[k] != 0.0 ? 1.0 / val_[k] : 1.0;
        else
          s = std::max(s, -val_[k]);
      }
      strongest[static_cast<std::size_t>(r)] = s;
    }
    // Aggregation, pass 1: roots whose strong neighbours are all free take them.
    agg_.assign(un, -1);
    int nc = 0;
    for (int r = 0; r < n_; ++r) {
      if (agg_[static_cast<std::size_t>(r)] >= 0) continue;
      const double strong = kStrength * strongest[static_cast<std::size_t>(r)];  // |a_rk| ≥ this: strong
      const int k0 = outer_[r], k1 = outer_[r + 1];
      bool free = true;
      for (int k = k0; k < k1 && free; ++k)
        if (inner_[k] != r && -val_[k] >= strong && agg_[static_cast<std::size_t>(inner_[k])] >= 0) free = false;
      if (!free) continue;
      agg_[static_cast<std::size_t>(r)] = nc;
      for (int k = k0; k < k1; ++k)
        if (inner_[k] != r && -val_[k] >= strong) agg_[static_cast<std::size_t>(inner_[k])] = nc;
      ++nc;
    }
    // Pass 2: the rest join the aggregate of their strongest aggregated
    // neighbour (decided on pass 1's aggregates only), or start their own.
    // (Each row alone, in parallel; then the rows left alone numbered in order.)
    std::vector<int> joined(un);
#pragma omp parallel for schedule(static)
    for (int r = 0; r < n_; ++r) {
      int j = agg_[static_cast<std::size_t>(r)];
      if (j < 0) {
        double best = -1.0;
        for (int k = outer_[r]; k < outer_[r + 1]; ++k) {
          const int c = agg_[static_cast<std::size_t>(inner_[k])];
          if (inner_[k] != r && c >= 0 && -val_[k] > best) {
            best = -val_[k];
            j = c;
          }
        }
      }
      joined[static_cast<std::size_t>(r)] = j;
    }
    for (int r = 0; r < n_; ++r)
      if (joined[static_cast<std::size_t>(r)] < 0) joined[static_cast<std::size_t>(r)] = nc++;
    agg_.swap(joined);
    nc_ = nc;
    // A_c = Pᵀ A P: A's entries summed by (aggregate of row, aggregate of column).
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(static_cast<std::size_t>(outer_[n_]) / 4);
    std::vector<int>& first = first_;
    std::vector<int>& members = members_;
    first.assign(static_cast<std::size_t>(nc) + 1, 0);
    members.resize(un);
    for (int r = 0; r < n_; ++r) ++first[static_cast<std::size_t>(agg_[static_cast<std::size_t>(r)]) + 1];
    for (int c = 0; c < nc; ++c) first[static_cast<std::size_t>(c) + 1] += first[static_cast<std::size_t>(c)];
    {
      std::vector<int> fill(first.begin(), first.end() - 1);
      for (int r = 0; r < n_; ++r) members[static_cast<std::size_t>(fill[static_cast<std::size_t>(agg_[r])]++)] = r;
    }
    // Each aggregate's row of A_c alone (threads take aggregates in turn,
    // each with its own accumulator); the rows' triplets joined in order.
    std::vector<std::vector<Eigen::Triplet<double>>> rows_of(static_cast<std::size_t>(nc));
#pragma omp parallel
    {
      std::vector<double> row(static_cast<std::size_t>(nc), 0.0);
      std::vector<int> touched;
#pragma omp for schedule(static)
      for (int c = 0; c < nc; ++c) {
        for (int m = first[static_cast<std::size_t>(c)]; m < first[static_cast<std::size_t>(c) + 1]; ++m) {
          const int r = members[static_cast<std::size_t>(m)];
          for (int k = outer_[r]; k < outer_[r + 1]; ++k) {
            const auto cc = static_cast<std::size_t>(agg_[static_cast<std::size_t>(inner_[k])]);
            if (row[cc] == 0.0) touched.push_back(static_cast<int>(cc));
            row[cc] += val_[k];
            if (row[cc] == 0.0) row[cc] = std::numeric_limits<double>::min();  // stays marked as touched
          }
        }
        for (const int cc : touched) {
          rows_of[static_cast<std::size_t>(c)].emplace_back(c, cc, row[static_cast<std::size_t>(cc)]);
          row[static_cast<std::size_t>(cc)] = 0.0;
        }
        touched.clear();
      }
    }
    for (const auto& r : rows_of) t.insert(t.end(), r.begin(), r.end());
    Eigen::SparseMatrix<double> ac(nc, nc);
    ac.setFromTriplets(t.begin(), t.end());
    coarse_.compute(ac);
    ok_ = coarse_.info() == Eigen::Success;
  }
  /// \brief z = M⁻¹ b, returning b · z (conjugate gradients needs both);
  /// `rc` is scratch. The restriction sums each aggregate's members in
  /// their order, one aggregate per thread at a time.
  double apply(const Eigen::VectorXd& b, Eigen::VectorXd& z, Eigen::VectorXd& rc) const {
    rc.resize(nc_);
#pragma omp parallel for schedule(static)
    for (int c = 0; c < nc_; ++c) {
      double sum = 0.0;
      for (int m = first_[static_cast<std::size_t>(c)]; m < first_[static_cast<std::size_t>(c) + 1]; ++m)
        sum += b[members_[static_cast<std::size_t>(m)]];
      rc[c] = sum;
    }
    const Eigen::VectorXd ec = coarse_.solve(rc);
    double bz = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : bz)
    for (int i = 0; i < n_; ++i) {
      z[i] = inv_diag_[static_cast<std::size_t>(i)] * b[i] + ec[agg_[static_cast<std::size_t>(i)]];
      bz += b[i] * z[i];
    }
    return bz;
  }
  [[nodiscard]] Eigen::ComputationInfo info() const { return ok_ ? Eigen::Success : Eigen::NumericalIssue; }

 private:
  static constexpr double kStrength = 0.08;  ///< |a_ij| ≥ this × the row's largest off-diagonal: strong
  int n_ = 0, nc_ = 0;
  const int* outer_ = nullptr;  ///< the matrix being solved (it outlives the solve)
  const int* inner_ = nullptr;
  const double* val_ = nullptr;
  std::vector<double> inv_diag_;
  std::vector<int> agg_;              ///< aggregate of each unknown
  std::vector<int> first_, members_;  ///< aggregate c's unknowns: members_[first_[c] .. first_[c + 1])
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> coarse_;
  bool ok_ = false;
};

// Calls add(row, col, value) for every stored term of `a` other than S ⊗ I₂. With rank_one = false
// the banded blocks' σ g gᵀ parts are left out (a caller that treats them
// apart, by Woodbury).
template <class Add>
void for_each_extra(const VelocitySystem& a, Add&& add, bool rank_one = true) {
  for (const VelocitySystem::PairBlock& d : a.pair_blocks) {
    const int u = 2 * d.particle;
    add(u, u, d.xx);
    add(u, u + 1, d.xy);
    add(u + 1, u, d.xy);
    add(u + 1, u + 1, d.yy);
  }
  for (const VelocitySystem::DenseBlock& c : a.dense_blocks) {
    const auto m = static_cast<Eigen::Index>(2 * c.particles.size());
    for (Eigen::Index col = 0; col < m; ++col) {
      const int uc = 2 * c.particles[static_cast<std::size_t>(col / 2)] + static_cast<int>(col % 2);
      for (Eigen::Index row = 0; row < m; ++row)
        add(2 * c.particles[static_cast<std::size_t>(row / 2)] + static_cast<int>(row % 2), uc, c.k(row, col));
    }
  }
  for (const VelocitySystem::RankOne& q : a.rank_one) {
    const double g[2] = {q.nx, q.ny};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        for (int dr = 0; dr < 2; ++dr)
          for (int dc = 0; dc < 2; ++dc)
            add(2 * q.particle[r] + dr, 2 * q.particle[c] + dc, q.k * q.w[r] * q.w[c] * g[dr] * g[dc]);
  }
  for (const VelocitySystem::Tie& t : a.ties) {
    const int* p = a.tie_particles.data() + t.first;
    const double* w = a.tie_weights.data() + t.first;
    for (int r = 0; r < t.count; ++r)
      for (int c = 0; c < t.count; ++c)
        for (int d = 0; d < 2; ++d) add(2 * p[r] + d, 2 * p[c] + d, t.k * w[r] * w[c]);
  }
  for (const VelocitySystem::BandedBlock& b : a.banded_blocks) {
    auto unknown = [&](Eigen::Index k) {
      return 2 * b.particles[static_cast<std::size_t>(k / 2)] + static_cast<int>(k % 2);
    };
    for (int col = 0; col < b.band.outerSize(); ++col)
      for (Eigen::SparseMatrix<double>::InnerIterator it(b.band, col); it; ++it)
        add(unknown(it.row()), unknown(col), it.value());
    if (!rank_one) continue;
    for (Eigen::Index r = 0; r < b.g.size(); ++r)
      for (Eigen::Index c = 0; c < b.g.size(); ++c) add(unknown(r), unknown(c), b.sigma * b.g[r] * b.g[c]);
  }
}

// xl = the (x, y) of `particles` in x, interleaved.
void gather_particles(const std::vector<int>& particles, const Eigen::VectorXd& x, Eigen::VectorXd& xl) {
  const auto m = static_cast<Eigen::Index>(particles.size());
  xl.resize(2 * m);
  for (Eigen::Index k = 0; k < m; ++k) {
    xl[2 * k] = x[2 * particles[static_cast<std::size_t>(k)]];
    xl[2 * k + 1] = x[2 * particles[static_cast<std::size_t>(k)] + 1];
  }
}

// y += c yl on the (x, y) of `particles`.
void scatter_add(const std::vector<int>& particles, double c, const Eigen::VectorXd& yl, Eigen::VectorXd& y) {
  for (std::size_t k = 0; k < particles.size(); ++k) {
    const auto u = static_cast<Eigen::Index>(2 * k);
    y[2 * particles[k]] += c * yl[u];
    y[2 * particles[k] + 1] += c * yl[u + 1];
  }
}

// y += c (A − S ⊗ I₂) x, serially (the terms are few).
void add_extra(const VelocitySystem& a, double c, const Eigen::VectorXd& x, Eigen::VectorXd& y) {
  for (const VelocitySystem::PairBlock& d : a.pair_blocks) {
    const int u = 2 * d.particle;
    y[u] += c * (d.xx * x[u] + d.xy * x[u + 1]);
    y[u + 1] += c * (d.xy * x[u] + d.yy * x[u + 1]);
  }
  Eigen::VectorXd xl, yl;
  for (const VelocitySystem::DenseBlock& b : a.dense_blocks) {
    gather_particles(b.particles, x, xl);
    yl.noalias() = b.k * xl;
    scatter_add(b.particles, c, yl, y);
  }
  for (const VelocitySystem::RankOne& q : a.rank_one) {
    double u = 0.0;
    for (int r = 0; r < 3; ++r) u += q.w[r] * (q.nx * x[2 * q.particle[r]] + q.ny * x[2 * q.particle[r] + 1]);
    for (int r = 0; r < 3; ++r) {
      y[2 * q.particle[r]] += c * q.k * q.w[r] * q.nx * u;
      y[2 * q.particle[r] + 1] += c * q.k * q.w[r] * q.ny * u;
    }
  }
  for (const VelocitySystem::Tie& t : a.ties) {
    const int* p = a.tie_particles.data() + t.first;
    const double* w = a.tie_weights.data() + t.first;
    double ux = 0.0, uy = 0.0;
    for (int r = 0; r < t.count; ++r) {
      ux += w[r] * x[2 * p[r]];
      uy += w[r] * x[2 * p[r] + 1];
    }
    for (int r = 0; r < t.count; ++r) {
      y[2 * p[r]] += c * t.k * w[r] * ux;
      y[2 * p[r] + 1] += c * t.k * w[r] * uy;
    }
  }
  for (const VelocitySystem::BandedBlock& b : a.banded_blocks) {
    gather_particles(b.particles, x, xl);
    yl.noalias() = b.band * xl;
    yl += (b.sigma * b.g.dot(xl)) * b.g;
    scatter_add(b.particles, c, yl, y);
  }
}

// The 2 × 2 diagonal blocks of S ⊗ I₂, row-major, 4 per particle.
void scalar_diagonal_pairs(const SparseMatrix& s, std::vector<double>& pairs) {
  const int n = static_cast<int>(s.rows());
  const int* outer = s.outerIndexPtr();
  const int* inner = s.innerIndexPtr();
  const double* val = s.valuePtr();
  pairs.assign(static_cast<std::size_t>(4 * n), 0.0);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < n; ++r) {
    for (int k = outer[r]; k < outer[r + 1]; ++k) {
      if (inner[k] != r) continue;
      pairs[static_cast<std::size_t>(4 * r)] += val[k];
      pairs[static_cast<std::size_t>(4 * r + 3)] += val[k];
    }
  }
}

// x = the inverted 2 × 2 blocks `pairs` applied to b, particle by particle.
void apply_pairs(const std::vector<double>& pairs, const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  const auto n = static_cast<int>(b.size() / 2);
#pragma omp parallel for schedule(static)
  for (int q = 0; q < n; ++q) {
    const double* e = pairs.data() + 4 * q;
    const double b0 = b[2 * q], b1 = b[2 * q + 1];
    x[2 * q] = e[0] * b0 + e[1] * b1;
    x[2 * q + 1] = e[2] * b0 + e[3] * b1;
  }
}

// The preconditioner of BlockJacobi above for the structured system: every
// particle's 2 × 2 diagonal block inverted, each coupled block of unknowns
// factorised densely, built from the system's parts without assembling it.
class StructuredBlockJacobi {
 public:
  void factorize(const VelocitySystem& a, const CoupledBlocks& blocks) {
    blocks_ = blocks;
    const int n = static_cast<int>(a.scalar.rows());
    const int* outer = a.scalar.outerIndexPtr();
    const int* inner = a.scalar.innerIndexPtr();
    const double* val = a.scalar.valuePtr();
    scalar_diagonal_pairs(a.scalar, pairs_);
    std::vector<std::pair<int, int>> where(static_cast<std::size_t>(2 * n), {-1, -1});  // block, place in it
    for (std::size_t b = 0; b < blocks_.size(); ++b)
      for (std::size_t k = 0; k < blocks_[b].size(); ++k)
        where[static_cast<std::size_t>(blocks_[b][k])] = {static_cast<int>(b), static_cast<int>(k)};
    // A banded block (a membrane's K = band + σ g gᵀ) whose unknowns all lie
    // in one coupled block keeps its rank-one part out of that block's
    // matrix: the block is then sparse (the band, S within it, the contacts)
    // and is factorised sparsely, the σ g gᵀ added back exactly by Woodbury.
    // (Densely, the LU of 2 × (88 nodes + contacts) unknowns was most of what
    // a cell added to a step; docs/BENCHMARKS.md 18.)
    std::vector<int> home(a.banded_blocks.size(), -1);
    bool woodbury = !a.banded_blocks.empty();
    for (std::size_t c = 0; c < a.banded_blocks.size(); ++c) {
      const VelocitySystem::BandedBlock& bb = a.banded_blocks[c];
      int h = bb.particles.empty() ? -1 : where[static_cast<std::size_t>(2 * bb.particles.front())].first;
      for (const int p : bb.particles)
        if (where[static_cast<std::size_t>(2 * p)].first != h || where[static_cast<std::size_t>(2 * p + 1)].first != h)
          h = -1;
      home[c] = h;
      woodbury = woodbury && h >= 0;
    }
    std::vector<std::vector<Eigen::Triplet<double>>> entries(blocks_.size());
    auto add = [&](int row, int col, double v) {
      if (row / 2 == col / 2) pairs_[static_cast<std::size_t>(2 * row + col % 2)] += v;
      const auto [br, pr] = where[static_cast<std::size_t>(row)];
      const auto [bc, pc] = where[static_cast<std::size_t>(col)];
      if (br >= 0 && br == bc) entries[static_cast<std::size_t>(br)].emplace_back(pr, pc, v);
    };
    for_each_extra(a, add, !woodbury);
    // S ⊗ I₂ within the blocks (its diagonal went into the pairs above).
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      for (std::size_t k = 0; k < blocks_[b].size(); ++k) {
        const int u = blocks_[b][k], r = u / 2, d = u % 2;
        for (int e = outer[r]; e < outer[r + 1]; ++e) {
          const auto [bc, pc] = where[static_cast<std::size_t>(2 * inner[e] + d)];
          if (bc == static_cast<int>(b)) entries[b].emplace_back(static_cast<int>(k), pc, val[e]);
        }
      }
    }
    // (With Woodbury the rank-one parts are left out of the pairs as well:
    // a block's unknowns never use their pairs.)
    for (int q = 0; q < n; ++q) invert_pair(pairs_.data() + 4 * q);
    lu_.clear();
    lu_.resize(blocks_.size());
    low_rank_.assign(blocks_.size(), LowRank{});
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      if (blocks_[b].empty()) continue;
      const auto nb = static_cast<Eigen::Index>(blocks_[b].size());
      Eigen::SparseMatrix<double> m(nb, nb);
      m.setFromTriplets(entries[b].begin(), entries[b].end());
      lu_[b].sparse = std::make_unique<Eigen::SparseLU<Eigen::SparseMatrix<double>>>();
      lu_[b].sparse->analyzePattern(m);
      lu_[b].sparse->factorize(m);
      if (lu_[b].sparse->info() != Eigen::Success) {  // singular to SparseLU's pivoting: dense partial pivoting
        lu_[b].sparse.reset();
        lu_[b].dense.compute(Eigen::MatrixXd(m));
      }
    }
    if (!woodbury) return;
    // Woodbury per block: (M + U C Uᵀ)⁻¹ = M⁻¹ − Z (C⁻¹ + Uᵀ Z)⁻¹ Uᵀ M⁻¹, Z = M⁻¹ U,
    // U's columns the membranes' g, C = diag(σ).
    std::vector<int> rank(blocks_.size(), 0);
    for (std::size_t c = 0; c < a.banded_blocks.size(); ++c)
      if (a.banded_blocks[c].sigma != 0.0) ++rank[static_cast<std::size_t>(home[c])];
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      const auto nb = static_cast<Eigen::Index>(blocks_[b].size());
      low_rank_[b].u = Eigen::MatrixXd::Zero(nb, rank[b]);
      low_rank_[b].c_inv = Eigen::VectorXd::Zero(rank[b]);
    }
    std::vector<int> filled(blocks_.size(), 0);
    for (std::size_t c = 0; c < a.banded_blocks.size(); ++c) {
      const VelocitySystem::BandedBlock& bb = a.banded_blocks[c];
      if (bb.sigma == 0.0) continue;  // no rank-one part (no area term)
      const auto b = static_cast<std::size_t>(home[c]);
      const int col = filled[b]++;
      for (std::size_t k = 0; k < bb.particles.size(); ++k)
        for (int d = 0; d < 2; ++d)
          low_rank_[b].u(where[static_cast<std::size_t>(2 * bb.particles[k] + d)].second, col) =
              bb.g[static_cast<Eigen::Index>(2 * k + d)];
      low_rank_[b].c_inv[col] = 1.0 / bb.sigma;
    }
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      LowRank& w = low_rank_[b];
      if (w.u.cols() == 0) continue;
      w.z = lu_[b].solve(w.u);
      Eigen::MatrixXd cap = w.u.transpose() * w.z;
      cap.diagonal() += w.c_inv;
      w.cap.compute(cap);
    }
  }
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
    apply_pairs(pairs_, b, x);
    solve_blocks(blocks_, b, x, [&](std::size_t j, const Eigen::VectorXd& bb) {
      Eigen::VectorXd xb = lu_[j].solve(bb);
      const LowRank& w = low_rank_[j];
      if (w.u.cols() > 0) xb -= w.z * w.cap.solve(w.u.transpose() * xb);
      return xb;
    });
  }

 private:
  struct BlockLu {  // a coupled block's factorisation: sparse, or dense where SparseLU failed
    std::unique_ptr<Eigen::SparseLU<Eigen::SparseMatrix<double>>> sparse;
    Eigen::PartialPivLU<Eigen::MatrixXd> dense;
    template <class Rhs>
    [[nodiscard]] Eigen::MatrixXd solve(const Rhs& r) const {
      return sparse ? Eigen::MatrixXd(sparse->solve(r)) : Eigen::MatrixXd(dense.solve(r));
    }
  };
  struct LowRank {
    Eigen::MatrixXd u, z;                      ///< U (the blocks' g vectors, one a column), Z = M⁻¹ U
    Eigen::VectorXd c_inv;                     ///< 1/σ of each column
    Eigen::PartialPivLU<Eigen::MatrixXd> cap;  ///< C⁻¹ + Uᵀ Z
  };
  CoupledBlocks blocks_;
  std::vector<double> pairs_;  ///< the inverted 2 × 2 blocks, row-major, 4 per particle
  std::vector<BlockLu> lu_;
  std::vector<LowRank> low_rank_;
};

// A system with constraints (immersed markers) reduced to its unconstrained
// unknowns: Pᵀ A P, and the identity on the constrained unknowns (which the
// reduced right-hand side leaves zero).
class ReducedSystem {
 public:
  // With a few cells' worth of markers, Pᵀ's sums are gathered per followed
  // particle (each one's markers in constraint order, the order of
  // VelocitySystem::gather's additions), so that they run in parallel over
  // the particles with the same result.
  explicit ReducedSystem(const VelocitySystem& a) : a_(a) {
    if (a.constraint_particles.size() <= kThreadedWeights) return;
    const auto n = static_cast<std::size_t>(a.scalar.rows());
    std::vector<int> count(n, 0);
    for (const VelocitySystem::Constraint& c : a.constraints)
      a.for_each_followed(c, [&](int j, double) { ++count[static_cast<std::size_t>(j)]; });
    std::vector<int> slot(n, -1);
    start_.push_back(0);
    for (std::size_t j = 0; j < n; ++j) {
      if (count[j] == 0) continue;
      slot[j] = static_cast<int>(followed_.size());
      followed_.push_back(static_cast<int>(j));
      start_.push_back(start_.back() + count[j]);
    }
    entries_.resize(static_cast<std::size_t>(start_.back()));
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (const VelocitySystem::Constraint& c : a.constraints)
      a.for_each_followed(c, [&](int j, double w) {
        entries_[static_cast<std::size_t>(fill[static_cast<std::size_t>(slot[static_cast<std::size_t>(j)])]++)] = {
            c.particle, w};
      });
  }
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
    const auto n = static_cast<int>(x.size());
    xp_.resize(n);
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) xp_[k] = x[k];
    a_.expand(xp_);
    a_.apply(xp_, y);
    if (followed_.empty()) {
      a_.gather(y);
    } else {
      const auto nf = static_cast<int>(followed_.size());
#pragma omp parallel for schedule(static)
      for (int f = 0; f < nf; ++f) {  // Pᵀ: each followed particle takes its markers' rows
        const int j = followed_[static_cast<std::size_t>(f)];
        double sx = y[2 * j], sy = y[2 * j + 1];
        for (int k = start_[static_cast<std::size_t>(f)]; k < start_[static_cast<std::size_t>(f) + 1]; ++k) {
          const auto [p, w] = entries_[static_cast<std::size_t>(k)];
          sx += w * y[2 * p];
          sy += w * y[2 * p + 1];
        }
        y[2 * j] = sx;
        y[2 * j + 1] = sy;
      }
    }
    for (const VelocitySystem::Constraint& c : a_.constraints) {
      y[2 * c.particle] = x[2 * c.particle];
      y[2 * c.particle + 1] = x[2 * c.particle + 1];
    }
  }

 private:
  const VelocitySystem& a_;
  std::vector<int> followed_, start_;            ///< the followed particles; their markers in entries_[start_[f] ..)
  std::vector<std::pair<int, double>> entries_;  ///< (marker particle, weight)
  mutable Eigen::VectorXd xp_;
};

// The preconditioner of ReducedSystem: M = D + Φᵀ K Φ, D the 2 × 2
// diagonal blocks of S ⊗ I₂ + D_i (the identity on the constrained
// particles), Φ the constraints' weights, K the banded blocks' whole
// stiffness (band and rank-one part) over the constrained unknowns, inverted
// by the Woodbury formula in the markers' space:
//   M⁻¹ = D⁻¹ − D⁻¹ Φᵀ (I + K G)⁻¹ K Φ D⁻¹,  G = Φ D⁻¹ Φᵀ,
// (I + K G) factorised once a step for each group of cells sharing fluid
// (m markers, 2m unknowns; one cell's by BandLu, below). The membrane's stiffness,
// spread onto the fluid, is so inverted exactly against the fluid's diagonal;
// the fluid's own couplings are left to the iteration, as for every other
// particle. Measured on the CI case (docs/BENCHMARKS.md 17 part 7): 11.9
// BiCGSTAB iterations a step, as many as with the band of followed particles
// (S within it and Φᵀ K Φ, 1 054 unknowns, 150 entries a row) factorised by
// sparse LDLᵀ, at a fifth of that preconditioner's cost.
class ReducedMarkerSchur {
 public:
  void factorize(const VelocitySystem& a) {
    const int n = static_cast<int>(a.scalar.rows());
    scalar_diagonal_pairs(a.scalar, pairs_);
    for (const VelocitySystem::PairBlock& d : a.pair_blocks) {
      double* e = pairs_.data() + 4 * d.particle;
      e[0] += d.xx;
      e[1] += d.xy;
      e[2] += d.xy;
      e[3] += d.yy;
    }
    std::vector<int> constrained(static_cast<std::size_t>(n), -1);
    for (std::size_t q = 0; q < a.constraints.size(); ++q) {
      const int i = a.constraints[q].particle;
      constrained[static_cast<std::size_t>(i)] = static_cast<int>(q);
      double* e = pairs_.data() + 4 * i;
      e[0] = e[3] = 1.0;
      e[1] = e[2] = 0.0;
    }
    for (int q = 0; q < n; ++q) invert_pair(pairs_.data() + 4 * q);
    // The groups: the banded blocks (cells), those whose markers follow a
    // particle in common joined (union-find), each with its constrained
    // particles, K over them, G within it and its own (I + K G)⁻¹. So the cost
    // grows with the number of cells apart, not as the cube of all markers,
    // and cells close enough to share fluid are still inverted together.
    const auto nc = a.constraints.size();
    const auto nblocks = a.banded_blocks.size();
    std::vector<int> block_of(nc, -1);
    for (std::size_t bi = 0; bi < nblocks; ++bi)
      for (const int p : a.banded_blocks[bi].particles) {
        const int q = constrained[static_cast<std::size_t>(p)];
        if (q >= 0 && block_of[static_cast<std::size_t>(q)] < 0)
          block_of[static_cast<std::size_t>(q)] = static_cast<int>(bi);
      }
    // Each particle's followers (constraint, weight), by constraint, in
    // compressed rows: particle j's from follower_start[j].
    std::vector<int> follower_start(static_cast<std::size_t>(n) + 1, 0);
    for (std::size_t q = 0; q < nc; ++q) {
      if (block_of[q] < 0) continue;
      const VelocitySystem::Constraint& c = a.constraints[q];
      for (int r = c.first; r < c.first + c.count; ++r)
        ++follower_start[static_cast<std::size_t>(a.constraint_particles[static_cast<std::size_t>(r)]) + 1];
    }
    for (std::size_t j = 0; j < static_cast<std::size_t>(n); ++j) follower_start[j + 1] += follower_start[j];
    std::vector<std::pair<int, double>> follower_entries(static_cast<std::size_t>(follower_start.back()));
    {
      std::vector<int> fill(follower_start.begin(), follower_start.end() - 1);
      for (std::size_t q = 0; q < nc; ++q) {
        if (block_of[q] < 0) continue;
        const VelocitySystem::Constraint& c = a.constraints[q];
        for (int r = c.first; r < c.first + c.count; ++r)
          follower_entries[static_cast<std::size_t>(
              fill[static_cast<std::size_t>(a.constraint_particles[static_cast<std::size_t>(r)])]++)] = {
              static_cast<int>(q), a.constraint_weights[static_cast<std::size_t>(r)]};
      }
    }
    auto followers = [&](std::size_t j) {
      return std::span<const std::pair<int, double>>(follower_entries.data() + follower_start[j],
                                                     follower_entries.data() + follower_start[j + 1]);
    };
    std::vector<int> root(nblocks);
    for (std::size_t bi = 0; bi < nblocks; ++bi) root[bi] = static_cast<int>(bi);
    auto find = [&root](int x) {
      while (root[static_cast<std::size_t>(x)] != x) x = root[static_cast<std::size_t>(x)];
      return x;
    };
    for (std::size_t j = 0; j < static_cast<std::size_t>(n); ++j) {
      const auto f = followers(j);
      for (std::size_t k = 1; k < f.size(); ++k) {
        const int x = find(block_of[static_cast<std::size_t>(f[0].first)]);
        const int y = find(block_of[static_cast<std::size_t>(f[k].first)]);
        if (x != y) root[static_cast<std::size_t>(std::max(x, y))] = std::min(x, y);
      }
    }
    // Members: each group's constraints, block by block.
    group_of_.assign(nc, -1);
    local_.assign(nc, -1);
    groups_.clear();
    std::vector<int> group_of_block(nblocks, -1);
    for (std::size_t bi = 0; bi < nblocks; ++bi) {
      const auto r = static_cast<std::size_t>(find(static_cast<int>(bi)));
      if (group_of_block[r] < 0) {
        group_of_block[r] = static_cast<int>(groups_.size());
        groups_.emplace_back();
      }
      group_of_block[bi] = group_of_block[r];
    }
    for (std::size_t q = 0; q < nc; ++q) {
      if (block_of[q] < 0) continue;
      const int gi = group_of_block[static_cast<std::size_t>(block_of[q])];
      Group& gr = groups_[static_cast<std::size_t>(gi)];
      group_of_[q] = gi;
      local_[q] = static_cast<int>(gr.members.size());
      gr.members.push_back(static_cast<int>(q));
    }
    // Each group's followed particles, with their markers in the group's
    // order (followers[j] holds them by constraint, the same order): solve()'s
    // correction of a particle then reads its D⁻¹ and its x once, in the
    // additions the marker-by-marker loop made.
    for (std::size_t j = 0; j < static_cast<std::size_t>(n); ++j) {
      const auto f = followers(j);
      if (f.empty()) continue;
      Group& gr = groups_[static_cast<std::size_t>(group_of_[static_cast<std::size_t>(f.front().first)])];
      gr.particles.push_back(static_cast<int>(j));
      for (const auto& [q, w] : f) gr.followed_by.emplace_back(local_[static_cast<std::size_t>(q)], w);
      gr.particle_start.push_back(static_cast<int>(gr.followed_by.size()));
    }
    // And each member's followed particles by their place in its group's
    // list, in the constraint's order (VelocitySystem::followed's sums), with
    // the group's D⁻¹ blocks beside them: solve() works on the group's own
    // compact copy of x.
    {
      std::vector<int> place(static_cast<std::size_t>(n), -1);
      for (Group& gr : groups_) {
        gr.dinv.resize(4 * gr.particles.size());
        for (std::size_t k = 0; k < gr.particles.size(); ++k) {
          const auto j = static_cast<std::size_t>(gr.particles[k]);
          place[j] = static_cast<int>(k);
          std::copy_n(pairs_.data() + 4 * j, 4, gr.dinv.data() + 4 * k);
        }
        gr.member_start.assign(1, 0);
        gr.follows.clear();
        for (const int q : gr.members) {
          a.for_each_followed(a.constraints[static_cast<std::size_t>(q)],
                              [&](int j, double w) { gr.follows.emplace_back(place[static_cast<std::size_t>(j)], w); });
          gr.member_start.push_back(static_cast<int>(gr.follows.size()));
        }
      }
    }
    // K over each group: the blocks' bands and rank-one parts in the group's numbering.
    std::vector<std::vector<Eigen::Triplet<double>>> band(groups_.size());
    for (std::size_t bi = 0; bi < nblocks; ++bi) {
      const VelocitySystem::BandedBlock& b = a.banded_blocks[bi];
      const auto gi = static_cast<std::size_t>(group_of_block[bi]);
      std::vector<int> u(2 * b.particles.size(), -1);  // block unknown → group unknown
      for (std::size_t k = 0; k < b.particles.size(); ++k) {
        const int q = constrained[static_cast<std::size_t>(b.particles[k])];
        if (q < 0 || block_of[static_cast<std::size_t>(q)] != static_cast<int>(bi)) continue;
        u[2 * k] = 2 * local_[static_cast<std::size_t>(q)];
        u[2 * k + 1] = u[2 * k] + 1;
      }
      for (int col = 0; col < b.band.outerSize(); ++col)
        for (Eigen::SparseMatrix<double>::InnerIterator it(b.band, col); it; ++it) {
          const int row = u[static_cast<std::size_t>(it.row())], c = u[static_cast<std::size_t>(col)];
          if (row >= 0 && c >= 0) band[gi].emplace_back(row, c, it.value());
        }
      if (b.sigma == 0.0) continue;
      Eigen::VectorXd g = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(2 * groups_[gi].members.size()));
      for (Eigen::Index r = 0; r < b.g.size(); ++r)
        if (const int l = u[static_cast<std::size_t>(r)]; l >= 0) g[l] = b.g[r];
      groups_[gi].rank.emplace_back(b.sigma, std::move(g));
    }
    for (std::size_t gi = 0; gi < groups_.size(); ++gi) {
      Group& gr = groups_[gi];
      const auto m2 = static_cast<Eigen::Index>(2 * gr.members.size());
      gr.kb.resize(m2, m2);
      gr.kb.setFromTriplets(band[gi].begin(), band[gi].end());
      gr.kb_rows = gr.kb;
    }
    // G = Φ D⁻¹ Φᵀ within each group, sparse: markers p and q meet where they
    // follow a particle in common (one group, by construction), so two markers
    // share fluid only within twice the kernel's support. Built marker by
    // marker: G's 2 × 2 block (p, q) = Σ_j w_pj w_qj D_j⁻¹, symmetric (each
    // D_j⁻¹ is), so marker p's row of blocks is also its column.
    auto group_g = [&](const Group& gr) {
      const auto m = static_cast<int>(gr.members.size());
      std::vector<double> acc(4 * static_cast<std::size_t>(m), 0.0);
      std::vector<char> seen(static_cast<std::size_t>(m), 0);
      std::vector<int> touched, outer(2 * static_cast<std::size_t>(m) + 1, 0), inner;
      std::vector<double> val;
      for (int l = 0; l < m; ++l) {
        const VelocitySystem::Constraint& c =
            a.constraints[static_cast<std::size_t>(gr.members[static_cast<std::size_t>(l)])];
        a.for_each_followed(c, [&](int j, double wp) {
          const double* e = pairs_.data() + 4 * j;
          for (const auto& [q, wq] : followers(static_cast<std::size_t>(j))) {
            const int lq = local_[static_cast<std::size_t>(q)];
            if (seen[static_cast<std::size_t>(lq)] == 0) {
              seen[static_cast<std::size_t>(lq)] = 1;
              touched.push_back(lq);
            }
            double* b = acc.data() + 4 * lq;
            const double w = wp * wq;
            for (int k = 0; k < 4; ++k) b[k] += w * e[k];
          }
        });
        std::sort(touched.begin(), touched.end());
        for (int col = 0; col < 2; ++col) {  // columns 2l and 2l + 1: block (q, l) = block (l, q)ᵀ
          for (const int lq : touched) {
            const double* b = acc.data() + 4 * lq;
            inner.push_back(2 * lq);
            val.push_back(b[2 * col]);
            inner.push_back(2 * lq + 1);
            val.push_back(b[2 * col + 1]);
          }
          outer[2 * static_cast<std::size_t>(l) + col + 1] = static_cast<int>(inner.size());
        }
        for (const int lq : touched) {
          seen[static_cast<std::size_t>(lq)] = 0;
          std::fill_n(acc.data() + 4 * lq, 4, 0.0);
        }
        touched.clear();
      }
      return Eigen::SparseMatrix<double>(Eigen::Map<const Eigen::SparseMatrix<double>>(
          2 * m, 2 * m, static_cast<Eigen::Index>(inner.size()), outer.data(), inner.data(), val.data()));
    };
    // C = I + K G with K = K_band + Σ σ g gᵀ: C = B + U Vᵀ, B = I + K_band G
    // sparse (banded along the membrane) and factorised by SparseLU, U = [σ g],
    // V = [Gᵀ g]; C⁻¹ by Woodbury, B⁻¹ − Y (I + Vᵀ Y)⁻¹ Vᵀ B⁻¹ with Y = B⁻¹ U.
    // (A dense LU of C cost (2m)³ a step and (2m)² a product, m the group's markers.)
    // The groups are independent: threads take them in turn.
    const auto ngroups = static_cast<int>(groups_.size());
#pragma omp parallel for schedule(dynamic) if (ngroups > 1)
    for (int gi = 0; gi < ngroups; ++gi) {
      Group& gr = groups_[static_cast<std::size_t>(gi)];
      const Eigen::Index m2 = gr.kb.rows();
      const Eigen::SparseMatrix<double> g = group_g(gr);
      const auto r = static_cast<Eigen::Index>(gr.rank.size());
      gr.band.reset();
      gr.lu.reset();
      // One cell's markers, numbered zigzag round the ring, are an open band
      // (BandLu), into which B = I + K_band G is summed directly, term by term
      // in the order of Eigen's sparse product. Several cells sharing fluid
      // couple across their rings, and where that band would be more than
      // half as wide as B (the suspension's groups), B goes to SparseLU.
      bool factorised = false;
      {
        std::vector<int> order = rbc::sph::BandLu::ring_order(static_cast<int>(m2 / 2), 2);
        const std::vector<int> inv = rbc::sph::BandLu::inverse(order);
        // B's bandwidths from the patterns: column j holds j and the rows of
        // K's columns k over G's column j.
        std::vector<int> lo(static_cast<std::size_t>(m2)), hi(static_cast<std::size_t>(m2));
        for (int k = 0; k < m2; ++k) {
          int& l = lo[static_cast<std::size_t>(k)];
          int& h = hi[static_cast<std::size_t>(k)];
          l = static_cast<int>(m2);
          h = -1;
          for (Eigen::SparseMatrix<double>::InnerIterator it(gr.kb, k); it; ++it) {
            l = std::min(l, inv[static_cast<std::size_t>(it.row())]);
            h = std::max(h, inv[static_cast<std::size_t>(it.row())]);
          }
        }
        int kl = 0, ku = 0;
        for (int j = 0; j < m2; ++j) {
          const int d = inv[static_cast<std::size_t>(j)];
          int top = d, bottom = d;
          for (Eigen::SparseMatrix<double>::InnerIterator it(g, j); it; ++it) {
            top = std::min(top, lo[static_cast<std::size_t>(it.row())]);
            bottom = std::max(bottom, hi[static_cast<std::size_t>(it.row())]);
          }
          kl = std::max(kl, bottom - d);
          ku = std::max(ku, d - top);
        }
        if (2 * (kl + ku) <= m2) {  // else no narrower than the matrix
          gr.band = std::make_unique<rbc::sph::BandLu>();
          gr.band->reset(static_cast<int>(m2), std::move(order), kl, ku);
          for (int j = 0; j < m2; ++j)
            for (Eigen::SparseMatrix<double>::InnerIterator gt(g, j); gt; ++gt)
              for (Eigen::SparseMatrix<double>::InnerIterator kt(gr.kb, gt.row()); kt; ++kt)
                gr.band->add(static_cast<int>(kt.row()), j, kt.value() * gt.value());
          for (int j = 0; j < m2; ++j) gr.band->add(j, j, 1.0);
          factorised = gr.band->factorize();
          if (!factorised) gr.band.reset();
        }
      }
      auto sparse_b = [&] {
        Eigen::SparseMatrix<double> eye(m2, m2);
        eye.setIdentity();
        Eigen::SparseMatrix<double> b = eye + gr.kb * g;
        b.makeCompressed();
        return b;
      };
      if (!gr.band) {
        const Eigen::SparseMatrix<double> b = sparse_b();
        gr.lu = std::make_unique<SparseBandLu>();
        gr.lu->analyzePattern(b);
        gr.lu->factorize(b);
        factorised = gr.lu->info() == Eigen::Success;
      }
      if (!factorised) {  // singular to the pivoting: C whole, dense partial pivoting
        gr.band.reset();
        gr.lu.reset();
        Eigen::MatrixXd c = Eigen::MatrixXd(sparse_b());
        for (const auto& [sigma, gk] : gr.rank) c.noalias() += (sigma * gk) * (g.transpose() * gk).transpose();
        gr.dense.compute(c);
        continue;
      }
      if (r == 0) continue;
      gr.v.resize(m2, r);
      Eigen::MatrixXd u(m2, r);
      for (Eigen::Index k = 0; k < r; ++k) {
        const auto& [sigma, gk] = gr.rank[static_cast<std::size_t>(k)];
        u.col(k) = sigma * gk;
        gr.v.col(k) = g.transpose() * gk;
      }
      if (gr.band) {
        gr.y = u;
        Eigen::VectorXd work;
        for (Eigen::Index k = 0; k < r; ++k) gr.band->solve(gr.y.col(k), work);
      } else {
        gr.y = gr.lu->solve(u);
      }
      Eigen::MatrixXd cap = gr.v.transpose() * gr.y;
      cap.diagonal().array() += 1.0;
      gr.cap.compute(cap);
    }
  }
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
    apply_pairs(pairs_, b, x);
    // Group by group: the groups follow disjoint particles (the union-find
    // joined any two that share one), so a group's correction leaves the
    // entries another group reads as they were, and threads take groups in turn.
    const auto ngroups = static_cast<int>(groups_.size());
#pragma omp parallel for schedule(dynamic) if (ngroups > 1)
    for (int gi = 0; gi < ngroups; ++gi) {
      const Group& gr = groups_[static_cast<std::size_t>(gi)];
      const auto m2 = static_cast<Eigen::Index>(2 * gr.members.size());
      const auto np = gr.particles.size();
      Scratch& w = gr.scratch;
      w.xs.resize(static_cast<Eigen::Index>(2 * np));
      for (std::size_t k = 0; k < np; ++k) {  // the group's D⁻¹ b
        const int j = gr.particles[k];
        w.xs[static_cast<Eigen::Index>(2 * k)] = x[2 * j];
        w.xs[static_cast<Eigen::Index>(2 * k + 1)] = x[2 * j + 1];
      }
      const double* xs = w.xs.data();
      w.t.resize(m2);
      for (std::size_t l = 0; l < gr.members.size(); ++l) {  // Φ D⁻¹ b
        double sx = 0.0, sy = 0.0;
        for (int r = gr.member_start[l]; r < gr.member_start[l + 1]; ++r) {
          const auto [k, wk] = gr.follows[static_cast<std::size_t>(r)];
          sx += wk * xs[2 * k];
          sy += wk * xs[2 * k + 1];
        }
        w.t[static_cast<Eigen::Index>(2 * l)] = sx;
        w.t[static_cast<Eigen::Index>(2 * l + 1)] = sy;
      }
      w.kt = gr.kb_rows * w.t;
      for (const auto& [sigma, g] : gr.rank) w.kt += (sigma * g.dot(w.t)) * g;
      if (gr.band || gr.lu) {
        if (gr.band) {
          w.sv = w.kt;
          gr.band->solve(w.sv, w.t);
        } else {
          w.sv = gr.lu->solve(w.kt);
        }
        if (gr.y.cols() > 0) w.sv.noalias() -= gr.y * gr.cap.solve(gr.v.transpose() * w.sv);
      } else {
        w.sv = gr.dense.solve(w.kt);
      }
      const double* s = w.sv.data();
      for (std::size_t k = 0; k < np; ++k) {  // − D⁻¹ Φᵀ s, particle by particle
        const double* e = gr.dinv.data() + 4 * k;
        double xj = xs[2 * k], yj = xs[2 * k + 1];
        for (int r = gr.particle_start[k]; r < gr.particle_start[k + 1]; ++r) {
          const auto [l, wl] = gr.followed_by[static_cast<std::size_t>(r)];
          const double fx = wl * s[2 * l], fy = wl * s[2 * l + 1];
          xj -= e[0] * fx + e[1] * fy;
          yj -= e[2] * fx + e[3] * fy;
        }
        const int j = gr.particles[k];
        x[2 * j] = xj;
        x[2 * j + 1] = yj;
      }
    }
  }

 private:
  // Several cells' B is banded along each membrane (the markers in their
  // order round it, plus each ring's closing corner) with the cells'
  // couplings: no fill-reducing ordering needed, and COLAMD's analysis each
  // step cost as much as the factorisation.
  using SparseBandLu = Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::NaturalOrdering<int>>;
  struct Scratch {
    Eigen::VectorXd xs, t, kt, sv;
  };
  struct Group {
    std::vector<int> members;                              ///< its constraints
    std::vector<int> particles, particle_start{0};         ///< the particles they follow
    std::vector<std::pair<int, double>> followed_by;       ///< particle k's (member, weight) from particle_start[k]
    std::vector<int> member_start{0};                      ///< member l's followed particles from member_start[l]
    std::vector<std::pair<int, double>> follows;           ///< (place in particles, weight), by member
    std::vector<double> dinv;                              ///< the particles' D⁻¹ blocks, row-major, 4 each
    mutable Scratch scratch;                               ///< solve()'s vectors (one thread a group)
    Eigen::SparseMatrix<double> kb;                        ///< K's band over them
    Eigen::SparseMatrix<double, Eigen::RowMajor> kb_rows;  ///< the same by rows: its products sum in registers, in
                                                           ///< the same order as by columns
    std::vector<std::pair<double, Eigen::VectorXd>> rank;  ///< K's rank-one parts σ g gᵀ, one per cell
    std::unique_ptr<rbc::sph::BandLu> band;                ///< of B = I + K_band G, one cell's (zigzag round its ring)
    std::unique_ptr<SparseBandLu> lu;                      ///< of B, several cells' (sharing fluid)
    Eigen::MatrixXd v, y;                                  ///< V = [Gᵀ g], Y = B⁻¹ [σ g]
    Eigen::PartialPivLU<Eigen::MatrixXd> cap;              ///< of I + Vᵀ Y
    Eigen::PartialPivLU<Eigen::MatrixXd> dense;            ///< of C, where the band's or SparseLU's pivoting failed
  };
  std::vector<double> pairs_;          ///< the inverted 2 × 2 blocks, row-major, 4 per particle
  std::vector<int> group_of_, local_;  ///< each constraint's group and place in it (−1: none)
  std::vector<Group> groups_;
};

// BiCGSTAB (van der Vorst 1992) in the form of Eigen's bicgstab(), the
// same iteration and stopping rule (|r|² ≤ tol² |b|², one restart when r
// turns orthogonal to r0), on the structured system, its vector updates
// fused and threaded.
template <class Operator, class Preconditioner>
SolveReport bicgstab(const Operator& a, const Preconditioner& m, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                     double tol, int max_iter) {
  const auto n = static_cast<int>(b.size());
  Eigen::VectorXd r(n), r0(n), v = Eigen::VectorXd::Zero(n), p = Eigen::VectorXd::Zero(n), y(n), z(n), s(n), t(n);
  auto residual = [&] {
    a.apply(x, t);
    double rr = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : rr)
    for (int k = 0; k < n; ++k) {
      r[k] = b[k] - t[k];
      r0[k] = r[k];
      rr += r[k] * r[k];
    }
    return rr;
  };
  auto dot = [n](const Eigen::VectorXd& u, const Eigen::VectorXd& w) {
    double d = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : d)
    for (int k = 0; k < n; ++k) d += u[k] * w[k];
    return d;
  };
  const double b2 = dot(b, b);
  if (b2 == 0.0) {
    x.setZero();
    return {0, 0.0, true};
  }
  double r0_2 = residual(), r2 = r0_2;
  double rho = 1.0, alpha = 1.0, w = 1.0;
  const double tol2 = tol * tol * b2;
  const double eps2 = std::numeric_limits<double>::epsilon() * std::numeric_limits<double>::epsilon();
  int i = 0, restarts = 0;
  while (r2 > tol2 && i < max_iter) {
    const double rho_old = rho;
    rho = dot(r0, r);
    if (std::abs(rho) < eps2 * r0_2) {  // r turned orthogonal to r0: restart from the true residual
      rho = r0_2 = r2 = residual();
      if (restarts++ == 0) i = 0;
    }
    const double beta = (rho / rho_old) * (alpha / w);
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) p[k] = r[k] + beta * (p[k] - w * v[k]);
    m.solve(p, y);
    a.apply(y, v);
    alpha = rho / dot(r0, v);
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) s[k] = r[k] - alpha * v[k];
    m.solve(s, z);
    a.apply(z, t);
    double tt = 0.0, ts = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : tt, ts)
    for (int k = 0; k < n; ++k) {
      tt += t[k] * t[k];
      ts += t[k] * s[k];
    }
    w = tt > 0.0 ? ts / tt : 0.0;
    double rr = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : rr)
    for (int k = 0; k < n; ++k) {
      x[k] += alpha * y[k] + w * z[k];
      r[k] = s[k] - w * t[k];
      rr += r[k] * r[k];
    }
    r2 = rr;
    ++i;
  }
  const double res = std::sqrt(r2 / b2);
  return {i, res, res <= tol};
}

// Conjugate gradients in the form of Eigen's conjugate_gradient(), the same
// iteration and stopping rule (|r|² < max(tol² |b|², DBL_MIN)), the product
// fused with its dot product and the vector updates threaded.
SolveReport conjugate_gradients(const SparseMatrix& a, const TwoLevel& m, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                                double tol, int max_iter) {
  const auto n = static_cast<int>(b.size());
  Eigen::VectorXd r(n), p(n), z(n), q(n), rc;
  row_product<1>(a, x.data(), r.data());  // A x, then r = b − A x
  double b2 = 0.0, r2 = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : b2, r2)
  for (int i = 0; i < n; ++i) {
    r[i] = b[i] - r[i];
    b2 += b[i] * b[i];
    r2 += r[i] * r[i];
  }
  if (b2 == 0.0) {
    x.setZero();
    return {0, 0.0, true};
  }
  const double threshold = std::max(tol * tol * b2, std::numeric_limits<double>::min());
  if (r2 < threshold) return {0, std::sqrt(r2 / b2), true};
  double rz = m.apply(r, p, rc);
  int i = 0;
  while (i < max_iter) {
    row_product<1>(a, p.data(), q.data());
    double pq = 0.0;  // over the rows as the threads took them when the product was fused with it
#pragma omp parallel for schedule(static) reduction(+ : pq)
    for (int row = 0; row < n; ++row) pq += p[row] * q[row];
    const double alpha = rz / pq;
    r2 = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : r2)
    for (int k = 0; k < n; ++k) {
      x[k] += alpha * p[k];
      r[k] -= alpha * q[k];
      r2 += r[k] * r[k];
    }
    if (r2 < threshold) break;
    const double rz_old = rz;
    rz = m.apply(r, z, rc);
    const double beta = rz / rz_old;
#pragma omp parallel for schedule(static)
    for (int k = 0; k < n; ++k) p[k] = z[k] + beta * p[k];
    ++i;
  }
  const double res = std::sqrt(r2 / b2);
  return {i, res, res <= tol};
}

template <class S>
void prepare(S&, const CoupledBlocks&) {}
void prepare(Eigen::BiCGSTAB<SparseMatrix, BlockJacobi>& s, const CoupledBlocks& b) {
  s.preconditioner().set_blocks(b);
}

template <class Solver>
class EigenSolver : public LinearSolver {
 public:
  using LinearSolver::solve;
  EigenSolver(std::string_view name, double tol, int max_iter) : name_(name), tol_(tol), max_iter_(max_iter) {}
  SolveReport solve(const SparseMatrix& a, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                    const CoupledBlocks& blocks) const override {
    Solver s;
    prepare(s, blocks);
    s.setTolerance(tol_);
    s.setMaxIterations(max_iter_);
    s.compute(a);
    if (s.info() != Eigen::Success) return {0, 1.0, false};
    x = s.solveWithGuess(b, x);
    return {static_cast<int>(s.iterations()), s.error(), s.info() == Eigen::Success};
  }
  [[nodiscard]] std::string_view name() const override { return name_; }

 protected:
  std::string_view name_;
  double tol_;
  int max_iter_;
};

// Conjugate gradients with the two-level preconditioner (symmetric positive definite systems).
class TwoLevelCg final : public LinearSolver {
 public:
  TwoLevelCg(double tol, int max_iter) : tol_(tol), max_iter_(max_iter) {}
  using LinearSolver::solve;
  SolveReport solve(const SparseMatrix& a, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                    const CoupledBlocks&) const override {
    TwoLevel m;
    m.factorize(a);
    if (m.info() != Eigen::Success) return {0, 1.0, false};
    return conjugate_gradients(a, m, b, x, tol_, max_iter_);
  }
  [[nodiscard]] std::string_view name() const override { return "cg+two-level"; }

 private:
  double tol_;
  int max_iter_;
};

// The block-Jacobi BiCGSTAB of EigenSolver on sparse matrices, matrix-free on the structured velocity system.
class BlockSolver final : public EigenSolver<Eigen::BiCGSTAB<SparseMatrix, BlockJacobi>> {
 public:
  BlockSolver(double tol, int max_iter) : EigenSolver("bicgstab+block-jacobi", tol, max_iter) {}
  using EigenSolver::solve;
  SolveReport solve(const VelocitySystem& a, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                    const CoupledBlocks& blocks) const override {
    if (!a.constraints.empty()) {  // Pᵀ A P u = Pᵀ b, x = P u
      Eigen::VectorXd rb = b;
      a.gather(rb);
      for (const VelocitySystem::Constraint& c : a.constraints) x[2 * c.particle] = x[2 * c.particle + 1] = 0.0;
      ReducedMarkerSchur m;
      m.factorize(a);
      const SolveReport r = bicgstab(ReducedSystem(a), m, rb, x, tol_, max_iter_);
      a.expand(x);
      return r;
    }
    StructuredBlockJacobi m;
    m.factorize(a, blocks);
    return bicgstab(a, m, b, x, tol_, max_iter_);
  }
};

}  // namespace

void VelocitySystem::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  y.resize(2 * scalar.rows());
  row_product<2>(scalar, x.data(), y.data());
  add_extra(*this, 1.0, x, y);
}

void VelocitySystem::subtract_extra(double c, const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  add_extra(*this, -c, x, y);
}

void VelocitySystem::expand(Eigen::VectorXd& x) const {
  // Each marker reads only the fluid it follows: threads take markers in turn
  // once there are a few cells' worth.
  const auto nc = static_cast<int>(constraints.size());
#pragma omp parallel for schedule(static) if (constraint_particles.size() > kThreadedWeights)
  for (int q = 0; q < nc; ++q) {
    const Constraint& c = constraints[static_cast<std::size_t>(q)];
    const auto [sx, sy] = followed(c, [&x](int j) { return std::pair{x[2 * j], x[2 * j + 1]}; });
    x[2 * c.particle] = sx;
    x[2 * c.particle + 1] = sy;
  }
}

void VelocitySystem::gather(Eigen::VectorXd& y) const {
  for (const Constraint& c : constraints) {
    const double yx = y[2 * c.particle], yy = y[2 * c.particle + 1];
    for_each_followed(c, [&](int j, double w) {
      y[2 * j] += w * yx;
      y[2 * j + 1] += w * yy;
    });
    y[2 * c.particle] = y[2 * c.particle + 1] = 0.0;
  }
}

SparseMatrix VelocitySystem::assemble() const {
  std::vector<Eigen::Triplet<double>> t;
  for (int r = 0; r < scalar.outerSize(); ++r) {
    for (SparseMatrix::InnerIterator it(scalar, r); it; ++it) {
      t.emplace_back(2 * r, 2 * static_cast<int>(it.col()), it.value());
      t.emplace_back(2 * r + 1, 2 * static_cast<int>(it.col()) + 1, it.value());
    }
  }
  for_each_extra(*this, [&](int row, int col, double v) { t.emplace_back(row, col, v); });
  SparseMatrix a(unknowns(), unknowns());
  a.setFromTriplets(t.begin(), t.end());
  return a;
}

std::shared_ptr<const LinearSolver> make_solver(SolverKind kind, double tolerance, int max_iterations) {
  // Symmetric systems are stored whole (Lower | Upper): Eigen then threads the products.
  switch (kind) {
    case SolverKind::bicgstab_jacobi:
      return std::make_shared<EigenSolver<Eigen::BiCGSTAB<SparseMatrix>>>("bicgstab+jacobi", tolerance, max_iterations);
    case SolverKind::cg_jacobi:
      return std::make_shared<EigenSolver<Eigen::ConjugateGradient<SparseMatrix, Eigen::Lower | Eigen::Upper>>>(
          "cg+jacobi", tolerance, max_iterations);
    case SolverKind::cg_incomplete_cholesky:
      return std::make_shared<EigenSolver<
          Eigen::ConjugateGradient<SparseMatrix, Eigen::Lower | Eigen::Upper, Eigen::IncompleteCholesky<double>>>>(
          "cg+ichol", tolerance, max_iterations);
    case SolverKind::cg_two_level:
      return std::make_shared<TwoLevelCg>(tolerance, max_iterations);
    case SolverKind::bicgstab_block:
      return std::make_shared<BlockSolver>(tolerance, max_iterations);
    case SolverKind::bicgstab_ilut:
      return std::make_shared<EigenSolver<Eigen::BiCGSTAB<SparseMatrix, Eigen::IncompleteLUT<double>>>>(
          "bicgstab+ilut", tolerance, max_iterations);
  }
  return nullptr;
}

}  // namespace rbc::sph
