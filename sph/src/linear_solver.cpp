#include <rbc/sph/linear_solver.hpp>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/LU>

#include <cmath>

namespace rbc::sph {

namespace {

// Eigen preconditioner for interleaved (x, y) unknowns: each pair (2q, 2q + 1)
// is inverted as its 2 × 2 diagonal block (a wall repulsion ties a particle's
// two components), except on a block of unknowns whose submatrix is
// factorised densely (its couplings to the rest are left out).
class BlockJacobi {
 public:
  using StorageIndex = int;
  enum { ColsAtCompileTime = Eigen::Dynamic, MaxColsAtCompileTime = Eigen::Dynamic };
  BlockJacobi() = default;
  void set_block(const CoupledBlock& b) { block_ = b; }
  template <class M>
  BlockJacobi& analyzePattern(const M&) {
    return *this;
  }
  template <class M>
  BlockJacobi& factorize(const M& a) {
    const Eigen::Index n = a.rows();
    pairs_.assign(static_cast<std::size_t>(2 * n + 2), 0.0);  // row r: (A_r,2q, A_r,2q+1), q = r / 2
    std::vector<int> where(static_cast<std::size_t>(n), -1);
    for (std::size_t k = 0; k < block_.size(); ++k) where[static_cast<std::size_t>(block_[k])] = static_cast<int>(k);
    const auto nb = static_cast<Eigen::Index>(block_.size());
    Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(nb, nb);
    for (Eigen::Index r = 0; r < a.outerSize(); ++r) {
      for (typename M::InnerIterator it(a, r); it; ++it) {
        const auto row = it.row(), col = it.col();
        if (row / 2 == col / 2 && (n % 2 == 0 || row < n - 1))
          pairs_[static_cast<std::size_t>(2 * row + col % 2)] += it.value();
        const int br = where[static_cast<std::size_t>(row)], bc = where[static_cast<std::size_t>(col)];
        if (br >= 0 && bc >= 0) dense(br, bc) += it.value();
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
    if (nb > 0) lu_.compute(dense);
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
    if (!block_.empty()) {
      Eigen::VectorXd bb(static_cast<Eigen::Index>(block_.size()));
      for (std::size_t k = 0; k < block_.size(); ++k) bb[static_cast<Eigen::Index>(k)] = b[block_[k]];
      const Eigen::VectorXd xb = lu_.solve(bb);
      for (std::size_t k = 0; k < block_.size(); ++k) x[block_[k]] = xb[static_cast<Eigen::Index>(k)];
    }
    return x;
  }
  [[nodiscard]] Eigen::ComputationInfo info() const { return Eigen::Success; }

 private:
  CoupledBlock block_;
  std::vector<double> pairs_;  ///< the inverted 2 × 2 blocks, row-major, 4 per pair
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
};

template <class S>
void prepare(S&, const CoupledBlock&) {}
void prepare(Eigen::BiCGSTAB<SparseMatrix, BlockJacobi>& s, const CoupledBlock& b) { s.preconditioner().set_block(b); }

template <class Solver>
class EigenSolver final : public LinearSolver {
 public:
  EigenSolver(std::string_view name, double tol, int max_iter) : name_(name), tol_(tol), max_iter_(max_iter) {}
  SolveReport solve(const SparseMatrix& a, const Eigen::VectorXd& b, Eigen::VectorXd& x,
                    const CoupledBlock& block) const override {
    Solver s;
    prepare(s, block);
    s.setTolerance(tol_);
    s.setMaxIterations(max_iter_);
    s.compute(a);
    if (s.info() != Eigen::Success) return {0, 1.0, false};
    x = s.solveWithGuess(b, x);
    return {static_cast<int>(s.iterations()), s.error(), s.info() == Eigen::Success};
  }
  [[nodiscard]] std::string_view name() const override { return name_; }

 private:
  std::string_view name_;
  double tol_;
  int max_iter_;
};

}  // namespace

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
    case SolverKind::bicgstab_block:
      return std::make_shared<EigenSolver<Eigen::BiCGSTAB<SparseMatrix, BlockJacobi>>>("bicgstab+block-jacobi",
                                                                                       tolerance, max_iterations);
    case SolverKind::bicgstab_ilut:
      return std::make_shared<EigenSolver<Eigen::BiCGSTAB<SparseMatrix, Eigen::IncompleteLUT<double>>>>(
          "bicgstab+ilut", tolerance, max_iterations);
  }
  return nullptr;
}

}  // namespace rbc::sph
