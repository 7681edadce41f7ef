// The implicit SPH step (sph.time_integration = "implicit"): the step is
// bounded by the flow, not by sound, viscosity or the membrane's springs.
//
// One step from (xⁿ, vⁿ, pⁿ), Δt:
//  1. velocity predictor, backward Euler in the viscous term and in the
//     membrane force linearised about xⁿ (F(xⁿ⁺¹) ≈ F(xⁿ) + J Δt v):
//       (1/Δt − L_η − Δt J/m) v* = vⁿ/Δt + a_e + F(xⁿ)/m,
//     L_η the SPH viscous operator of the explicit scheme (Adami 2012 eq. 8,
//     the same pair weights) with the walls' no-slip ghost velocities
//     v_w = 2 u_w − Σ_f a_wf v_f written into the matrix, and a_e the explicit
//     accelerations (pressure gradient of pⁿ with the walls' extrapolated
//     pressure, body force, repulsions);
//  2. pressure: the linearised continuity equation with the explicit scheme's
//     equation of state, δp = −ρ c0² Δt ∇·vⁿ⁺¹, and vⁿ⁺¹ = v* − Δt ∇δp/ρ give
//       δp/(ρ c0² Δt²) − (1/ρ) ∇²δp = −(∇·v*)/Δt,
//     with the SPH Laplacian of the same pair weights and ∂δp/∂n = 0 at the
//     walls (a wall neighbour takes the particle's own δp): a symmetric
//     positive definite system. pⁿ⁺¹ = pⁿ + δp and ρ = ρ0 + (p − p_b)/c0², so
//     the density error is that of the explicit scheme at the same c0, and as
//     Δt → 0 the step tends to the explicit one;
//  3. vⁿ⁺¹ = v* − Δt ∇δp/ρ (the explicit scheme's pressure-gradient form),
//     xⁿ⁺¹ = xⁿ + Δt vⁿ⁺¹ + the particle shift.
// The projection is approximate (the SPH divergence, gradient and Laplacian
// are not exact adjoints); particle shifting keeps the particles spread.

#include <rbc/cases/periodic.hpp>
#include <rbc/sph/simulation.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

namespace rbc::sph {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct Entry {
  int col;
  double val;
};

// Compresses rows of unsorted (col, val) entries (row r in buf[off[r] .. off[r] + len[r]))
// into `a`, summing duplicate columns.
void compress_rows(int n, std::vector<Entry>& buf, const std::vector<int>& off, std::vector<int>& len,
                   SparseMatrix& a) {
#pragma omp parallel for schedule(static)
  for (int r = 0; r < n; ++r) {
    Entry* b = buf.data() + off[r];
    std::sort(b, b + len[r], [](const Entry& x, const Entry& y) { return x.col < y.col; });
    int m = 0;
    for (int k = 0; k < len[r]; ++k) {
      if (m > 0 && b[m - 1].col == b[k].col)
        b[m - 1].val += b[k].val;
      else
        b[m++] = b[k];
    }
    len[r] = m;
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
    for (int k = 0; k < len[r]; ++k) {
      inner[outer[r] + k] = b[k].col;
      val[outer[r] + k] = b[k].val;
    }
  }
}

// Calls visit(j, r_x, r_y, (1/r) dW/dr) for every neighbour j of moving particle i inside the kernel's support.
template <class Visit>
void for_each_neighbour(const NeighbourLists& l, const ParticleArrays& p, const CubicSpline2D& kernel, double length,
                        int i, Visit&& visit) {
  const double s2 = kernel.support() * kernel.support();
  for (int k = l.start[i]; k < l.start[i + 1]; ++k) {
    const int j = l.index[k];
    const double rx = min_image(p.x[i] - p.x[j], length), ry = p.y[i] - p.y[j];
    const double r2 = rx * rx + ry * ry;
    if (r2 >= s2) continue;
    visit(j, rx, ry, kernel.grad_factor(std::sqrt(r2)));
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

void Simulation::assemble_velocity(double dt, double dt_move, Eigen::VectorXd& rhs) {
  const int n = n_moving_;
  const double m = num_.mass, inv_m = 1.0 / m;
  const double length = channel_.length();
  const WallWeights& ww = wall_w_;
  // The membrane's rows: −Δt J/m (band and the area's rank-one part, dense over the nodes).
  const int n_nodes = cell_ ? cell_->node_count() : 0;
  Eigen::MatrixXd jac;  // dense over the nodes: 2N_nodes² entries
  std::vector<int> node_of(static_cast<std::size_t>(n), -1);
  if (cell_) {
    jac = cell_->jacobian().dense();
    for (int k = 0; k < n_nodes; ++k) node_of[static_cast<std::size_t>(cell_->particle_index(k))] = k;
  }
  // Row bounds: scalar row i has its moving neighbours, the extrapolation
  // columns of its wall neighbours and the diagonal; rows 2i + c copy it,
  // and a membrane row adds 2 × 2N_nodes columns.
  std::vector<int> off(static_cast<std::size_t>(2 * n + 1), 0), len(static_cast<std::size_t>(2 * n), 0);
  for (int i = 0; i < n; ++i) {
    int b = 1;
    for (int k = lists_.start[i]; k < lists_.start[i + 1]; ++k) {
      const int j = lists_.index[k];
      b += j < n ? 1 : ww.count[static_cast<std::size_t>(j - n)];
    }
    if (node_of[static_cast<std::size_t>(i)] >= 0) b += 2 * n_nodes;
    off[2 * i + 1] = off[2 * i] + b;
    off[2 * i + 2] = off[2 * i + 1] + b;
  }
  std::vector<Entry> buf(static_cast<std::size_t>(off[2 * n]));
  rhs.resize(2 * n);
  const double* rho = p_.rho.data();
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double vi = m / rho[i];
    const double etai = viscosity_of(p_.kind[i]);
    double diag = 1.0 / dt, bx = 0.0;
    Entry* ex = buf.data() + off[2 * i];
    Entry* ey = buf.data() + off[2 * i + 1];
    int c = 0;
    for_each_neighbour(lists_, p_, kernel_, length, i, [&](int j, double, double, double f) {
      const double vj = m / rho[j];
      double eta = etai;
      if (j < n) {
        const double etaj = viscosity_of(p_.kind[j]);
        eta = 2.0 * etai * etaj / (etai + etaj);
      }
      const double kij = -(vi * vi + vj * vj) * f * eta * inv_m;  // ≥ 0
      diag += kij;
      if (j < n) {
        ex[c] = {2 * j, -kij};
        ey[c++] = {2 * j + 1, -kij};
      } else {
        // −k v_w with v_w = 2 u_w − Σ a_wf v_f, a_wf = W_wf/Σ W: + k a_wf on v_f, 2 k u_w to the right-hand side.
        const auto a = static_cast<std::size_t>(j - n);
        const int cnt = ww.count[a];
        const auto b = static_cast<std::size_t>(lists_.wall_start[a]);
        if (cnt == 0) {
          bx += kij * wall_u_[a];
        } else {
          bx += 2.0 * kij * wall_u_[a];
          for (std::size_t q = b; q < b + static_cast<std::size_t>(cnt); ++q) {
            const double awf = ww.w[q] / ww.sum[a];
            ex[c] = {2 * ww.index[q], kij * awf};
            ey[c++] = {2 * ww.index[q] + 1, kij * awf};
          }
        }
      }
    });
    ex[c] = {2 * i, diag};
    ey[c++] = {2 * i + 1, diag};
    rhs[2 * i] = p_.vx[i] / dt + p_.ax[i] + bx;
    rhs[2 * i + 1] = p_.vy[i] / dt + p_.ay[i];
    const int node = node_of[static_cast<std::size_t>(i)];
    if (node >= 0) {
      rhs[2 * i] += cell_->forces()(0, node) * inv_m;
      rhs[2 * i + 1] += cell_->forces()(1, node) * inv_m;
      // −Δt_move/m (band − κ g gᵀ) (the nodes move by Δt_move v), rows 2 node + d, over all nodes' columns.
      for (int d = 0; d < 2; ++d) {
        Entry* e = d == 0 ? ex : ey;
        int cc = c;
        const int row = 2 * node + d;
        for (int l = 0; l < n_nodes; ++l) {
          const int pl = cell_->particle_index(l);
          for (int dd = 0; dd < 2; ++dd) {
            const int col = 2 * l + dd;
            e[cc++] = {2 * pl + dd, -dt_move * jac(row, col) * inv_m};
          }
        }
        len[static_cast<std::size_t>(2 * i + d)] = cc;
      }
    } else {
      len[static_cast<std::size_t>(2 * i)] = c;
      len[static_cast<std::size_t>(2 * i + 1)] = c;
    }
  }
  compress_rows(2 * n, buf, off, len, a_vel_);
}

void Simulation::assemble_pressure(double dt, double dte, const Eigen::VectorXd& v, Eigen::VectorXd& rhs) {
  const int n = n_moving_;
  const double m = num_.mass, inv_m = 1.0 / m;
  const double length = channel_.length();
  const double inv_c2dt2 = 1.0 / (num_.c0 * num_.c0 * dt * dte);
  std::vector<double> gx, gy;
  ghost_velocities(v, gx, gy);
  std::vector<int> off(static_cast<std::size_t>(n + 1), 0), len(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; ++i) off[i + 1] = off[i] + (lists_.start[i + 1] - lists_.start[i]) + 1;
  std::vector<Entry> buf(static_cast<std::size_t>(off[n]));
  rhs.resize(n);
  const double* rho = p_.rho.data();
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double vi = m / rho[i];
    double diag = inv_c2dt2 / rho[i], div = 0.0;
    Entry* e = buf.data() + off[i];
    int c = 0;
    for_each_neighbour(lists_, p_, kernel_, length, i, [&](int j, double rx, double ry, double f) {
      const double vj = m / rho[j];
      const double vxj = j < n ? v[2 * j] : gx[static_cast<std::size_t>(j - n)];
      const double vyj = j < n ? v[2 * j + 1] : gy[static_cast<std::size_t>(j - n)];
      div += vj * f * ((v[2 * i] - vxj) * rx + (v[2 * i + 1] - vyj) * ry);  // −∇·v
      if (j >= n) return;  // ∂δp/∂n = 0: a wall neighbour carries δp_i, no term
      const double kij = -(vi * vi + vj * vj) * f * inv_m;
      diag += kij;
      e[c++] = {j, -kij};
    });
    e[c++] = {i, diag};
    len[static_cast<std::size_t>(i)] = c;
    rhs[i] = div / dte;
  }
  compress_rows(n, buf, off, len, a_pre_);
}

void Simulation::step_implicit() {
  const auto t_step = Clock::now();
  const double dt = st_.dt.dt;
  const int n = n_moving_;
  const double m = num_.mass;
  const double length = channel_.length();
  auto fail = [&](const char* what, const SolveReport& r) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "the %s solve did not converge (%d iterations, relative residual %.3g, dt %.3g s)",
                  what, r.iterations, r.residual, dt);
    solve_failure_ = cases::Failure{buf, st_.time, st_.steps, std::nullopt, {0.0, 0.0}};
  };

  // 1. Velocity predictor.
  auto t0 = Clock::now();
  wall_weights();
  // BDF2 with a variable step (ω = Δt/Δt_prev): (vⁿ⁺¹ − v_h)/(β Δt) = f(vⁿ⁺¹),
  // β = (1+ω)/(1+2ω), v_h = α1 vⁿ − α2 vⁿ⁻¹, α1 = (1+ω)²/(1+2ω), α2 = ω²/(1+2ω);
  // backward Euler (β = α1 = 1, α2 = 0) on the first step.
  const double omega = st_.dt_prev > 0.0 ? dt / st_.dt_prev : 0.0;
  const double beta = (1.0 + omega) / (1.0 + 2.0 * omega);
  const double alpha2 = omega * omega / (1.0 + 2.0 * omega);
  const double alpha1 = 1.0 + alpha2;
  const double dte = beta * dt;
  Eigen::VectorXd rhs, v(2 * n);
  for (int i = 0; i < n; ++i) {  // the history, then vⁿ becomes vⁿ⁻¹
    const double hx = alpha1 * p_.vx[i] - alpha2 * p_.vx0[i], hy = alpha1 * p_.vy[i] - alpha2 * p_.vy0[i];
    p_.vx0[i] = p_.vx[i];
    p_.vy0[i] = p_.vy[i];
    p_.vx[i] = hx;
    p_.vy[i] = hy;
  }
  assemble_velocity(dte, dt, rhs);  // reads the history from vx, vy
  stats_.assemble_s += seconds_since(t0);
  for (int i = 0; i < n; ++i) {
    v[2 * i] = p_.vx0[i] + dt * p_.ax[i];
    v[2 * i + 1] = p_.vy0[i] + dt * p_.ay[i];
  }
  t0 = Clock::now();
  CoupledBlock block;
  if (cell_) {
    for (int k = 0; k < cell_->node_count(); ++k) {
      block.push_back(2 * cell_->particle_index(k));
      block.push_back(2 * cell_->particle_index(k) + 1);
    }
  }
  const SolveReport rv = velocity_solver_->solve(a_vel_, rhs, v, block);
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
  double v2max = 0.0;
#pragma omp parallel for schedule(static) reduction(max : v2max)
  for (int i = 0; i < n; ++i) {
    const double rhoi = p_.rho[i];
    const double vi = m / rhoi;
    double gx = 0.0, gy = 0.0;
    for_each_neighbour(lists_, p_, kernel_, length, i, [&](int j, double rx, double ry, double f) {
      const double rhoj = p_.rho[j];
      const double vj = m / rhoj;
      const double pij = j < n ? (rhoj * dp[i] + rhoi * dp[j]) / (rhoi + rhoj) : dp[i];
      const double c = (vi * vi + vj * vj) * f * pij;
      gx += c * rx;
      gy += c * ry;
    });
    p_.vx[i] = v[2 * i] - dte * gx / m;
    p_.vy[i] = v[2 * i + 1] - dte * gy / m;
    v2max = std::max(v2max, p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i]);
  }
  double a2max = 0.0;
  for (int i = 0; i < n; ++i) {
    const double ax = (p_.vx[i] - p_.vx0[i]) / dt, ay = (p_.vy[i] - p_.vy0[i]) / dt;
    a2max = std::max(a2max, ax * ax + ay * ay);
    p_.dp[i] = dp[i];
    p_.p[i] += dp[i];
    p_.rho[i] = num_.rho0 + (p_.p[i] - num_.background_pressure) / c2;
    if (p_.kind[i] == Kind::membrane) continue;  // moved with the membrane below
    p_.x[i] = cases::wrap_periodic(p_.x[i] + dt * p_.vx[i] + p_.sx[i], length);
    p_.y[i] += dt * p_.vy[i] + p_.sy[i];
  }
  if (cell_) cell_->drift(p_, dt);
  st_.displacement_bound += std::sqrt(v2max) * dt + st_.shift_max;
  if (2.0 * st_.displacement_bound > num_.skin) rebuild_lists();
  extrapolate_walls();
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
