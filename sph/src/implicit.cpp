// The implicit SPH step (sph.time_integration = "implicit"): the step is
// bounded by the flow, not by sound, viscosity, the membrane's springs or the
// repulsions.
//
// One step from (xⁿ, vⁿ, pⁿ), Δt, BDF2 with a variable step (β, α1, α2 below;
// backward Euler on the first step), the positions moving by
// mⁿ⁺¹ = α2 mⁿ + β Δt vⁿ⁺¹ (mⁿ the last step's displacement by the flow):
//  1. velocity predictor, implicit in the viscous term and in the stiff
//     forces linearised about xⁿ (F(xⁿ⁺¹) ≈ F(xⁿ) + J mⁿ⁺¹):
//       (1/(βΔt) − L_η − βΔt J/m) v* = v_h/(βΔt) + a_e + (F(xⁿ) + J α2 mⁿ)/m,
//     L_η the SPH viscous operator of the explicit scheme (Adami 2012 eq. 8,
//     the same pair weights) with the walls' no-slip ghost velocities
//     v_w = 2 u_w − Σ_f a_wf v_f written into the matrix; J the membrane's
//     exact Jacobian (shared_membrane) and the normal stiffness of the wall
//     and membrane–fluid repulsions; a_e the explicit accelerations
//     (pressure gradient of pⁿ with the walls' extrapolated pressure, body
//     force, the repulsions at xⁿ);
//  2. pressure: the linearised continuity equation with the explicit scheme's
//     equation of state, δp = −ρ c0² Δt ∇·vⁿ⁺¹, and vⁿ⁺¹ = v* − βΔt ∇δp/ρ give
//       δp/(ρ c0² Δt βΔt) − (1/ρ) ∇²δp = −(∇·v*)/(βΔt),
//     with the SPH Laplacian of the same pair weights and ∂δp/∂n = 0 at the
//     walls (a wall neighbour takes the particle's own δp), plus the explicit
//     scheme's δ-SPH density diffusion within each fluid body, implicit in δp
//     (its bound, ~h/(δ c0), lies below the advective step): a symmetric
//     positive definite system. pⁿ⁺¹ = pⁿ + δp and ρ = ρ0 + (p − p_b)/c0², so
//     the density error is that of the explicit scheme at the same c0, and as
//     Δt → 0 the step tends to the explicit one (without the δ-SPH term the
//     two limits differed: the cell in a straight channel ran 0.9 % slower,
//     docs/BENCHMARKS.md 14);
//  3. vⁿ⁺¹ = v* − βΔt ∇δp/ρ (the explicit scheme's pressure-gradient form),
//     xⁿ⁺¹ = xⁿ + mⁿ⁺¹ + the particle shift.
// The projection is approximate (the SPH divergence, gradient and Laplacian
// are not exact adjoints); particle shifting keeps the particles spread.

#include <rbc/cases/periodic.hpp>
#include <rbc/sph/simulation.hpp>

#include <Eigen/LU>

#include "repulsion.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <tuple>
#include <utility>

namespace rbc::sph {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Compresses rows of unsorted (col, val) entries (row r in buf[off[r] .. off[r] + len[r]))
// into `a`, summing duplicate columns; `n` is also the number of columns.
template <class Entry>
void compress_rows(int n, std::vector<Entry>& buf, const std::vector<int>& off, std::vector<int>& len,
                   SparseMatrix& a) {
#pragma omp parallel
  {
    std::vector<int> slot(static_cast<std::size_t>(n), -1);  // a column's place in the row being compressed
#pragma omp for schedule(static)
    for (int r = 0; r < n; ++r) {
      Entry* b = buf.data() + off[r];
      const int l = len[r];
      int m = 0, in_order = 1;
      while (in_order < l && b[in_order - 1].col < b[in_order].col) ++in_order;  // b[0, in_order): no column twice
      if (in_order >= l - 1) {
        // In order but perhaps the last entry (a pressure row: the neighbour
        // lists in index order, then the diagonal): put that one in its place.
        // (Two entries of one column sum the same in either order.)
        m = l;
        if (in_order == l - 1) {
          const Entry e = b[l - 1];
          int q = l - 1;
          while (q > 0 && b[q - 1].col > e.col) --q;
          if (q > 0 && b[q - 1].col == e.col) {
            b[q - 1].val += e.val;
            m = l - 1;
          } else {
            std::move_backward(b + q, b + l - 1, b + l);
            b[q] = e;
          }
        }
      } else if (l > 96) {
        // The long rows take std::sort: with sph.membrane_coupling = "particles"
        // the membrane nodes' (all nodes' columns); in study A by the default,
        // about 280 fluid rows a step next to the walls (97-118 entries: each
        // wall neighbour's no-slip velocity brings its extrapolation's fluid
        // particles again).
        std::sort(b, b + len[r], [](const Entry& x, const Entry& y) { return x.col < y.col; });
        for (int k = 0; k < len[r]; ++k) {
          if (m > 0 && b[m - 1].col == b[k].col)
            b[m - 1].val += b[k].val;
          else
            b[m++] = b[k];
        }
      } else {
        // A column's entries summed in the order they came (a stable sort's
        // order), then the distinct columns sorted. A fluid row arrives nearly
        // sorted (the neighbour lists visit cells in index order and the
        // particles are sorted by cell): insertion sort.
        for (int k = 0; k < len[r]; ++k) {
          int& s = slot[static_cast<std::size_t>(b[k].col)];
          if (s < 0) {
            s = m;
            b[m++] = b[k];
          } else {
            b[s].val += b[k].val;
          }
        }
        for (int k = 0; k < m; ++k) slot[static_cast<std::size_t>(b[k].col)] = -1;
        for (int k = 1; k < m; ++k) {
          const Entry e = b[k];
          int q = k;
          for (; q > 0 && b[q - 1].col > e.col; --q) b[q] = b[q - 1];
          b[q] = e;
        }
      }
      len[r] = m;
    }
  }
  long nnz = 0;
  for (int r = 0; r < n; ++r) nnz += len[r];
  a.resize(n, n);
  a.resizeNonZeros(static_cast<Eigen::Index>(nnz));
  int* outer = a.outerIndexPtr();
  outer[0] = 0;
  for (int r = 0; r < n; ++r) outer[r + 1] = outer[r] + len[r];
  int* inner = a.innerIndexPtr();
  double* val = a.valuePtr();
#pragma omp parallel for schedule(static)
  for (int r = 0; r < n; ++r) {
    const Entry* b = buf.data() + off[r];
    const int o = outer[r], l = len[r];
    for (int k = 0; k < l; ++k) {
      inner[o + k] = b[k].col;
      val[o + k] = b[k].val;
    }
  }
}

// The pair pass's pairs within the support: moving particle i's are entries [start[i], end[i]) of j and f.
struct PairsOf {
  const std::vector<int>& start;
  const std::vector<int>& end;
  const std::vector<int>& j;
  const std::vector<double>& f;  ///< (1/r) dW/dr
  const ParticleArrays& p;
  double length;
};

// Calls visit(j, r_x, r_y, (1/r) dW/dr) for every neighbour j of moving particle i inside the kernel's support,
// in the neighbour list's order, taking j and (1/r) dW/dr from the pair pass at these positions.
template <class Visit>
void for_each_neighbour(const PairsOf& pairs, int i, Visit&& visit) {
  const auto a = static_cast<std::size_t>(i);
  const double xi = pairs.p.x[a], yi = pairs.p.y[a];
  const auto end = static_cast<std::size_t>(pairs.end[a]);
  for (auto k = static_cast<std::size_t>(pairs.start[a]); k < end; ++k) {
    const int j = pairs.j[k];
    visit(j, min_image(xi - pairs.p.x[j], pairs.length), yi - pairs.p.y[j], pairs.f[k]);
  }
}

}  // namespace

void Simulation::wall_weights() {
  const int n_wall = wall_count();
  const double length = channel_.length();
  const double s2 = kernel_.support() * kernel_.support();
  WallWeights& ww = wall_w_;
  ww.count.assign(static_cast<std::size_t>(n_wall), 0);
  ww.sum.assign(static_cast<std::size_t>(n_wall), 0.0);
  ww.index.resize(lists_.wall_index.size());
  ww.w.resize(lists_.wall_index.size());
#pragma omp parallel for schedule(static)
  for (int a = 0; a < n_wall; ++a) {
    const int w = n_moving_ + a;
    const int b = lists_.wall_start[a];
    double sw = 0.0;
    int c = 0;
    for (int k = b; k < lists_.wall_start[a + 1]; ++k) {
      const int j = lists_.wall_index[k];
      if (immersed_ && p_.kind[j] == Kind::membrane) continue;
      const double rx = min_image(p_.x[w] - p_.x[j], length), ry = p_.y[w] - p_.y[j];
      const double r2 = rx * rx + ry * ry;
      if (r2 >= s2) continue;
      const double wk = kernel_.w(std::sqrt(r2));
      sw += wk;
      ww.index[static_cast<std::size_t>(b + c)] = j;
      ww.w[static_cast<std::size_t>(b + c++)] = wk;
    }
    ww.count[static_cast<std::size_t>(a)] = c;
    ww.sum[static_cast<std::size_t>(a)] = sw;
  }
}

// v_w = 2 u_w − Σ_f v_f W_wf / Σ_f W_wf, as extrapolate_walls() does for the state.
void Simulation::ghost_velocities(const Eigen::VectorXd& v, std::vector<double>& gx, std::vector<double>& gy) const {
  const int n_wall = wall_count();
  gx.resize(static_cast<std::size_t>(n_wall));
  gy.resize(static_cast<std::size_t>(n_wall));
  const WallWeights& ww = wall_w_;
#pragma omp parallel for schedule(static)
  for (int a = 0; a < n_wall; ++a) {
    const auto b = static_cast<std::size_t>(lists_.wall_start[a]);
    double svx = 0.0, svy = 0.0;
    for (std::size_t k = b; k < b + static_cast<std::size_t>(ww.count[a]); ++k) {
      svx += v[2 * ww.index[k]] * ww.w[k];
      svy += v[2 * ww.index[k] + 1] * ww.w[k];
    }
    const double sw = ww.sum[a];
    gx[a] = sw > 0.0 ? 2.0 * wall_u_[a] - svx / sw : wall_u_[a];
    gy[a] = sw > 0.0 ? -svy / sw : 0.0;
  }
}

void Simulation::assemble_velocity(double dt, double alpha2, Eigen::VectorXd& rhs) {
  const int n = n_moving_;
  const double m = num_.mass, inv_m = 1.0 / m;
  const double length = channel_.length();
  const PairsOf neighbours{lists_.start, pair_end_, pair_j_, pair_f_, p_, length};
  const WallWeights& ww = wall_w_;
  VelocitySystem& sys = sys_vel_;
  sys.pair_blocks.clear();
  sys.dense_blocks.clear();
  sys.rank_one.clear();
  sys.ties.clear();
  sys.tie_particles.clear();
  sys.tie_weights.clear();
  sys.banded_blocks.clear();
  sys.constraints.clear();
  sys.constraint_particles.clear();
  sys.constraint_weights.clear();
  // Scalar row i (S, the same for both components) has its moving
  // neighbours, the extrapolation columns of its wall neighbours and the diagonal.
  rows_vel_.size_rows(n);
  std::vector<int>& off = rows_vel_.off;
  std::vector<int>& len = rows_vel_.len;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    int c = 1;
    for (int k = lists_.start[i]; k < lists_.start[i + 1]; ++k) {
      const int j = lists_.index[k];
      c += j < n ? 1 : ww.count[static_cast<std::size_t>(j - n)];
    }
    off[i + 1] = c;
  }
  std::partial_sum(off.begin(), off.end(), off.begin());
  rows_vel_.fit_entries();
  auto& buf = rows_vel_.entries;
  using Entry = RowBuffer::Entry;
  rhs.resize(2 * n);
  const double* rho = p_.rho.data();
  const double* vol = volume_.data();
  // The wall repulsion's stiffness, linearised like the membrane force: a
  // wall neighbour closer than dx adds βΔt k n nᵀ to the particle's own 2 × 2 block.
  const bool wall_rep = par_.sph.wall_repulsion;
  const double r0_sq = num_.spacing * num_.spacing, d_rep = num_.c0 * num_.c0;
  std::vector<VelocitySystem::PairBlock>& pairs = sys.pair_blocks;
  pairs_scratch_.assign(static_cast<std::size_t>(n), {-1, 0.0, 0.0, 0.0});
  const PairViscosity pair_eta = pair_viscosity();
  // sph.viscous_correction = "moment". The viscous term Σ_j k_ij (v_i − v_j),
  // k_ij ∝ −(V_i² + V_j²) F_ij, F = (1/r) dW/dr, is exact on a quadratic
  // field only when Σ_j V_j F_ij r_ij ⊗ r_ij = −I, which at a fixed h/dx
  // depends on how the neighbours stand (sliding rows: 0.9957 … 1.0036 in
  // y–y at h = 1.5 dx, docs/BENCHMARKS.md). Each particle gets the symmetric
  // A_i that makes Σ_j V_j F_ij r_ij ⊗ r_ij (e·A_i e) = −I (three equations in
  // A's three entries), and each pair the weight w_ij = (e·A_i e + e·A_j e)/2,
  // symmetric, so the term still conserves momentum (a wall neighbour takes
  // e·A_i e). A particle whose system is singular or far from the lattice's
  // (A's diagonal outside [0.5, 2]) keeps A = I.
  const bool moment = par_.sph.viscous_correction == cases::SphViscousCorrection::moment;
  if (moment) {
    viscous_moment_.assign(static_cast<std::size_t>(n), {1.0, 0.0, 1.0});
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      double t[5] = {0.0, 0.0, 0.0, 0.0, 0.0};  // Σ V F r² e_x^(4−k) e_y^k
      for_each_neighbour(neighbours, i, [&](int j, double rx, double ry, double f) {
        const double g = vol[j] * f / (rx * rx + ry * ry);  // V F r² / r⁴
        t[0] += g * rx * rx * rx * rx;
        t[1] += g * rx * rx * rx * ry;
        t[2] += g * rx * rx * ry * ry;
        t[3] += g * rx * ry * ry * ry;
        t[4] += g * ry * ry * ry * ry;
      });
      Eigen::Matrix3d mom;  // rows xx, xy, yy of Σ V F r² e e (e·A e); unknowns A_xx, A_xy, A_yy
      mom << t[0], 2.0 * t[1], t[2], t[1], 2.0 * t[2], t[3], t[2], 2.0 * t[3], t[4];
      const Eigen::Vector3d a = mom.fullPivLu().solve(Eigen::Vector3d(-1.0, 0.0, -1.0));
      if (a.allFinite() && a[0] > 0.5 && a[0] < 2.0 && a[2] > 0.5 && a[2] < 2.0)
        viscous_moment_[static_cast<std::size_t>(i)] = {a[0], a[1], a[2]};
    }
  }
  auto moment_weight = [&](int i, int j, double rx, double ry) {
    auto along = [rx, ry](const std::array<double, 3>& a) {
      return (a[0] * rx * rx + 2.0 * a[1] * rx * ry + a[2] * ry * ry) / (rx * rx + ry * ry);
    };
    const double wi = along(viscous_moment_[static_cast<std::size_t>(i)]);
    return j < n ? 0.5 * (wi + along(viscous_moment_[static_cast<std::size_t>(j)])) : wi;
  };
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double vi = vol[i];
    const Kind ki = p_.kind[i];
    const double etai = viscosity_of(ki);
    double diag = 1.0 / dt, bx = 0.0;
    double sxx = 0.0, sxy = 0.0, syy = 0.0;  // the wall repulsion's Σ k n nᵀ
    Entry* e = buf.data() + off[i];
    int c = 0;
    for_each_neighbour(neighbours, i, [&](int j, double rx, double ry, double f) {
      const double vj = vol[j];
      const double eta = j < n ? pair_eta(ki, p_.kind[j]) : etai;
      double kij = -(vi * vi + vj * vj) * f * eta * inv_m;  // ≥ 0
      if (moment) kij *= moment_weight(i, j, rx, ry);
      diag += kij;
      if (j < n) {
        e[c++] = {j, -kij};
      } else {
        // −k v_w with v_w = 2 u_w − Σ a_wf v_f, a_wf = W_wf/Σ W: + k a_wf on v_f, 2 k u_w to the right-hand side.
        const auto a = static_cast<std::size_t>(j - n);
        const double r2 = rx * rx + ry * ry;
        if (wall_rep && r2 < r0_sq) {
          const double k = repulsion::stiffness(d_rep, r0_sq, r2) / r2;  // k n nᵀ = (k / r²) r rᵀ
          sxx += k * rx * rx;
          sxy += k * rx * ry;
          syy += k * ry * ry;
        }
        const int cnt = ww.count[a];
        const auto b = static_cast<std::size_t>(lists_.wall_start[a]);
        if (cnt == 0) {
          bx += kij * wall_u_[a];
        } else {
          bx += 2.0 * kij * wall_u_[a];
          for (std::size_t q = b; q < b + static_cast<std::size_t>(cnt); ++q)
            e[c++] = {ww.index[q], kij * ww.w[q] / ww.sum[a]};
        }
      }
    });
    // An immersed marker is massless: its row holds only the membrane's force,
    // which the constraint below spreads to the fluid.
    const double mass = immersed_ && p_.kind[i] == Kind::membrane ? 0.0 : 1.0;
    e[c++] = {i, mass * diag};
    len[static_cast<std::size_t>(i)] = c;
    rhs[2 * i] = mass * (p_.vx[i] / dt + p_.ax[i] + bx);
    rhs[2 * i + 1] = mass * (p_.vy[i] / dt + p_.ay[i]);
    if (wall_rep && (sxx != 0.0 || sxy != 0.0 || syy != 0.0))
      pairs_scratch_[static_cast<std::size_t>(i)] = {i, dt * sxx, dt * sxy, dt * syy};
  }
  compress_rows(n, buf, off, len, sys.scalar);
  for (const VelocitySystem::PairBlock& d : pairs_scratch_)
    if (d.particle >= 0) pairs.push_back(d);
  // Each cell's membrane: −βΔt J/m over its nodes, dense (J's band and the
  // area's rank-one part; the contact between cells stays explicit, its
  // stiffness 2 strength/range being ~1e-3 of the springs'), and F(xⁿ)/m on
  // the right-hand side.
  // (Immersed markers keep J as its band and rank-one part, as the reduced
  // system's preconditioner uses them.)
  // An immersed marker closer than dx to a wall particle feels the wall
  // repulsion a membrane particle feels (MODEL.md 3: no membrane in the
  // wall): m a on its row, spread to the fluid by the constraint below as the
  // membrane's force is, and its stiffness βΔt k n nᵀ on the node's own block
  // of K, which the markers' preconditioner inverts with the membrane's.
  // (The pair pass lists no pair of a marker: its walls come from the
  // neighbour list. No marker within dx of a wall, nothing changes.)
  const bool marker_walls = immersed_ && wall_rep;
  struct MarkerWall {
    Eigen::Index node;
    double xx, xy, yy;  // βΔt Σ k n nᵀ
  };
  std::vector<MarkerWall> marker_wall;  // one cell's nodes within dx of a wall
  for (const CellCoupling& cell : cells_) {
    std::vector<int> particles;
    marker_wall.clear();
    for (int k = 0; k < cell.node_count(); ++k) {
      const int pk = cell.particle_index(k);
      particles.push_back(pk);
      rhs[2 * pk] += cell.forces()(0, k) * inv_m;
      rhs[2 * pk + 1] += cell.forces()(1, k) * inv_m;
      if (!marker_walls) continue;
      double ax = 0.0, ay = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0;
      bool near = false;
      for (int q = lists_.start[pk]; q < lists_.start[pk + 1]; ++q) {
        const int w = lists_.index[q];
        if (w < n) continue;
        const double rx = min_image(p_.x[pk] - p_.x[w], length), ry = p_.y[pk] - p_.y[w];
        const double r2 = rx * rx + ry * ry;
        if (r2 >= r0_sq) continue;
        near = true;
        const double g = repulsion::acceleration(d_rep, r0_sq, r2);
        ax += g * rx;
        ay += g * ry;
        const double kw = repulsion::stiffness(d_rep, r0_sq, r2) / r2;
        sxx += kw * rx * rx;
        sxy += kw * rx * ry;
        syy += kw * ry * ry;
      }
      if (!near) continue;
      rhs[2 * pk] += ax;
      rhs[2 * pk + 1] += ay;
      marker_wall.push_back({k, dt * sxx, dt * sxy, dt * syy});
    }
    // K = −βΔt J/m with J = band − κ g gᵀ (shared_membrane's form): a
    // product reads the band, and the preconditioner factorises the band
    // sparsely and adds the rank-one part by Woodbury.
    membrane::ForceJacobian j = cell.jacobian();
    Eigen::SparseMatrix<double> band = (-dt * inv_m) * j.band;
    for (const MarkerWall& w : marker_wall) {
      const Eigen::Index u = 2 * w.node;
      band.coeffRef(u, u) += w.xx;
      band.coeffRef(u, u + 1) += w.xy;
      band.coeffRef(u + 1, u) += w.xy;
      band.coeffRef(u + 1, u + 1) += w.yy;
    }
    if (!marker_wall.empty()) band.makeCompressed();  // coeffRef may have inserted
    sys.banded_blocks.push_back({std::move(particles), std::move(band), dt * inv_m * j.kappa, std::move(j.g)});
  }
  // A membrane contact ties the fluid particle and the segment's nodes:
  // −βΔt ∂a/∂x = βΔt k (w wᵀ ⊗ n nᵀ), w = (1, −(1 − t), −t) (the foot
  // point's weights, fixed over the step; equal masses).
  for (const MembraneContact& q : contacts_)
    sys.rank_one.push_back({{q.fluid, q.a, q.b}, {1.0, -(1.0 - q.t), -q.t}, q.nx, q.ny, dt * q.k});
  // The stiff forces are linearised about xⁿ over the displacement α2 mⁿ + βΔt v
  // (BDF2): their terms βΔt K also take −K α2 mⁿ to the right-hand side.
  if (alpha2 != 0.0) {
    Eigen::VectorXd mn(2 * n);
    for (int i = 0; i < n; ++i) {
      mn[2 * i] = p_.mx[i];
      mn[2 * i + 1] = p_.my[i];
    }
    sys.subtract_extra(alpha2 / dt, mn, rhs);
  }
  // Immersed markers (sph.membrane_coupling = "immersed"): marker k moves
  // with the Shepard mean of the velocity around it, v_k = Σ_j φ_kj v_j
  // (φ ∝ W_kj V_j, Σ φ = 1), a constraint the solve eliminates (P below), so
  // its membrane force, with its exact Jacobian, is spread to the fluid with
  // the same φ: interpolation and spreading are adjoint, and the velocity
  // system keeps the fluid's unknowns only. The mean takes the walls as the
  // fluid's operators take them: a wall particle at rest within the support
  // carries its no-slip ghost velocity v_w = −Σ_f a_wf v_f (wall_weights()),
  // so a marker next to a wall follows the fluid's velocity there, which
  // vanishes at the wall, instead of the mean of the faster fluid on one
  // side. Without the walls a stiff cell jammed in a throat was carried into
  // the wall sooner (docs/STABILITY.md, "Markers next to a wall"). Those ghost
  // weights are negative, so momentum goes to the walls as it does through
  // the viscous terms; away from the walls the mean is the fluid's alone,
  // bit for bit as before. (A moving wall's ghost velocity has a part
  // 2 u_w that no fluid particle carries, which the constraint cannot hold:
  // moving walls stay out of the mean.)
  if (immersed_) {
    const double s2 = kernel_.support() * kernel_.support();
    std::vector<std::pair<int, double>> walls;  // one marker's wall neighbours at rest, with W_kw V_w
    for (const CellCoupling& cell : cells_) {
      for (int k = 0; k < cell.node_count(); ++k) {
        const int pk = cell.particle_index(k);
        VelocitySystem::Constraint c{pk, static_cast<int>(sys.constraint_particles.size()), 0};
        double sw = 0.0;
        walls.clear();
        for (int q = lists_.start[pk]; q < lists_.start[pk + 1]; ++q) {
          const int j = lists_.index[q];
          if (j < n && p_.kind[j] == Kind::membrane) continue;
          if (j >= n && wall_u_[static_cast<std::size_t>(j - n)] != 0.0) continue;
          const double rx = min_image(p_.x[pk] - p_.x[j], length), ry = p_.y[pk] - p_.y[j];
          const double r2 = rx * rx + ry * ry;
          if (r2 >= s2) continue;
          const double w = kernel_.w(std::sqrt(r2)) * m / rho[j];
          sw += w;
          if (j >= n) {
            walls.emplace_back(j - n, w);
            continue;
          }
          sys.constraint_particles.push_back(j);
          sys.constraint_weights.push_back(w);
          ++c.count;
        }
        // Each wall neighbour's −W_kw V_w a_wf on the fluid particles its
        // ghost velocity is extrapolated from, added to a particle already
        // followed or appended.
        for (const auto& [a, w] : walls) {
          const auto ua = static_cast<std::size_t>(a);
          const auto b = static_cast<std::size_t>(lists_.wall_start[ua]);
          for (std::size_t t = b; t < b + static_cast<std::size_t>(ww.count[ua]); ++t) {
            const int f = ww.index[t];
            const double wf = -w * ww.w[t] / ww.sum[ua];
            const auto first = sys.constraint_particles.begin() + c.first;
            const auto at = std::find(first, first + c.count, f);
            if (at != first + c.count) {
              sys.constraint_weights[static_cast<std::size_t>(at - sys.constraint_particles.begin())] += wf;
            } else {
              sys.constraint_particles.push_back(f);
              sys.constraint_weights.push_back(wf);
              ++c.count;
            }
          }
        }
        if (c.count == 0) {  // the membrane has left the fluid: a failed run, not a solve
          solve_failure_ = cases::Failure{"an immersed membrane marker has no fluid within the kernel's support",
                                          st_.time,
                                          st_.steps,
                                          p_.id[pk],
                                          {p_.x[pk], p_.y[pk]}};
          return;
        }
        for (int q = c.first; q < c.first + c.count; ++q) sys.constraint_weights[static_cast<std::size_t>(q)] /= sw;
        sys.constraints.push_back(c);
      }
    }
  }
  // The membrane tie (sph.membrane_tie = λ): node k and the Shepard mean of the
  // fluid velocity around it, ū_k = Σ_j φ_kj v_j (φ ∝ W_kj V_j, Σ φ = 1), held
  // together by a friction λ γ_k (v_k − ū_k), γ_k the node's own viscous rate
  // (its row of S less 1/(βΔt)); the reaction goes to the fluid with the
  // weights φ, so momentum is conserved: the term λ γ_k (w ⊗ I₂)(w ⊗ I₂)ᵀ,
  // w = e_k − Σ φ_kj e_j. As λ grows the nodes move with the fluid and their
  // forces are spread with the kernel, as in IB. A friction, not a stiffness:
  // added after the stiff terms' history above, which it takes no part in.
  const double tie = par_.sph.membrane_tie;
  if (tie > 0.0) {
    for (const CellCoupling& cell : cells_) {
      for (int k = 0; k < cell.node_count(); ++k) {
        const int pk = cell.particle_index(k);
        const double gamma = sys.scalar.coeff(pk, pk) - 1.0 / dt;  // the node's own viscous rate
        VelocitySystem::Tie t{static_cast<int>(sys.tie_particles.size()), 1, tie * gamma};
        sys.tie_particles.push_back(pk);
        sys.tie_weights.push_back(1.0);
        double sw = 0.0;
        for_each_neighbour(neighbours, pk, [&](int j, double rx, double ry, double) {
          if (j >= n || p_.kind[j] == Kind::membrane) return;
          const double w = kernel_.w(std::sqrt(rx * rx + ry * ry)) * m / rho[j];
          sys.tie_particles.push_back(j);
          sys.tie_weights.push_back(w);
          sw += w;
          ++t.count;
        });
        if (t.count == 1) {  // no fluid around the node: no tie
          sys.tie_particles.resize(static_cast<std::size_t>(t.first));
          sys.tie_weights.resize(static_cast<std::size_t>(t.first));
          continue;
        }
        for (int q = t.first + 1; q < t.first + t.count; ++q) sys.tie_weights[static_cast<std::size_t>(q)] *= -1.0 / sw;
        sys.ties.push_back(t);
      }
    }
  }
}

void Simulation::assemble_pressure(double dt, double dte, const Eigen::VectorXd& v, Eigen::VectorXd& rhs) {
  const int n = n_moving_;
  const double m = num_.mass, inv_m = 1.0 / m;
  const double length = channel_.length();
  const PairsOf neighbours{lists_.start, pair_end_, pair_j_, pair_f_, p_, length};
  const double inv_c2dt2 = 1.0 / (num_.c0 * num_.c0 * dt * dte);
  std::vector<double> gx, gy;
  ghost_velocities(v, gx, gy);
  rows_pre_.size_rows(n);
  std::vector<int>& off = rows_pre_.off;
  std::vector<int>& len = rows_pre_.len;
  for (int i = 0; i < n; ++i) off[i + 1] = off[i] + (lists_.start[i + 1] - lists_.start[i]) + 1;
  rows_pre_.fit_entries();
  auto& buf = rows_pre_.entries;
  using Entry = RowBuffer::Entry;
  rhs.resize(n);
  const double* rho = p_.rho.data();
  const double* vol = volume_.data();
  const double* p = p_.p.data();
  const Kind* kind = p_.kind.data();
  const int* owner = owner_.data();
  // δ-SPH as in the explicit scheme, implicit in δp: D(ρ) = 2 δ h c0 Σ_j (ρ_i − ρ_j) V_j F_ij
  // within one fluid body; with ρ − ρ0 = (p − p_b)/c0² the row gains
  // −D(δp)/(ρ_i c0² βΔt) on the left and D(pⁿ)/(ρ_i c0² βΔt) on the right
  // (symmetric: V_j/ρ_i = m/(ρ_i ρ_j)).
  const double dd = 2.0 * par_.sph.density_diffusion * kernel_.h() * num_.c0 / (num_.c0 * num_.c0 * dte);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double vi = vol[i];
    const Kind ki = kind[i];
    const int owner_i = owner[i];
    double diag = inv_c2dt2 / rho[i], div = 0.0, diff = 0.0;
    Entry* e = buf.data() + off[i];
    int c = 0;
    for_each_neighbour(neighbours, i, [&](int j, double rx, double ry, double f) {
      const double vj = vol[j];
      const double vxj = j < n ? v[2 * j] : gx[static_cast<std::size_t>(j - n)];
      const double vyj = j < n ? v[2 * j + 1] : gy[static_cast<std::size_t>(j - n)];
      div += vj * f * ((v[2 * i] - vxj) * rx + (v[2 * i + 1] - vyj) * ry);  // −∇·v
      if (j >= n) return;  // ∂δp/∂n = 0: a wall neighbour carries δp_i, no term
      double kij = -(vi * vi + vj * vj) * f * inv_m;
      if (dd > 0.0 && one_body(ki, owner_i, kind, owner, n, j)) {
        const double dij = -dd * vj * f / rho[i];
        kij += dij;
        diff -= dij * (p[i] - p[j]);
      }
      diag += kij;
      e[c++] = {j, -kij};
    });
    e[c++] = {i, diag};
    len[static_cast<std::size_t>(i)] = c;
    rhs[i] = div / dte + diff;
  }
  compress_rows(n, buf, off, len, a_pre_);
}

void Simulation::step_implicit() {
  const auto t_step = Clock::now();
  const double dt = st_.dt.dt;
  const int n = n_moving_;
  const double m = num_.mass;
  const double length = channel_.length();
  const PairsOf neighbours{lists_.start, pair_end_, pair_j_, pair_f_, p_, length};
  auto fail = [&](const char* what, const SolveReport& r) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "the %s solve did not converge (%d iterations, relative residual %.3g, dt %.3g s)",
                  what, r.iterations, r.residual, dt);
    solve_failure_ = cases::Failure{buf, st_.time, st_.steps, std::nullopt, {0.0, 0.0}};
  };

  // 1. Velocity predictor.
  auto t0 = Clock::now();
  // The walls' kernel weights (wall_w_) and the volumes m/ρ (volume_) at
  // these positions and densities are the last step's: its extrapolation and
  // interaction pass found them after the drift (the constructor and
  // restore() as well).
  // BDF2 with a variable step (ω = Δt/Δt_prev): (vⁿ⁺¹ − v_h)/(β Δt) = f(vⁿ⁺¹),
  // β = (1+ω)/(1+2ω), v_h = α1 vⁿ − α2 vⁿ⁻¹, α1 = (1+ω)²/(1+2ω), α2 = ω²/(1+2ω);
  // backward Euler (β = α1 = 1, α2 = 0) on the first step.
  const double omega = st_.dt_prev > 0.0 ? dt / st_.dt_prev : 0.0;
  const double beta = (1.0 + omega) / (1.0 + 2.0 * omega);
  const double alpha2 = omega * omega / (1.0 + 2.0 * omega);
  const double alpha1 = 1.0 + alpha2;
  const double dte = beta * dt;
  Eigen::VectorXd rhs, v(2 * n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {  // the history, then vⁿ becomes vⁿ⁻¹
    const double hx = alpha1 * p_.vx[i] - alpha2 * p_.vx0[i], hy = alpha1 * p_.vy[i] - alpha2 * p_.vy0[i];
    // First guess: vⁿ extrapolated linearly in time (after the first step).
    v[2 * i] = omega > 0.0 ? p_.vx[i] + omega * (p_.vx[i] - p_.vx0[i]) : p_.vx[i] + dt * p_.ax[i];
    v[2 * i + 1] = omega > 0.0 ? p_.vy[i] + omega * (p_.vy[i] - p_.vy0[i]) : p_.vy[i] + dt * p_.ay[i];
    p_.vx0[i] = p_.vx[i];
    p_.vy0[i] = p_.vy[i];
    p_.vx[i] = hx;
    p_.vy[i] = hy;
  }
  assemble_velocity(dte, alpha2, rhs);  // reads the history from vx, vy
  if (solve_failure_) return;
  stats_.assemble_s += seconds_since(t0);
  t0 = Clock::now();
  // Each cell's membrane nodes and the fluid particles in contact with it are
  // tied far more stiffly than anything else: each cell's block is solved
  // exactly. A particle touching two cells joins the first one's block.
  CoupledBlocks blocks(immersed_ ? 0 : cells_.size());  // immersed: the solver's marker-space inverse instead
  if (!cells_.empty() && !immersed_) {
    std::vector<std::vector<int>> in_block(cells_.size());
    for (std::size_t c = 0; c < cells_.size(); ++c) {
      for (int k = 0; k < cells_[c].node_count(); ++k) in_block[c].push_back(cells_[c].particle_index(k));
    }
    for (const MembraneContact& q : contacts_) in_block[static_cast<std::size_t>(owner(q.a))].push_back(q.fluid);
    std::vector<char> taken(static_cast<std::size_t>(n), 0);
    for (std::size_t c = 0; c < cells_.size(); ++c) {
      std::vector<int>& ib = in_block[c];
      std::sort(ib.begin(), ib.end());
      ib.erase(std::unique(ib.begin(), ib.end()), ib.end());
      for (const int i : ib) {
        if (taken[static_cast<std::size_t>(i)] != 0) continue;
        taken[static_cast<std::size_t>(i)] = 1;
        blocks[c].push_back(2 * i);
        blocks[c].push_back(2 * i + 1);
      }
    }
  }
  const SolveReport rv = velocity_solver_->solve(sys_vel_, rhs, v, blocks);
  stats_.velocity_s += seconds_since(t0);
  stats_.velocity_iterations += rv.iterations;
  stats_.velocity_max_iterations = std::max(stats_.velocity_max_iterations, rv.iterations);
  if (!rv.converged || !v.allFinite()) return fail("velocity", rv);

  // 2. Pressure.
  t0 = Clock::now();
  Eigen::VectorXd prhs, dp = Eigen::Map<const Eigen::VectorXd>(p_.dp.data(), n);
  assemble_pressure(dt, dte, v, prhs);
  stats_.assemble_s += seconds_since(t0);
  t0 = Clock::now();
  const SolveReport rp = pressure_solver_->solve(a_pre_, prhs, dp);
  stats_.pressure_s += seconds_since(t0);
  stats_.pressure_iterations += rp.iterations;
  stats_.pressure_max_iterations = std::max(stats_.pressure_max_iterations, rp.iterations);
  if (!rp.converged || !dp.allFinite()) return fail("pressure", rp);

  // 3. Correction, pressure and density, drift.
  const double c2 = num_.c0 * num_.c0;
  const double* vol = volume_.data();  // m/ρ at these densities (the last interaction pass's)
  double v2max = 0.0;
#pragma omp parallel for schedule(static) reduction(max : v2max)
  for (int i = 0; i < n; ++i) {
    const double rhoi = p_.rho[i];
    const double vi = vol[i];
    double gx = 0.0, gy = 0.0;
    for_each_neighbour(neighbours, i, [&](int j, double rx, double ry, double f) {
      const double rhoj = p_.rho[j];
      const double vj = vol[j];
      const double pij = j < n ? (rhoj * dp[i] + rhoi * dp[j]) / (rhoi + rhoj) : dp[i];
      const double c = (vi * vi + vj * vj) * f * pij;
      gx += c * rx;
      gy += c * ry;
    });
    p_.vx[i] = v[2 * i] - dte * gx / m;
    p_.vy[i] = v[2 * i + 1] - dte * gy / m;
    v2max = std::max(v2max, p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i]);
  }
  // Immersed markers move with the projected velocity of the fluid they
  // follow, as a free node moves with its own (the predictor's v_k = Φ_k v*
  // left a step error twice as large: CI case peak DI 1.1823 / 1.1850 at
  // cfl 0.25 / 0.125 against 1.1838 / 1.1853, docs/BENCHMARKS.md 17 part 7).
  // (A marker follows fluid particles only, so the markers set before it are not read.)
  for (const VelocitySystem::Constraint& c : sys_vel_.constraints)
    std::tie(p_.vx[c.particle], p_.vy[c.particle]) = sys_vel_.followed(c, [this](int j) {
      return std::pair{p_.vx[j], p_.vy[j]};
    });
  // Positions by BDF2 as well: xⁿ⁺¹ − xⁿ = α2 (xⁿ − xⁿ⁻¹) + β Δt vⁿ⁺¹, that
  // displacement (the flow's, the shift left out) kept in (mx, my).
  double a2max = 0.0, m2max = 0.0;
#pragma omp parallel for schedule(static) reduction(max : a2max, m2max)
  for (int i = 0; i < n; ++i) {
    const double ax = (p_.vx[i] - p_.vx0[i]) / dt, ay = (p_.vy[i] - p_.vy0[i]) / dt;
    a2max = std::max(a2max, ax * ax + ay * ay);
    p_.dp[i] = dp[i];
    p_.p[i] += dp[i];
    p_.rho[i] = num_.rho0 + (p_.p[i] - num_.background_pressure) / c2;
    p_.mx[i] = alpha2 * p_.mx[i] + dte * p_.vx[i];
    p_.my[i] = alpha2 * p_.my[i] + dte * p_.vy[i];
    m2max = std::max(m2max, p_.mx[i] * p_.mx[i] + p_.my[i] * p_.my[i]);
    if (p_.kind[i] == Kind::membrane) continue;  // moved with the membrane below
    p_.x[i] = cases::wrap_periodic(p_.x[i] + p_.mx[i] + p_.sx[i], length);
    p_.y[i] += p_.my[i] + p_.sy[i];
  }
  hold_fluid_volume();
  for (CellCoupling& c : cells_) c.drift(p_);
  CellCoupling::add_contacts(cells_, par_.contact);
  st_.displacement_bound += std::sqrt(m2max) + st_.shift_max;
  if (2.0 * st_.displacement_bound > num_.skin) rebuild_lists();
  extrapolate_walls();
  pair_kernels();
  compute_interactions();
  st_.a2max = a2max;  // the net acceleration, not the explicit part compute_interactions() found
  st_.v2max = v2max;
  st_.dt_prev = dt;
  st_.time += dt;
  ++st_.steps;
  choose_dt(std::numeric_limits<double>::infinity());
  compute_shift(st_.dt.dt);
  ++stats_.steps;
  stats_.total_s += seconds_since(t_step);
}

}  // namespace rbc::sph
