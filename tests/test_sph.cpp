// SPH flow solver: kernel, analytic channel flows, rest, flux through the stenosis.
#include <rbc/cases/analytic.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/sph/band_lu.hpp>
#include <rbc/sph/kernel.hpp>
#include <rbc/sph/linear_solver.hpp>
#include <rbc/sph/row_product.hpp>
#include <rbc/sph/setup.hpp>
#include <rbc/sph/simulation.hpp>

#include <gtest/gtest.h>
#include <Eigen/LU>
#include <Eigen/SparseLU>

#include <omp.h>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <vector>

namespace rbc::sph {
namespace {

using cases::analytic::couette_startup;
using cases::analytic::poiseuille_startup;

constexpr double kUmax = 0.12005;  // MODEL.md §2

// ---- linear solvers -------------------------------------------------------------

// The implicit step's pressure system in miniature: a wide-stencil Laplacian
// (every point within 2.6 spacings, weights falling with distance, like the
// SPH kernel's) on a long periodic strip with closed ends across it, plus the
// small mass term that keeps it definite.
SparseMatrix poisson_strip(int nx, int ny, double mass) {
  std::vector<Eigen::Triplet<double>> t;
  const int reach = 2;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int r = j * nx + i;
      double diag = mass;
      for (int dj = -reach; dj <= reach; ++dj) {
        for (int di = -reach; di <= reach; ++di) {
          const double d2 = di * di + dj * dj;
          if ((di == 0 && dj == 0) || d2 > 2.6 * 2.6 || j + dj < 0 || j + dj >= ny) continue;
          const double w = 1.0 / d2;
          t.emplace_back(r, (j + dj) * nx + (i + di + nx) % nx, -w);
          diag += w;
        }
      }
      t.emplace_back(r, r, diag);
    }
  }
  SparseMatrix a(nx * ny, nx * ny);
  a.setFromTriplets(t.begin(), t.end());
  return a;
}

TEST(LinearSolver, TwoLevelCgAgreesWithJacobiCgInAFractionOfItsIterations) {
  const SparseMatrix a = poisson_strip(240, 40, 1e-4);
  Eigen::VectorXd b(a.rows());
  for (Eigen::Index k = 0; k < b.size(); ++k)
    b[k] = std::sin(0.01 * static_cast<double>(k)) + 0.1 * static_cast<double>((k * 7919) % 13);
  Eigen::VectorXd xj = Eigen::VectorXd::Zero(a.rows()), x2 = xj;
  const SolveReport rj = make_solver(SolverKind::cg_jacobi, 1e-10, 20000)->solve(a, b, xj);
  const SolveReport r2 = make_solver(SolverKind::cg_two_level, 1e-10, 20000)->solve(a, b, x2);
  ASSERT_TRUE(rj.converged);
  ASSERT_TRUE(r2.converged);
  EXPECT_LT((a * x2 - b).norm(), 1e-9 * b.norm());
  EXPECT_LT((x2 - xj).norm(), 1e-7 * xj.norm());
  std::printf("9600 unknowns, 20 per row, tolerance 1e-10: Jacobi CG %d iterations, two-level CG %d\n", rj.iterations,
              r2.iterations);
  EXPECT_LT(4 * r2.iterations, rj.iterations);
}

// The implicit velocity system with two cells in miniature: the strip plus two
// groups of unknowns tied 1e6 times more stiffly among themselves (a cell's
// membrane and the fluid touching it), far apart on the strip.
TEST(LinearSolver, EachCellsBlockAloneSolvesAsTheirUnionDoes) {
  SparseMatrix a = poisson_strip(60, 10, 1e-4);
  std::vector<Eigen::Triplet<double>> t;
  auto group = [&](int first, int count) {
    std::vector<int> g;
    for (int k = first; k < first + count; ++k) g.push_back(k);
    for (const int i : g) {
      for (const int j : g) t.emplace_back(i, j, i == j ? 1e6 * (count - 1) : -1e6 * (1.0 + 0.01 * ((i + j) % 3)));
    }
    return g;
  };
  const std::vector<int> ga = group(100, 40), gb = group(400, 40);  // rows 1-2 and 6-7 of the strip: not coupled
  SparseMatrix stiff(a.rows(), a.cols());
  stiff.setFromTriplets(t.begin(), t.end());
  a += stiff;
  Eigen::VectorXd b(a.rows());
  for (Eigen::Index k = 0; k < b.size(); ++k) b[k] = std::cos(0.03 * static_cast<double>(k));
  std::vector<int> both = ga;
  both.insert(both.end(), gb.begin(), gb.end());
  const auto solver = make_solver(SolverKind::bicgstab_block, 1e-10, 5000);
  Eigen::VectorXd x_each = Eigen::VectorXd::Zero(a.rows()), x_union = x_each, x_none = x_each;
  const SolveReport each = solver->solve(a, b, x_each, {ga, gb});
  const SolveReport uni = solver->solve(a, b, x_union, {both});
  const SolveReport none = solver->solve(a, b, x_none);
  ASSERT_TRUE(each.converged);
  ASSERT_TRUE(uni.converged);
  EXPECT_LT((a * x_each - b).norm(), 1e-9 * b.norm());
  // Two uncoupled blocks factorised alone are their union's factorisation: the same iterates.
  EXPECT_EQ(each.iterations, uni.iterations);
  EXPECT_LT((x_each - x_union).norm(), 1e-12 * x_union.norm());
  std::printf(
      "600 unknowns, two stiff groups of 40: %d iterations with a block per group, %d with 2 x 2 blocks only%s\n",
      each.iterations, none.iterations, none.converged ? "" : " (not converged)");
  EXPECT_TRUE(!none.converged || each.iterations < none.iterations);
}

// ---- kernel -------------------------------------------------------------------

// A velocity system in the implicit step's form: S the strip's Laplacian
// plus a mass term (one scalar row per particle), wall-repulsion blocks on
// the first row, a dense symmetric block tying 30 particles 1e4 times more
// stiffly (a membrane) and rank-one contacts of three particles each.
VelocitySystem velocity_strip() {
  VelocitySystem v;
  const int nx = 40, ny = 8;
  v.scalar = poisson_strip(nx, ny, 5.0);
  for (int i = 0; i < nx; ++i) v.pair_blocks.push_back({i, 3.0 + 0.1 * i, 0.5 + 0.01 * i, 2.0});
  v.pair_blocks.push_back({3, 1.0, -0.25, 1.5});  // a particle with two wall neighbours: its blocks add
  VelocitySystem::DenseBlock& d = v.dense_blocks.emplace_back();
  for (int k = 0; k < 30; ++k) d.particles.push_back(4 * nx + 5 + k);
  Eigen::MatrixXd g(60, 60);
  for (int r = 0; r < 60; ++r)
    for (int c = 0; c < 60; ++c) g(r, c) = std::sin(0.37 * r + 0.11 * c * c);
  d.k = 1e4 * (g * g.transpose() / 60.0 + Eigen::MatrixXd::Identity(60, 60));
  for (int q = 0; q < 12; ++q) {
    const double t = 0.1 + 0.07 * q, a = 0.3 * q;
    v.rank_one.push_back(
        {{3 * nx + 5 + q, 4 * nx + 5 + q, 4 * nx + 6 + q}, {1.0, -(1.0 - t), -t}, std::cos(a), std::sin(a), 50.0 + q});
  }
  // Membrane ties (sph.membrane_tie): a node of the dense block and five
  // fluid particles outside it, weights 1 and −φ (Σ φ = 1).
  for (int q = 0; q < 6; ++q) {
    v.ties.push_back({static_cast<int>(v.tie_particles.size()), 6, 200.0 + 10.0 * q});
    v.tie_particles.push_back(4 * nx + 5 + 4 * q);
    v.tie_weights.push_back(1.0);
    for (int j = 0; j < 5; ++j) {
      v.tie_particles.push_back(5 * nx + 3 + 4 * q + j);
      v.tie_weights.push_back(-(0.1 + 0.05 * j) / 1.5);
    }
  }
  return v;
}

// A membrane tie is a friction between a node and the weighted mean of the
// fluid around it: it leaves a common velocity alone, opposes the node's
// slip, and its forces on the node and the fluid sum to zero (momentum).
TEST(LinearSolver, MembraneTieDampsOnlySlipAndConservesMomentum) {
  VelocitySystem v;
  const int n = 8;
  v.scalar.resize(n, n);
  v.ties.push_back({0, 4, 7.0});
  v.tie_particles = {2, 0, 5, 7};
  v.tie_weights = {1.0, -0.5, -0.3, -0.2};
  Eigen::VectorXd common(2 * n), y;
  for (int i = 0; i < n; ++i) {
    common[2 * i] = 0.3;
    common[2 * i + 1] = -1.1;
  }
  v.apply(common, y);
  EXPECT_LT(y.norm(), 1e-14) << "moving together: no friction";
  Eigen::VectorXd slip = Eigen::VectorXd::Zero(2 * n);
  slip[2 * 2] = 1.0;  // the node alone moves along x
  v.apply(slip, y);
  EXPECT_DOUBLE_EQ(y[2 * 2], 7.0) << "the friction on the node opposes its slip";
  EXPECT_DOUBLE_EQ(y[2 * 0], -3.5);
  EXPECT_DOUBLE_EQ(y[2 * 5], -0.3 * 7.0);
  double fx = 0.0, fy = 0.0;
  for (int i = 0; i < n; ++i) {
    fx += y[2 * i];
    fy += y[2 * i + 1];
  }
  EXPECT_NEAR(fx, 0.0, 1e-14) << "the reaction on the fluid balances it";
  EXPECT_EQ(fy, 0.0) << "the components do not mix";
}

// The block solver on the structured system v and on its assembled matrix,
// with `block` solved exactly in both preconditioners: both converge to the
// same solution, in the same iterations to rounding's reach (the same
// iteration with the same preconditioner).
void expect_structured_solves_as_assembled(const VelocitySystem& v, const Eigen::VectorXd& b,
                                           const std::vector<int>& block, const char* what) {
  const SparseMatrix a = v.assemble();
  const auto solver = make_solver(SolverKind::bicgstab_block, 1e-12, 2000);
  Eigen::VectorXd xs = Eigen::VectorXd::Zero(a.rows()), xa = xs;
  const SolveReport rs = solver->solve(v, b, xs, {block});
  const SolveReport ra = solver->solve(a, b, xa, {block});
  ASSERT_TRUE(rs.converged);
  ASSERT_TRUE(ra.converged);
  EXPECT_LT((a * xs - b).norm(), 1e-11 * b.norm());
  EXPECT_LT((xs - xa).norm(), 1e-10 * xa.norm());
  EXPECT_LE(std::abs(rs.iterations - ra.iterations), 1);
  std::printf("%s: %d iterations structured, %d assembled\n", what, rs.iterations, ra.iterations);
}

// The structured system's product and its assembled matrix agree, and the
// block solver's matrix-free solve finds the assembled system's solution.
TEST(LinearSolver, StructuredVelocitySystemSolvesAsItsAssembledMatrix) {
  const VelocitySystem v = velocity_strip();
  const SparseMatrix a = v.assemble();
  ASSERT_EQ(a.rows(), 2 * 320);
  Eigen::VectorXd x(a.rows()), y, b(a.rows());
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    x[k] = std::sin(0.05 * static_cast<double>(k)) + 0.1 * static_cast<double>(k % 7);
    b[k] = std::cos(0.03 * static_cast<double>(k));
  }
  v.apply(x, y);
  EXPECT_LT((y - a * x).norm(), 1e-13 * (a * x).norm());
  Eigen::VectorXd y2 = a * x;
  v.subtract_extra(1.0, x, y2);  // leaves S ⊗ I₂ x
  for (int r = 0; r < 320; ++r) {
    double sx = 0.0, sy = 0.0;
    for (SparseMatrix::InnerIterator it(v.scalar, r); it; ++it) {
      sx += it.value() * x[2 * it.col()];
      sy += it.value() * x[2 * it.col() + 1];
    }
    EXPECT_NEAR(y2[2 * r], sx, 1e-9 * std::abs(sx) + 1e-9);
    EXPECT_NEAR(y2[2 * r + 1], sy, 1e-9 * std::abs(sy) + 1e-9);
  }
  std::vector<int> block;
  for (const int p : v.dense_blocks[0].particles) {
    block.push_back(2 * p);
    block.push_back(2 * p + 1);
  }
  expect_structured_solves_as_assembled(v, b, block, "dense membrane block");
}

// A membrane block in the form shared_membrane's Jacobian gives it (a band
// plus a symmetric rank-one part, as the particles coupling now passes it):
// the structured solve, whose preconditioner factorises the coupled block's
// band sparsely and adds the rank-one part by Woodbury, finds the assembled
// system's solution, in the iterations of the assembled system's dense
// block factorisation (the same preconditioner, to rounding).
TEST(LinearSolver, BandedMembraneBlockIsPreconditionedAsItsDenseForm) {
  VelocitySystem v = velocity_strip();
  const VelocitySystem::DenseBlock dense = v.dense_blocks[0];
  v.dense_blocks.clear();
  VelocitySystem::BandedBlock& m = v.banded_blocks.emplace_back();
  m.particles = dense.particles;
  const auto nu = static_cast<Eigen::Index>(2 * m.particles.size());
  std::vector<Eigen::Triplet<double>> t;
  for (Eigen::Index r = 0; r < nu; ++r) {  // a stiff ring of springs: each unknown tied to the next two, periodically
    t.emplace_back(r, r, 3e4);
    for (Eigen::Index d = 1; d <= 2; ++d) {
      const Eigen::Index c = (r + 2 * d) % nu;
      t.emplace_back(r, c, -0.7e4 / static_cast<double>(d));
      t.emplace_back(c, r, -0.7e4 / static_cast<double>(d));
    }
  }
  m.band.resize(nu, nu);
  m.band.setFromTriplets(t.begin(), t.end());
  m.sigma = 2e3;
  m.g.resize(nu);
  for (Eigen::Index k = 0; k < nu; ++k) m.g[k] = std::cos(0.21 * static_cast<double>(k));
  Eigen::VectorXd b(v.unknowns());
  for (Eigen::Index k = 0; k < b.size(); ++k) b[k] = std::cos(0.03 * static_cast<double>(k));
  std::vector<int> block;
  for (const int p : m.particles) {
    block.push_back(2 * p);
    block.push_back(2 * p + 1);
  }
  // The contacts' fluid particles join the block, as in the step.
  for (const VelocitySystem::RankOne& q : v.rank_one) {
    block.push_back(2 * q.particle[0]);
    block.push_back(2 * q.particle[0] + 1);
  }
  expect_structured_solves_as_assembled(v, b, block, "banded membrane block (Woodbury structured, dense LU assembled)");
}

// Immersed markers in miniature: a strip of 320 fluid particles and, after
// them, 12 massless markers (rows of S empty), each following five fluid
// particles (Σ w = 1), in two cells whose membranes are stiff spring chains
// (banded blocks) plus an area-like rank-one part. The block solver eliminates the markers
// (Pᵀ A P u = Pᵀ b, x = P u) and finds what a direct solve of the reduced
// system finds; the markers end where their weights put them; spreading
// conserves momentum; and the banded block's product is its assembled
// matrix's.
void expect_markers_eliminated(int shift, int per = 6) {
  // Longer chains in a longer strip: a marker then shares fluid only with
  // its neighbours along the chain (none a row further on), as round a membrane.
  const int nx = per > 6 ? 5 * per : 40, ny = 8, nf = nx * ny, nm = 2 * per, n = nf + nm;
  VelocitySystem v;
  {
    const SparseMatrix strip = poisson_strip(nx, ny, 5.0);
    std::vector<Eigen::Triplet<double>> t;
    for (int r = 0; r < nf; ++r)
      for (SparseMatrix::InnerIterator it(strip, r); it; ++it) t.emplace_back(r, it.col(), it.value());
    for (int k = nf; k < n; ++k) t.emplace_back(k, k, 0.0);  // a marker: no mass, no fluid pair
    v.scalar.resize(n, n);
    v.scalar.setFromTriplets(t.begin(), t.end());
  }
  for (int i = 0; i < nx; ++i) v.pair_blocks.push_back({i, 3.0 + 0.1 * i, 0.5 + 0.01 * i, 2.0});
  // Two cells of `per` markers each, side by side (shift 0: the first's last
  // marker and the second's first follow one fluid particle in common, and
  // the preconditioner inverts them together) or apart (each alone).
  for (int cell = 0; cell < 2; ++cell) {
    VelocitySystem::BandedBlock& m = v.banded_blocks.emplace_back();
    std::vector<Eigen::Triplet<double>> t;
    for (int l = 0; l < per; ++l) {
      const int k = cell * per + l;
      m.particles.push_back(nf + k);
      for (int d = 0; d < 2; ++d) {
        const int u = 2 * l + d;
        t.emplace_back(u, u, 2e4 * (1.0 + 0.1 * d + 0.2 * cell));
        if (l + 1 < per) {
          t.emplace_back(u, u + 2, -1e4);
          t.emplace_back(u + 2, u, -1e4);
        }
      }
      const int fluid0 = 3 * nx + 4 + 2 * k + (cell == 1 ? shift : 0);  // rows 3 and 4 under marker k
      v.constraints.push_back({nf + k, static_cast<int>(v.constraint_particles.size()), 5});
      const int follow[5] = {fluid0, fluid0 + 1, fluid0 + nx, fluid0 + nx + 1, fluid0 + 2};
      const double w[5] = {0.3, 0.25, 0.2, 0.15, 0.1};
      for (int q = 0; q < 5; ++q) {
        v.constraint_particles.push_back(follow[q]);
        v.constraint_weights.push_back(w[q]);
      }
    }
    m.band.resize(2 * per, 2 * per);
    m.band.setFromTriplets(t.begin(), t.end());
    m.sigma = 3e3 * (1 + cell);
    m.g.resize(2 * per);
    for (int u = 0; u < 2 * per; ++u) m.g[u] = std::sin(0.7 * u + 0.2 + cell);
  }

  // The banded block's product and its assembled entries agree.
  const SparseMatrix a = v.assemble();
  Eigen::VectorXd x(2 * n), y, b(2 * n);
  for (int k = 0; k < 2 * n; ++k) {
    x[k] = std::sin(0.05 * k) + 0.1 * (k % 7);
    b[k] = std::cos(0.03 * k);
  }
  v.apply(x, y);
  EXPECT_LT((y - a * x).norm(), 1e-13 * (a * x).norm());
  // Spreading conserves momentum (Σ w = 1): gather keeps each component's sum.
  Eigen::VectorXd g = b;
  v.gather(g);
  double sx = 0.0, sy = 0.0, gx = 0.0, gy = 0.0;
  for (int i = 0; i < n; ++i) {
    sx += b[2 * i];
    sy += b[2 * i + 1];
    gx += g[2 * i];
    gy += g[2 * i + 1];
  }
  EXPECT_NEAR(gx, sx, 1e-12 * std::abs(sx));
  EXPECT_NEAR(gy, sy, 1e-12 * std::abs(sy));
  for (int k = nf; k < n; ++k) EXPECT_EQ(g[2 * k], 0.0);

  // The reference: P (2n × 2nf) explicitly, (Pᵀ A P) u = Pᵀ b by sparse LU.
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < nf; ++i) {
    t.emplace_back(2 * i, 2 * i, 1.0);
    t.emplace_back(2 * i + 1, 2 * i + 1, 1.0);
  }
  for (const VelocitySystem::Constraint& c : v.constraints)
    for (int r = c.first; r < c.first + c.count; ++r)
      for (int d = 0; d < 2; ++d)
        t.emplace_back(2 * c.particle + d, 2 * v.constraint_particles[r] + d, v.constraint_weights[r]);
  Eigen::SparseMatrix<double> p(2 * n, 2 * nf);
  p.setFromTriplets(t.begin(), t.end());
  const Eigen::SparseMatrix<double> ac = a, reduced = p.transpose() * ac * p;
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(reduced);
  ASSERT_EQ(lu.info(), Eigen::Success);
  const Eigen::VectorXd u = lu.solve(Eigen::VectorXd(p.transpose() * b));
  const Eigen::VectorXd x_ref = p * u;

  const auto solver = make_solver(SolverKind::bicgstab_block, 1e-12, 2000);
  Eigen::VectorXd xs = Eigen::VectorXd::Constant(2 * n, 0.5);  // a guess on the markers too: ignored
  const SolveReport r = solver->solve(v, b, xs);
  ASSERT_TRUE(r.converged);
  EXPECT_LT((xs - x_ref).norm(), 1e-10 * x_ref.norm());
  for (const VelocitySystem::Constraint& c : v.constraints) {
    double ux = 0.0, uy = 0.0;
    for (int q = c.first; q < c.first + c.count; ++q) {
      ux += v.constraint_weights[q] * xs[2 * v.constraint_particles[q]];
      uy += v.constraint_weights[q] * xs[2 * v.constraint_particles[q] + 1];
    }
    EXPECT_DOUBLE_EQ(xs[2 * c.particle], ux) << "marker " << c.particle;
    EXPECT_DOUBLE_EQ(xs[2 * c.particle + 1], uy) << "marker " << c.particle;
  }
  // The chains' stiffness, spread onto the followed particles, is inverted
  // inside the preconditioner (against the fluid's diagonal): few iterations.
  std::printf("markers eliminated (cells %s, %d markers each): %d iterations, |x - x_direct| / |x_direct| %.2g\n",
              shift == 0 ? "touching" : "apart", per, r.iterations, (xs - x_ref).norm() / x_ref.norm());
  EXPECT_LE(r.iterations, 30);
}

TEST(LinearSolver, ConstrainedMarkersAreEliminatedAsADirectSolveDoes) {
  expect_markers_eliminated(0);
  expect_markers_eliminated(10);
  // Longer chains: their B is a band narrow enough for BandLu (kl = ku = 9
  // of 48 and, touching, of 96 unknowns); the short ones' goes to SparseLU.
  expect_markers_eliminated(0, 24);
  expect_markers_eliminated(10, 24);
}

// A ring-banded matrix like one cell's B = I + K G (each node coupled to
// those within `reach` places round the ring, two unknowns a node), its
// diagonal small against the rest so that partial pivoting must exchange
// rows: the zigzag order opens the ring into a band of at most 2·2·reach + 3
// unknowns each side, and the banded LU solves as Eigen's dense LU does.
TEST(BandLu, SolvesARingBandAsDenseLuDoes) {
  const int nodes = 88, reach = 8, n = 2 * nodes;
  unsigned state = 2024u;
  auto uniform = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / 16777216.0 - 0.5;
  };
  std::vector<Eigen::Triplet<double>> t;
  for (int a = 0; a < nodes; ++a)
    for (int d = -reach; d <= reach; ++d) {
      const int b = (a + d + nodes) % nodes;
      for (int ca = 0; ca < 2; ++ca)
        for (int cb = 0; cb < 2; ++cb)
          t.emplace_back(2 * a + ca, 2 * b + cb, uniform() + (d == 0 && ca == cb ? 0.01 : 0.0));
    }
  Eigen::SparseMatrix<double> a(n, n);
  a.setFromTriplets(t.begin(), t.end());
  const std::vector<int> order = BandLu::ring_order(nodes, 2);
  ASSERT_EQ(order.size(), static_cast<std::size_t>(n));
  std::vector<int> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (int k = 0; k < n; ++k) ASSERT_EQ(sorted[static_cast<std::size_t>(k)], k);  // a permutation
  const auto [kl, ku] = BandLu::bandwidths(a, order);
  EXPECT_LE(kl, 2 * (2 * reach + 1) + 1);
  EXPECT_LE(ku, 2 * (2 * reach + 1) + 1);
  std::vector<int> natural(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) natural[static_cast<std::size_t>(k)] = k;
  EXPECT_EQ(BandLu::bandwidths(a, natural), std::make_pair(n - 1, n - 1));  // the ring's closing corners
  BandLu lu;
  ASSERT_TRUE(lu.factorize(a, order, kl, ku));
  const Eigen::MatrixXd dense(a);
  const Eigen::PartialPivLU<Eigen::MatrixXd> ref(dense);
  Eigen::VectorXd b(n), work;
  for (int k = 0; k < n; ++k) b[k] = uniform();
  Eigen::VectorXd x = b;
  lu.solve(x, work);
  const Eigen::VectorXd x_ref = ref.solve(b);
  const double err = (x - x_ref).norm() / x_ref.norm();
  std::printf("ring band n %d, kl %d, ku %d: |x - x_dense| / |x_dense| %.2g, |a x - b| / |b| %.2g\n", n, kl, ku, err,
              (dense * x - b).norm() / b.norm());
  EXPECT_LT(err, 1e-10);
  EXPECT_LT((dense * x - b).norm() / b.norm(), 1e-12);
  // Bandwidths narrower than the matrix's are refused, not written past.
  EXPECT_THROW(lu.factorize(a, order, kl - 1, ku), std::invalid_argument);
  // A zero column is singular: reported, not divided by.
  Eigen::SparseMatrix<double> singular = a;
  for (Eigen::SparseMatrix<double>::InnerIterator it(singular, 5); it; ++it) it.valueRef() = 0.0;
  EXPECT_FALSE(lu.factorize(singular, order, kl, ku));
}

// ---- neighbour lists ---------------------------------------------------------------

// Random moving particles in a periodic strip and a row of walls: the lists
// hold exactly the pairs nearer than the cutoff (by brute force, minimum
// image in x), whatever the number of threads building them, and the moving
// particles come out sorted by cell, each keeping its identity.
TEST(NeighbourLists, HoldExactlyThePairsWithinTheCutoffForAnyThreadCount) {
  const double length = 10.0, cutoff = 0.9, y0 = -2.0, y1 = 2.0;
  const int n_moving = 700, n_wall = 60;
  ParticleArrays base;
  base.resize(n_moving + n_wall);
  unsigned state = 12345u;
  auto uniform = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / 16777216.0;
  };
  for (int i = 0; i < n_moving + n_wall; ++i) {
    const bool wall = i >= n_moving;
    base.x[i] = wall ? (i - n_moving) * length / n_wall : length * uniform();
    base.y[i] = wall ? y0 : y0 + (y1 - y0) * uniform();
    base.kind[i] = wall ? Kind::wall : Kind::plasma;
    base.id[i] = i;
  }
  auto near = [&](const ParticleArrays& p, int i, int j) {
    const double rx = min_image(p.x[i] - p.x[j], length), ry = p.y[i] - p.y[j];
    return rx * rx + ry * ry < cutoff * cutoff;
  };
  std::vector<int> first_index;
  for (const int threads : {1, 2, 3}) {
    ParticleArrays p = base;
    NeighbourLists lists(length, cutoff, y0, y1);
    omp_set_num_threads(threads);
    lists.rebuild(p, n_moving);
    omp_set_num_threads(1);
    int pairs = 0;
    for (int i = 0; i < n_moving; ++i) {
      std::vector<int> got(lists.index.begin() + lists.start[i], lists.index.begin() + lists.start[i + 1]), want;
      for (int j = 0; j < n_moving + n_wall; ++j)
        if (j != i && near(p, i, j)) want.push_back(j);
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, want) << "particle " << i << ", " << threads << " threads";
      pairs += static_cast<int>(want.size());
      EXPECT_EQ(p.x[i], base.x[p.id[i]]);
    }
    for (int w = n_moving; w < n_moving + n_wall; ++w) {
      std::vector<int> got(lists.wall_index.begin() + lists.wall_start[w - n_moving],
                           lists.wall_index.begin() + lists.wall_start[w - n_moving + 1]),
          want;
      for (int j = 0; j < n_moving; ++j)
        if (near(p, w, j)) want.push_back(j);
      std::sort(got.begin(), got.end());
      ASSERT_EQ(got, want) << "wall particle " << w << ", " << threads << " threads";
    }
    EXPECT_GT(pairs, 20 * n_moving);  // a few tens of neighbours each: the test has pairs to find
    if (first_index.empty())
      first_index = lists.index;
    else
      EXPECT_EQ(lists.index, first_index) << threads << " threads: the lists' order depends on the threads";
  }
}

TEST(Kernel, IsNormalised) {
  const CubicSpline2D k(0.3e-6);
  // ∫ W dA = ∫ 2π r W(r) dr by the midpoint rule on 20000 intervals: error ~1e-9.
  const int n = 20000;
  const double dr = k.support() / n;
  double s = 0.0;
  for (int i = 0; i < n; ++i) {
    const double r = (i + 0.5) * dr;
    s += 2 * std::numbers::pi * r * k.w(r) * dr;
  }
  EXPECT_NEAR(s, 1.0, 1e-8);
  EXPECT_EQ(k.w(k.support()), 0.0);
}

TEST(Kernel, GradientIsTheDerivativeOfTheKernel) {
  const CubicSpline2D k(0.3e-6);
  for (double q : {0.05, 0.5, 0.99, 1.01, 1.5, 1.95}) {
    const double r = q * k.h();
    const double e = 1e-6 * k.h();
    const double fd = (k.w(r + e) - k.w(r - e)) / (2 * e);
    EXPECT_NEAR(k.grad_factor(r) * r, fd, 1e-7 * std::abs(fd) + 1e-6 * k.w(0) / k.h()) << "q = " << q;
    double w = 0, f = 0;
    EXPECT_TRUE(k.both_within(r, w, f));
    EXPECT_DOUBLE_EQ(w, k.w(r));
    EXPECT_DOUBLE_EQ(f, k.grad_factor(r));
  }
}

TEST(RowProduct, SumsEachRowInItsOwnOrderToTheBit) {
  // The solves' product four rows at a time against the one-row loop, bit for
  // bit, for one and for two interleaved components: rows of 0 to 45 entries
  // (rows shorter and longer than their group's common length), values over
  // six decades so that another order of addition would show, and a row count
  // that leaves a group of three.
  const int n = 203;
  std::vector<Eigen::Triplet<double>> t;
  std::uint64_t s = 12345;
  auto next = [&s] {  // a 64-bit LCG: the same matrix on every platform
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(s >> 11) / 9007199254740992.0;
  };
  for (int r = 0; r < n; ++r) {
    const int len = r % 17 == 5 ? 0 : static_cast<int>(46 * next());
    for (int k = 0; k < len; ++k)
      t.emplace_back(r, static_cast<int>(n * next()), (next() - 0.5) * std::pow(10.0, 6.0 * next() - 3.0));
  }
  SparseMatrix a(n, n);
  a.setFromTriplets(t.begin(), t.end());
  a.makeCompressed();
  std::vector<double> x(2 * n);
  for (double& v : x) v = (next() - 0.5) * std::pow(10.0, 4.0 * next() - 2.0);
  std::vector<double> y1(n), y2(2 * n);
  row_product<1>(a, x.data(), y1.data());
  row_product<2>(a, x.data(), y2.data());
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  int reversed_differs = 0;
  for (int r = 0; r < n; ++r) {
    double s1 = 0.0, sx = 0.0, sy = 0.0, back = 0.0;
    for (int k = outer[r]; k < outer[r + 1]; ++k) {
      s1 += val[k] * x[inner[k]];
      sx += val[k] * x[2 * inner[k]];
      sy += val[k] * x[2 * inner[k] + 1];
    }
    for (int k = outer[r + 1] - 1; k >= outer[r]; --k) back += val[k] * x[inner[k]];
    reversed_differs += static_cast<int>(back != s1);
    EXPECT_EQ(std::bit_cast<std::uint64_t>(y1[r]), std::bit_cast<std::uint64_t>(s1)) << "row " << r;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(y2[2 * r]), std::bit_cast<std::uint64_t>(sx)) << "row " << r;
    EXPECT_EQ(std::bit_cast<std::uint64_t>(y2[2 * r + 1]), std::bit_cast<std::uint64_t>(sy)) << "row " << r;
  }
  EXPECT_GT(reversed_differs, n / 4);  // the order of addition does show in these sums
}

TEST(Kernel, ValuesWithinAreBothWithinToTheBit) {
  // The pair pass's vector form against the scalar one: every W and (1/r)
  // dW/dr bit for bit, the count of pairs within, for lengths that leave a
  // remainder, across q = 1 and q = 2 and beyond the support.
  const CubicSpline2D k(0.3e-6);
  std::vector<double> r2;
  for (int i = 1; i <= 4001; ++i) {
    const double q = 2.1 * i / 4001.0;
    r2.push_back(q * k.h() * q * k.h());
  }
  for (const double q : {1.0, 2.0, std::nextafter(1.0, 0.0), std::nextafter(2.0, 0.0), std::nextafter(2.0, 3.0)})
    r2.push_back(q * k.h() * q * k.h());
  for (const int n : {0, 1, 2, 7, static_cast<int>(r2.size())}) {
    std::vector<double> w(static_cast<std::size_t>(n)), f(static_cast<std::size_t>(n));
    const int hits = k.values_within(n, r2.data(), w.data(), f.data());
    int expected = 0;
    for (int i = 0; i < n; ++i) {
      const auto u = static_cast<std::size_t>(i);
      double we = 0, fe = 0;
      expected += static_cast<int>(k.both_within(std::sqrt(r2[u]), we, fe));
      EXPECT_EQ(std::bit_cast<std::uint64_t>(w[u]), std::bit_cast<std::uint64_t>(we)) << "r² = " << r2[u];
      EXPECT_EQ(std::bit_cast<std::uint64_t>(f[u]), std::bit_cast<std::uint64_t>(fe)) << "r² = " << r2[u];
      EXPECT_EQ(k.within(std::sqrt(r2[u])), k.both_within(std::sqrt(r2[u]), we, fe));
    }
    EXPECT_EQ(hits, expected) << "n = " << n;
  }
  EXPECT_LT(k.values_within(static_cast<int>(r2.size()), r2.data(), std::vector<double>(r2.size()).data(),
                            std::vector<double>(r2.size()).data()),
            static_cast<int>(r2.size()));  // some lie beyond the support
}

TEST(Kernel, LatticeSumsAreConsistent) {
  // On the default lattice (h = 1.5 dx) the discrete zeroth moment Σ V W and
  // the gradient moment Σ V (x_j − x_i) ⊗ ∇_i W approximate 1 and the identity:
  // 1 % is the accuracy a 28-neighbour cubic spline is known to give.
  const double dx = 0.2e-6;
  const CubicSpline2D k(1.5 * dx);
  const double v = dx * dx;
  EXPECT_NEAR(v * lattice_kernel_sum(dx, dx, k.h()), 1.0, 0.01);
  Eigen::Matrix2d m = Eigen::Matrix2d::Zero();
  for (int j = -5; j <= 5; ++j) {
    for (int i = -5; i <= 5; ++i) {
      const Eigen::Vector2d r(i * dx, j * dx);  // x_j − x_i
      if (r.norm() == 0.0) continue;
      const Eigen::Vector2d grad = -r * k.grad_factor(r.norm());  // ∇_i W_ij, x_i − x_j = −r
      m += v * r * grad.transpose();
    }
  }
  EXPECT_NEAR((m - Eigen::Matrix2d::Identity()).norm(), 0.0, 0.01);
}

// ---- analytic flows -----------------------------------------------------------

// Every flow test runs for both time integrations (sph.time_integration).
class Scheme : public ::testing::TestWithParam<const char*> {};
INSTANTIATE_TEST_SUITE_P(Sph, Scheme, ::testing::Values("explicit", "implicit"));

cases::Scene straight_channel(double spacing_um, double end_ms, const std::string& scheme,
                              const std::string& extra = "") {
  std::ostringstream t;
  t << "[geometry]\nshape = \"straight\"\nlength = \"" << std::max(4.0, 18 * spacing_um) << " um\"\n"
    << "[time]\nend = \"" << end_ms << " ms\"\n[sph]\nspacing = \"" << spacing_um << " um\"\n"
    << "time_integration = \"" << scheme << "\"\n"
    << extra;
  return cases::read_case_text(t.str(), "test");
}

// Largest and RMS deviation from a reference profile, relative to `scale`.
template <class Exact>
std::pair<double, double> profile_error(const Simulation& sim, Exact exact, double scale) {
  const auto& p = sim.particles();
  double emax = 0.0, se = 0.0;
  for (int i = 0; i < sim.moving_count(); ++i) {
    const double e = p.vx[i] - exact(p.y[i], sim.time());
    emax = std::max(emax, std::abs(e));
    se += e * e;
  }
  return {emax / scale, std::sqrt(se / sim.moving_count()) / scale};
}

TEST_P(Scheme, PoiseuilleStartUpFollowsTheSeriesSolutionAndReachesUmax) {
  const cases::Scene s = straight_channel(0.2, 0.1, GetParam());
  Simulation sim(s);
  auto exact = [&](double y, double t) { return poiseuille_startup(y, t, 1e7, 9.8e-6, 1e-3, 1000.0); };
  // The bar for the steady peak, 1 % of u_max, applied at every time.
  for (double t : {0.005e-3, 0.02e-3, 0.1e-3}) {
    sim.advance_to(t);
    const auto [emax, erms] = profile_error(sim, exact, kUmax);
    std::printf("%s: t = %g ms, %ld steps: error max %.3g, rms %.3g of u_max\n", GetParam(), t * 1e3, sim.steps(), emax,
                erms);
    EXPECT_LT(emax, 0.01) << "t = " << t;
    EXPECT_LT(erms, 0.005) << "t = " << t;
  }
  // At 0.1 ms the flow is steady to 4e-5 (ten viscous times): the peak is u_max.
  std::printf("%s: u_max %.7g m/s (%.3g %% off)\n", GetParam(), sim.diagnostics().u_max,
              100 * (sim.diagnostics().u_max / kUmax - 1));
  EXPECT_NEAR(sim.diagnostics().u_max / kUmax, 1.0, 0.01);
  EXPECT_FALSE(sim.check().has_value());
}

// sph.viscous_correction = "moment" (implicit only): the viscous term made
// exact on quadratic fields for each particle's own neighbours. Without it,
// at h = 1.5 dx the term is about 0.1 % too strong on the particles' sliding
// rows whatever dx, and the steady u_max is 0.12 % low at dx 0.1 um
// (docs/BENCHMARKS.md, the flow rows of the targets' table). Printed by this
// test (the largest particle velocity against u_max): -0.1304 % without,
// -0.0223 % with; RMS error 8.8e-4 and 2.1e-4 of u_max.
TEST(SphViscousCorrection, TheMomentCorrectionRemovesTheFixedRatioFloorOfPoiseuille) {
  auto exact = [](double y, double t) { return poiseuille_startup(y, t, 1e7, 9.8e-6, 1e-3, 1000.0); };
  double rms[2], umax[2];
  for (int k = 0; k < 2; ++k) {
    Simulation sim(straight_channel(0.1, 0.1, "implicit", k == 0 ? "" : "viscous_correction = \"moment\"\n"));
    sim.advance_to(0.1e-3);
    rms[k] = profile_error(sim, exact, kUmax).second;
    umax[k] = sim.diagnostics().u_max / kUmax - 1;
    std::printf("viscous_correction %s: u_max %+.4f %%, RMS %.3g of u_max\n", k == 0 ? "none" : "moment", 100 * umax[k],
                rms[k]);
  }
  EXPECT_LT(umax[0], -8e-4) << "the floor the correction is for";
  EXPECT_LT(std::abs(umax[1]), 5e-4) << "issue #12's bar for u_max";
  EXPECT_LT(rms[1], 0.5 * rms[0]);
  // The explicit scheme has no such term in a matrix: refused, naming the key.
  EXPECT_THROW((void)straight_channel(0.2, 0.1, "explicit", "viscous_correction = \"moment\"\n"), cases::CaseError);
}

TEST_P(Scheme, PoiseuilleConvergesUnderRefinement) {
  // RMS error of the start-up profile at 0.02 ms for dx = 0.8, 0.4, 0.2 um at
  // h = 1.5 dx. WCSPH with a consistent wall condition is at least first order
  // until the fixed-h/dx floor of the kernel sums (~0.05 %) is reached.
  std::vector<double> err;
  for (double dx : {0.8, 0.4, 0.2}) {
    Simulation sim(straight_channel(dx, 0.02, GetParam()));
    sim.advance_to(0.02e-3);
    err.push_back(
        profile_error(
            sim, [](double y, double t) { return poiseuille_startup(y, t, 1e7, 9.8e-6, 1e-3, 1000.0); }, kUmax)
            .second);
  }
  const double order = std::log(err[0] / err[2]) / std::log(4.0);
  std::printf("%s: rms errors %.3g %.3g %.3g, order %.2f\n", GetParam(), err[0], err[1], err[2], order);
  EXPECT_GE(order, 1.0) << "errors " << err[0] << " " << err[1] << " " << err[2];
  EXPECT_LT(err[1], err[0]);
  EXPECT_LT(err[2], err[1]);
}

TEST_P(Scheme, CouetteStartUpAndSteadyLinearProfile) {
  const double u_wall = 0.05;
  const cases::Scene s =
      straight_channel(0.2, 0.1, GetParam(), "[driving]\npressure_gradient = 0\ntop_wall_velocity = \"0.05 m/s\"\n");
  Simulation sim(s);
  auto exact = [&](double y, double t) { return couette_startup(y, t, u_wall, 9.8e-6, 1e-3, 1000.0); };
  for (double t : {0.01e-3, 0.1e-3}) {
    sim.advance_to(t);
    const auto [emax, erms] = profile_error(sim, exact, u_wall);
    std::printf("%s: t = %g ms, %ld steps: error max %.3g, rms %.3g of u_wall\n", GetParam(), t * 1e3, sim.steps(),
                emax, erms);
    EXPECT_LT(emax, 0.01) << "t = " << t;
    EXPECT_LT(erms, 0.005) << "t = " << t;
  }
}

// The explicit step is Störmer-Verlet with the density as a coordinate. Its
// earlier form (two half kicks of ρ, each with the rate of the pass that also
// gave the pressure) made the velocity-density pair a forward-Euler
// oscillator: acoustic modes grew by (ω Δt)²/2 a step, held down only by
// viscosity and δ-SPH at the default sound speed. At ten times it and without
// δ-SPH that form went unstable at step 1617 (2 us) of this channel
// (docs/STABILITY.md); the step now keeps the density within 1e-3 and the
// start-up on the series solution.
TEST(ExplicitSph, TenTimesTheSoundSpeedWithoutDensityDiffusionStaysStable) {
  const cases::Scene s = straight_channel(0.2, 0.01, "explicit", "sound_speed = \"60 m/s\"\ndensity_diffusion = 0\n");
  Simulation sim(s);
  auto exact = [&](double y, double t) { return poiseuille_startup(y, t, 1e7, 9.8e-6, 1e-3, 1000.0); };
  double derr = 0.0;
  for (int k = 1; k <= 10; ++k) {
    sim.advance_to(k * 1e-6);
    ASSERT_FALSE(sim.check().has_value()) << sim.check()->message();
    derr = std::max(derr, sim.diagnostics().max_density_error);
  }
  const auto [emax, erms] = profile_error(sim, exact, kUmax);
  std::printf(
      "c0 = 60 m/s, no density diffusion: %ld steps to 0.01 ms, largest density error %.3g, profile error "
      "max %.3g, rms %.3g of u_max\n",
      sim.steps(), derr, emax, erms);
  EXPECT_LT(derr, 1e-3);
  EXPECT_LT(emax, 0.01);
}

// The compressibility stop: a density error past 5 % that was past 2.5 % at
// the previous check stops the run before the density fails. Risen slowly
// (here 3 % to 6 % over 200 steps) it is a pressure the sound speed cannot
// carry, and the stop names the sound speed that would; risen geometrically
// (the same in 5 steps, 15 % per step) it is a numerical blow-up, and the stop
// says so and names the time-step factor the case raised. The same error
// reached in one jump from a clean state is left to the blow-up checks (20 %).
cases::Failure density_stop(const cases::Scene& s, long steps_between) {
  auto with_density = [&](Simulation& sim, double factor, long steps) {
    SimulationState st = sim.state();
    st.particles.rho[7] = factor * sim.numbers().rho0;
    st.particles.p[7] = sim.numbers().c0 * sim.numbers().c0 * (factor - 1.0) * sim.numbers().rho0 +
                        sim.numbers().background_pressure;  // the equation of state
    st.step.steps = steps;
    sim.restore(st);
    return sim.check();
  };
  Simulation rise(s);
  EXPECT_FALSE(with_density(rise, 1.03, 1000).has_value());
  const auto stop = with_density(rise, 1.06, 1000 + steps_between);
  if (!stop) {
    ADD_FAILURE() << "no stop after a rise from 3 % to 6 % in " << steps_between << " steps";
    return {};
  }
  std::printf("%s\n", stop->message().c_str());
  return *stop;
}

TEST(ExplicitSph, ASteadyRiseOfTheDensityErrorStopsWithTheSoundSpeedNeeded) {
  const cases::Scene s = straight_channel(0.4, 0.01, "explicit");
  Simulation jump(s);
  EXPECT_FALSE(jump.check().has_value());
  SimulationState st = jump.state();
  st.particles.rho[7] = 1.06 * jump.numbers().rho0;
  jump.restore(st);
  EXPECT_FALSE(jump.check().has_value()) << "a jump is not a steady rise";

  const cases::Failure slow = density_stop(s, 200);
  EXPECT_NE(slow.what.find("weakly compressible"), std::string::npos);
  // 6 % at c0 needs c0 sqrt(6) to hold it at 1 %.
  char want[64];
  std::snprintf(want, sizeof want, "sph.sound_speed = \"%.2g m/s\"", jump.numbers().c0 * std::sqrt(6.0));
  EXPECT_NE(slow.what.find(want), std::string::npos) << want;
}

TEST(ExplicitSph, AGeometricRiseOfTheDensityErrorStopsAsABlowUpNamingTheStepFactor) {
  cases::Scene s = straight_channel(0.4, 0.01, "explicit");
  s.sph.cfl_viscous = 0.25;
  const cases::Failure fast = density_stop(s, 5);
  EXPECT_NE(fast.what.find("numerical blow-up"), std::string::npos);
  EXPECT_EQ(fast.what.find("sound_speed"), std::string::npos) << "a larger c0 would not cure it";
  EXPECT_NE(fast.what.find("sph.cfl_viscous = 0.25 (default 0.125)"), std::string::npos);
  // At the defaults there is no factor to name: it says which to lower.
  const cases::Failure at_defaults = density_stop(straight_channel(0.4, 0.01, "explicit"), 5);
  EXPECT_NE(at_defaults.what.find("numerical blow-up"), std::string::npos);
  EXPECT_NE(at_defaults.what.find("halve sph.cfl_"), std::string::npos);
}

// ---- the stenosed channel -----------------------------------------------------

cases::Scene stenosis(double gradient, double end_ms, const std::string& scheme) {
  std::ostringstream t;
  t << "[time]\nend = \"" << end_ms << " ms\"\n[driving]\npressure_gradient = " << gradient << "\n"
    << "[sph]\ntime_integration = \"" << scheme << "\"\n";
  return cases::read_case_text(t.str(), "test");
}

TEST_P(Scheme, StenosisFluidAtRestStaysAtRest) {
  // The lattice cut by the body-fitted curved walls is not uniform near them;
  // any spurious current must stay far below the flow's velocity scale:
  // bound 1 % of u_max (1.2 mm/s) over 20 us.
  Simulation sim(stenosis(0.0, 0.02, GetParam()));
  double vmax_early = 0.0;
  auto vmax = [&] {
    const auto& p = sim.particles();
    double v = 0.0;
    for (int i = 0; i < sim.moving_count(); ++i) v = std::max(v, std::hypot(p.vx[i], p.vy[i]));
    return v;
  };
  for (int k = 1; k <= 20; ++k) {
    sim.advance_to(k * 1e-6);
    vmax_early = std::max(vmax_early, vmax());
  }
  std::printf("%s: largest speed %.3g m/s\n", GetParam(), vmax_early);
  EXPECT_LT(vmax_early, 0.01 * kUmax);
  EXPECT_FALSE(sim.check().has_value());
}

TEST_P(Scheme, StenosisVolumeFluxIsTheSameThroughEveryCrossSectionAndNoParticleCrossesAWall) {
  Simulation sim(stenosis(1e7, 0.04, GetParam()));
  const auto& g = sim.channel();
  const std::vector<double> sections{5e-6, 15e-6, 24.5e-6, 27e-6, 29.9e-6, 33e-6, 40e-6};
  std::vector<double> q(sections.size(), 0.0);
  // Average over the last 0.01 ms, sampled every 1 us, when the flow is developed.
  int samples = 0;
  double t = 0.02e-3;
  while (t <= 0.04e-3 + 1e-12) {
    sim.advance_to(t);
    ASSERT_FALSE(sim.check().has_value()) << sim.check()->message();
    double min_sd = 1.0;
    const auto& p = sim.particles();
    for (int i = 0; i < sim.moving_count(); ++i) min_sd = std::min(min_sd, g.signed_distance({p.x[i], p.y[i]}));
    EXPECT_GT(min_sd, 0.0) << "a fluid particle is inside a wall at t = " << t;
    if (t >= 0.03e-3) {
      for (std::size_t k = 0; k < sections.size(); ++k) q[k] += sim.volume_flux(sections[k]);
      ++samples;
    }
    t += 1e-6;
  }
  double mean = 0.0;
  for (double& v : q) mean += (v /= samples) / static_cast<double>(q.size());
  // The flux ∫ u dy (SPH-interpolated velocity, midpoint rule) is positive and
  // the same through the throat as through the inlet to 1 %: the scheme is
  // weakly compressible with density variations bounded by 1 % (the sound
  // speed is chosen for that), so volume is conserved to that order.
  EXPECT_GT(mean, 0.0);
  for (std::size_t k = 0; k < q.size(); ++k) {
    EXPECT_NEAR(q[k] / mean, 1.0, 0.01) << "x = " << sections[k];
    std::printf("%s: flux at x = %.1f um: %.5g m^2/s (%.3f of the mean)\n", GetParam(), sections[k] * 1e6, q[k],
                q[k] / mean);
  }
}

// sph.shifting_speed = "reference" (docs/BENCHMARKS.md 17 part 9): in the CI
// case's stenosed channel, plasma only, the flux that has developed by 0.1 ms
// (while the body-fitted near-wall layers of the start are in place; there
// SPH is within 0.3 % of IB's converged flux) is the flux at 0.25 ms, and the
// fluid particles' mean volume is m/rho0. With "local" shifting the same run
// rises by 1.5 % between these times (0.04192 -> 0.04257 m/s, through 0.04288
// at 0.195 ms; measured 2026-12-21) as the near-wall fluid opens gaps from the
// curved walls. Measured with "reference": -0.004 %.
TEST(StenosisShifting, ReferenceSpeedKeepsTheDevelopedFluxAndTheFluidVolume) {
  cases::Scene s = cases::read_case(
      std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml",
      {"sph.shifting_speed=reference", "time.end=0.25 ms", "output.shape_times=[]", "output.profile_time=0.25 ms"});
  s.membrane.reset();
  s.cells.clear();
  s.cell_layout.reset();
  Simulation sim(s);
  sim.advance_to(0.1e-3);
  const double early = sim.diagnostics().u_mean;
  sim.advance_to(0.25e-3);
  const double late = sim.diagnostics().u_mean;
  ASSERT_FALSE(sim.check().has_value()) << sim.check()->message();
  double inv = 0.0;
  const auto& p = sim.particles();
  for (int i = 0; i < sim.moving_count(); ++i) inv += 1.0 / p.rho[i];
  const double mean_volume_ratio = inv / sim.moving_count() * s.fluid.density;
  std::printf("u_mean 0.1 ms %.6g, 0.25 ms %.6g m/s (%+.3f %%); mean m/rho over m/rho0 %.12f\n", early, late,
              100.0 * (late / early - 1.0), mean_volume_ratio);
  EXPECT_NEAR(late / early, 1.0, 0.005);
  EXPECT_NEAR(mean_volume_ratio, 1.0, 1e-12);
}

}  // namespace
}  // namespace rbc::sph
