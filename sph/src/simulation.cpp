#include <rbc/cases/cell.hpp>
#include <rbc/cases/periodic.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/setup.hpp>
#include <rbc/sph/simulation.hpp>

#include "numbers_impl.hpp"
#include "repulsion.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rbc::sph {

std::string_view to_string(StepLimit l) {
  switch (l) {
    case StepLimit::acoustic:
      return "acoustic";
    case StepLimit::viscous:
      return "viscous";
    case StepLimit::force:
      return "force";
    case StepLimit::advective:
      return "advective";
  }
  return "?";
}

namespace {

constexpr double kCollapse = 1e-3;  // a step below this fraction of the viscous bound has collapsed

}  // namespace

Simulation::Simulation(const cases::Scene& scene)
    : channel_(scene.channel),
      kernel_(scene.sph.smoothing_ratio * scene.sph.spacing),
      num_(derive_numbers(scene, channel_)),
      par_{scene.sph, scene.fluid, scene.membrane, {scene.contact.range, scene.contact.strength}},
      lists_(channel_.length(), num_.support + num_.skin, -0.5 * channel_.inlet_height() - 2.0 * num_.support,
             0.5 * channel_.inlet_height() + 2.0 * num_.support) {
#ifdef _OPENMP
  if (scene.sph.threads > 0) omp_set_num_threads(scene.sph.threads);
#endif
  const cases::Phase phase("setting up the SPH particles");
  immersed_ = par_.sph.coupling == cases::SphCoupling::immersed;
  const ChannelLattice lat = fill_channel(channel_, num_.spacing, num_.support, scene.driving.top_wall_velocity);
  // Particle volume V = m/ρ0 such that Σ_j V W_ij = 1 on the full lattice
  // (zeroth-order consistency; V = dx dy would leave the kernel-sum error of
  // h/dx, 0.3 % at h = 1.5 dx, in every sum, the viscous term included).
  num_.mass = num_.rho0 / lattice_kernel_sum(lat.dx, lat.dy, num_.h);
  num_.fluid_particles = static_cast<int>(lat.fluid.size());
  num_.wall_particles = static_cast<int>(lat.wall.size());
  w_dx_ = kernel_.w(num_.spacing);

  // The cells: their relaxed rest shapes placed in the channel. Lattice
  // points closer than half a spacing to a membrane are dropped (the membrane
  // nodes take their place); inside a cell is its cytoplasm, outside plasma.
  std::vector<Eigen::Vector2d> fluid;
  std::vector<Kind> kinds;
  std::vector<int> owners;  // the cell of each fluid point (−1: plasma)
  const std::vector<cases::PlacedCell> placed = cases::place_cells(scene, channel_, wall_clearance(scene));
  if (!placed.empty()) {
    // Lattice points within half a spacing of the membrane give way to its
    // nodes; immersed markers take no volume, so the lattice stays whole.
    const double margin = immersed_ ? 0.0 : 0.5 * num_.spacing;
    std::vector<CellCoupling> probes;
    std::vector<Eigen::Vector4d> boxes;
    for (const cases::PlacedCell& c : placed) {
      probes.emplace_back(c.spec, c.nodes, num_.mass, channel_.length(), 0);
      boxes.push_back(probes.back().bounds());
    }
    for (const Eigen::Vector2d& q : lat.fluid) {
      bool dropped = false;
      int owner = -1;
      for (std::size_t c = 0; c < placed.size() && !dropped && owner < 0; ++c) {
        const Eigen::Vector4d& box = boxes[c];
        const membrane::Nodes& nodes = placed[c].nodes;
        const double xs = cases::nearest_image(q.x(), 0.5 * (box(0) + box(2)), channel_.length());
        if (!(xs > box(0) - margin && xs < box(2) + margin && q.y() > box(1) - margin && q.y() < box(3) + margin))
          continue;
        const int n = static_cast<int>(nodes.cols());
        double d = std::numeric_limits<double>::infinity();
        for (int k = 0; k < n; ++k) {
          const Eigen::Vector2d a = nodes.col(k), b = nodes.col((k + 1) % n);
          const Eigen::Vector2d pq(xs, q.y());
          const double t = membrane::segment_parameter(pq.x() - a.x(), pq.y() - a.y(), b.x() - a.x(), b.y() - a.y());
          d = std::min(d, (pq - (a + t * (b - a))).norm());
        }
        if (d < margin) {
          dropped = true;
        } else if (probes[c].contains(q.x(), q.y())) {
          owner = static_cast<int>(c);
        }
      }
      if (dropped) continue;
      fluid.push_back(q);
      kinds.push_back(owner >= 0 ? Kind::cytoplasm : Kind::plasma);
      owners.push_back(owner);
    }
  } else {
    fluid = lat.fluid;
    kinds.assign(fluid.size(), Kind::plasma);
    owners.assign(fluid.size(), -1);
  }
  num_.fluid_particles = static_cast<int>(fluid.size());
  int n_nodes = 0;
  for (const cases::PlacedCell& c : placed) n_nodes += static_cast<int>(c.nodes.cols());
  n_moving_ = num_.fluid_particles + n_nodes;
  p_.resize(n_moving_ + num_.wall_particles);
  owner_by_id_.assign(static_cast<std::size_t>(p_.size()), -1);
  for (int i = 0; i < num_.fluid_particles; ++i) {
    p_.x[i] = fluid[i].x();
    p_.y[i] = fluid[i].y();
    p_.kind[i] = kinds[i];
    p_.id[i] = i;
    owner_by_id_[static_cast<std::size_t>(i)] = owners[static_cast<std::size_t>(i)];
  }
  // The nodes, cell after cell: cell c's node k has id first_c + k.
  int first = num_.fluid_particles;
  for (std::size_t c = 0; c < placed.size(); ++c) {
    const membrane::Nodes& nodes = placed[c].nodes;
    for (int k = 0; k < nodes.cols(); ++k) {
      const int i = first + k;
      p_.x[i] = channel_.wrap_x(nodes(0, k));
      p_.y[i] = nodes(1, k);
      p_.kind[i] = Kind::membrane;
      p_.id[i] = i;
      owner_by_id_[static_cast<std::size_t>(i)] = static_cast<int>(c);
    }
    cells_.emplace_back(placed[c].spec, nodes, num_.mass, channel_.length(), first);
    first += static_cast<int>(nodes.cols());
  }
  CellCoupling::add_contacts(cells_, par_.contact);
  wall_u_ = lat.wall_velocity_x;
  for (int w = 0; w < num_.wall_particles; ++w) {
    const int i = n_moving_ + w;  // ids follow the moving particles
    p_.x[i] = lat.wall[w].x();
    p_.y[i] = lat.wall[w].y();
    p_.vx[i] = wall_u_[w];
    p_.kind[i] = Kind::wall;
    p_.id[i] = i;
  }
  for (int i = 0; i < p_.size(); ++i) p_.rho[i] = num_.rho0;
  if (implicit()) {
    for (int i = 0; i < n_moving_; ++i) p_.p[i] = num_.background_pressure;
    const double tol = par_.sph.solver_tolerance;
    velocity_solver_ = make_solver(SolverKind::bicgstab_block, tol, 2000);
    pressure_solver_ = make_solver(SolverKind::cg_two_level, tol, 5000);
  }
  grad_cx_.assign(static_cast<std::size_t>(n_moving_), 0.0);
  grad_cy_.assign(static_cast<std::size_t>(n_moving_), 0.0);

  rebuild_lists();
  equation_of_state();
  extrapolate_walls();
  pair_kernels();
  compute_interactions();
  choose_dt(std::numeric_limits<double>::infinity());
}

template <class State, class Visit>
void SimulationState::describe(State& s, Visit&& v) {
  auto& st = s.step;
  v("time", st.time);
  v("steps", st.steps);
  v("rebuilds", st.rebuilds);
  v("displacement_bound", st.displacement_bound);
  v("v2max", st.v2max);
  v("a2max", st.a2max);
  v("shift_max", st.shift_max);
  v("dt_prev", st.dt_prev);
  v("dt", st.dt.dt);
  v("dt_limit", st.dt.limit);
  v("dt_acoustic", st.dt.acoustic);
  v("dt_viscous", st.dt.viscous);
  v("dt_force", st.dt.force);
  v("dt_advective", st.dt.advective);
  v("dt_membrane", st.dt.membrane);
  v("substeps", st.dt.substeps);
  auto& p = s.particles;
  v("x", p.x);
  v("y", p.y);
  v("vx", p.vx);
  v("vy", p.vy);
  v("ax", p.ax);
  v("ay", p.ay);
  v("rho", p.rho);
  v("p", p.p);
  v("drho", p.drho);
  v("sx", p.sx);
  v("sy", p.sy);
  v("vx0", p.vx0);
  v("vy0", p.vy0);
  v("dp", p.dp);
  v("mx", p.mx);
  v("my", p.my);
  v("kind", p.kind);
  v("id", p.id);
  v("start", s.start);
  v("index", s.index);
  v("wall_start", s.wall_start);
  v("wall_index", s.wall_index);
  v("membrane", s.membrane);
}

void SimulationState::save(io::Record& r) const { describe(*this, io::RecordWriter(r)); }

SimulationState SimulationState::load(const io::Record& r) {
  SimulationState s;
  describe(s, io::RecordReader(r));
  const ParticleArrays& p = s.particles;
  const std::size_t n = p.x.size();
  for (const auto* a : p.reals()) {
    if (a->size() != n) throw std::runtime_error("particle arrays of different lengths (corrupt?)");
  }
  if (p.kind.size() != n || p.id.size() != n)
    throw std::runtime_error("particle kinds or ids have the wrong length (corrupt?)");
  return s;
}

void Simulation::update_owners() {
  owner_.resize(static_cast<std::size_t>(p_.size()));
  for (int i = 0; i < p_.size(); ++i)
    owner_[static_cast<std::size_t>(i)] = owner_by_id_[static_cast<std::size_t>(p_.id[i])];
}

int Simulation::owner_of_id(int id) const { return owner_by_id_[static_cast<std::size_t>(id)]; }

double Simulation::viscosity_of(Kind k) const {
  return k == Kind::cytoplasm ? par_.fluid.cytoplasm_viscosity : par_.fluid.viscosity;
}

Simulation::PairViscosity Simulation::pair_viscosity() const {
  PairViscosity v;
  for (const Kind ki : {Kind::plasma, Kind::cytoplasm, Kind::membrane, Kind::wall})
    for (const Kind kj : {Kind::plasma, Kind::cytoplasm, Kind::membrane, Kind::wall}) {
      const double etai = viscosity_of(ki), etaj = kj == Kind::wall ? etai : viscosity_of(kj);
      v.eta[4 * static_cast<std::size_t>(ki) + static_cast<std::size_t>(kj)] = 2.0 * etai * etaj / (etai + etaj);
    }
  return v;
}

void Simulation::rebuild_lists() {
  // Sorting permutes the moving particles; the shift gradients follow them.
  lists_.rebuild(p_, n_moving_);
  for (CellCoupling& c : cells_) c.map_particles(p_, n_moving_);
  update_owners();
  st_.displacement_bound = 0.0;
  ++st_.rebuilds;
}

void Simulation::equation_of_state() {
  if (implicit()) return;  // the pressure is the implicit scheme's own unknown, the density follows from it
  const double c2 = num_.c0 * num_.c0;
  const double rho0 = num_.rho0;
  const double pb = num_.background_pressure;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n_moving_; ++i) p_.p[i] = c2 * (p_.rho[i] - rho0) + pb;  // linear equation of state
}

// Adami 2012 eqs. 22–23: p_w = (Σ_f p_f W + g·Σ_f ρ_f r_wf W) / Σ_f W, and the
// no-slip ghost velocity v_w = 2 u_wall − Σ_f v_f W / Σ_f W; the explicit step
// asks for the velocities (before its continuity pass) and the pressures
// (after its equation of state) separately.
void Simulation::extrapolate_walls(WallFields which) {
  const bool velocities = which != WallFields::pressures, pressures = which != WallFields::velocities;
  // The walls' kernel weights at these positions: found with the velocities
  // and kept for the pressures, which the explicit step extrapolates after its
  // continuity pass at the same positions.
  if (velocities) wall_weights();
  const int n_wall = wall_count();
  const double gx = num_.body_force;
  const double rho0 = num_.rho0;
  const double inv_c2 = 1.0 / (num_.c0 * num_.c0);
  const double length = channel_.length();
  const WallWeights& ww = wall_w_;
#pragma omp parallel for schedule(static)
  for (int a = 0; a < n_wall; ++a) {
    const int w = n_moving_ + a;
    const auto b = static_cast<std::size_t>(lists_.wall_start[a]);
    const auto e = b + static_cast<std::size_t>(ww.count[static_cast<std::size_t>(a)]);
    const double sw = ww.sum[static_cast<std::size_t>(a)];
    double sp = 0.0, svx = 0.0, svy = 0.0;
    for (std::size_t k = b; k < e; ++k) {
      const int j = ww.index[k];
      const double wk = ww.w[k];
      const double rx = min_image(p_.x[w] - p_.x[j], length);
      sp += (p_.p[j] + p_.rho[j] * gx * rx) * wk;
      svx += p_.vx[j] * wk;
      svy += p_.vy[j] * wk;
    }
    if (velocities) {
      p_.vx[w] = sw > 0.0 ? 2.0 * wall_u_[a] - svx / sw : wall_u_[a];
      p_.vy[w] = sw > 0.0 ? -svy / sw : 0.0;
    }
    if (pressures) {
      p_.p[w] = sw > 0.0 ? sp / sw : num_.background_pressure;
      p_.rho[w] = rho0 + (p_.p[w] - num_.background_pressure) * inv_c2;
    }
  }
}

template <bool UniformViscosity, bool Repulsion, bool Viscous>
void Simulation::interactions_impl() {
  const double m = num_.mass;
  const double inv_m = 1.0 / m;
  const double gx = num_.body_force;
  // Driving through particle pressures (sph.driving, docs/REPRODUCTION.md):
  // particle i carries D_i = G (L − x_i) beside its equation-of-state
  // pressure, and a neighbour j, seen at the minimum image, D_i + G r_x, so
  // that pairs across the periodic seam see the same linear field.
  const double gp = num_.drive_gradient;
  const bool drive = gp != 0.0;
  const bool drive_walls = num_.drive_walls;
  const double length = channel_.length();
  const double inv_wdx = 1.0 / w_dx_;
  const int* start = lists_.start.data();
  const int* end = pair_end_.data();
  const int* pj = pair_j_.data();
  const double* pw = pair_w_.data();
  const double* pf = pair_f_.data();
  const double* x = p_.x.data();
  const double* y = p_.y.data();
  const double* rho = p_.rho.data();
  const double* pr = p_.p.data();
  const double* vx = p_.vx.data();
  const double* vy = p_.vy.data();
  const Kind* kind = p_.kind.data();
  const int n_moving = n_moving_;
  const double* vol = update_volumes();
  const PairViscosity pair_eta = pair_viscosity();
  // Repulsion (the source's penetration control): Lennard-Jones-like, acting
  // between a fluid particle and a wall particle closer than r0 = dx.
  const double r0 = num_.spacing;
  const double d_rep = num_.c0 * num_.c0;
  double a2max = 0.0;
#pragma omp parallel for schedule(static) reduction(max : a2max)
  for (int i = 0; i < n_moving; ++i) {
    const double xi = x[i], yi = y[i];
    const double rhoi = rho[i];
    const double vi = vol[i];
    const double vi2 = vi * vi;
    const double pi = pr[i];
    const double di = gp * (length - xi);
    const Kind ki = kind[i];
    const double etai = viscosity_of(ki);
    const double vxi = vx[i], vyi = vy[i];
    double axi = 0.0, ayi = 0.0, rep_x = 0.0, rep_y = 0.0, gcx = 0.0, gcy = 0.0;
    for (int k = start[i]; k < end[i]; ++k) {
      const double f = pf[k];
      const int j = pj[k];
      const double rx = min_image(xi - x[j], length);
      const double ry = yi - y[j];
      const double w = pw[k];
      const double r2 = rx * rx + ry * ry;
      const double rhoj = rho[j];
      const double vj = vol[j];
      const double dvx = vxi - vx[j], dvy = vyi - vy[j];
      // Momentum (Adami 2012 eq. 8).
      double pij = (rhoj * pi + rhoi * pr[j]) / (rhoi + rhoj);
      if (drive) {  // the same weighted mean of p_i + D_i and p_j + D_j
        if (j < n_moving || drive_walls)
          pij += di + rhoi * gp * rx / (rhoi + rhoj);
        else
          pij += rhoj * di / (rhoi + rhoj);
      }
      double eta = etai;
      if constexpr (!UniformViscosity) eta = pair_eta(ki, j >= n_moving ? Kind::wall : kind[j]);
      const double c = (vi2 + vj * vj) * f;
      if constexpr (Viscous) {
        axi += c * (-pij * rx + eta * dvx);
        ayi += c * (-pij * ry + eta * dvy);
      } else {
        (void)eta;
        axi -= c * pij * rx;
        ayi -= c * pij * ry;
      }
      // Concentration gradient with the anti-clumping weight.
      const double q = w * inv_wdx;
      const double weight = vj * f * (1.0 + 0.2 * q * q * q * q);
      gcx += weight * rx;
      gcy += weight * ry;
      if constexpr (Repulsion) {
        if (j >= n_moving && r2 < r0 * r0) {
          const double mag = repulsion::acceleration(d_rep, r0 * r0, r2);
          rep_x += mag * rx;
          rep_y += mag * ry;
        }
      }
    }
    const double ax = axi * inv_m + gx + rep_x;
    const double ay = ayi * inv_m + rep_y;
    p_.ax[i] = ax;
    p_.ay[i] = ay;
    grad_cx_[i] = gcx;
    grad_cy_[i] = gcy;
    a2max = std::max(a2max, ax * ax + ay * ay);
  }
  st_.a2max = a2max;
}

// m/ρ of every particle at the present densities (volume_), for the pair loops.
const double* Simulation::update_volumes() {
  const double m = num_.mass;
  const int n = p_.size();
  volume_.resize(static_cast<std::size_t>(n));
  const double* rho = p_.rho.data();
  double* v = volume_.data();
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) v[i] = m / rho[i];
  return v;
}

// The pair pass: the listed pairs within the support, each with W and
// (1/r) dW/dr (pair_j_, pair_w_, pair_f_ up to pair_end_), kept for the
// interaction pass and the implicit assembly at the same positions, and with
// Rates the explicit step's dρ/dt: continuity, ρ_i Σ_j V_j v_ij · ∇_i W_ij,
// plus δ-SPH density diffusion (Molteni & Colagrossi 2009), 2 δ h c0 Σ_j
// (ρ_i − ρ_j) V_j F_ij, between moving particles of one kind only: across the
// membrane the pressure jumps (the membrane's tension carries it), and
// diffusing density across it smeared that jump and softened the cell (peak DI
// of the CI case 1.1216 -> 1.1482 without it, IB 1.1626; docs/BENCHMARKS.md
// 17), as multiphase δ-SPH keeps the diffusion within each phase. A pass of
// its own because the step advances ρ with the half-step velocities before
// the pressure that moves them is evaluated (see step()).
template <bool Rates>
void Simulation::pair_pass() {
  const double length = channel_.length();
  const double s2 = kernel_.support() * kernel_.support();
  const double delta_term = 2.0 * par_.sph.density_diffusion * kernel_.h() * num_.c0;  // 2 δ h c0
  const int* start = lists_.start.data();
  const int* index = lists_.index.data();
  pair_j_.resize(lists_.index.size());
  pair_w_.resize(lists_.index.size());
  pair_f_.resize(lists_.index.size());
  pair_end_.resize(static_cast<std::size_t>(n_moving_));
  int* pj = pair_j_.data();
  double* pw = pair_w_.data();
  double* pf = pair_f_.data();
  int* end = pair_end_.data();
  const double* x = p_.x.data();
  const double* y = p_.y.data();
  const double* rho = p_.rho.data();
  const double* vx = p_.vx.data();
  const double* vy = p_.vy.data();
  const Kind* kind = p_.kind.data();
  const int* owner = owner_.data();
  const int n_moving = n_moving_;
  const bool immersed = immersed_;
  const CubicSpline2D kernel = kernel_;  // a copy in registers: the stores below cannot alias it
  if constexpr (Rates) update_volumes();
#pragma omp parallel
  {
    // Each thread's scratch for one particle's candidates: r_x, r_y, r² (j
    // goes straight to the particle's own range of pair_j_).
    std::vector<double> crx, cry, cr2;
#pragma omp for schedule(static)
    for (int i = 0; i < n_moving; ++i) {
      const double xi = x[i], yi = y[i];
      const bool marker_i = immersed && kind[i] == Kind::membrane;
      const int b = start[i], len = start[i + 1] - b;
      if (static_cast<int>(cr2.size()) < len) {
        crx.resize(static_cast<std::size_t>(len));
        cry.resize(crx.size());
        cr2.resize(crx.size());
      }
      // The pairs within the support, found without a branch on where j
      // lies: every entry is written, and only one within advances c.
      int c = 0;
      for (int k = 0; k < len; ++k) {
        const int j = index[b + k];
        const double rx = min_image(xi - x[j], length);
        const double ry = yi - y[j];
        const double r2 = rx * rx + ry * ry;
        const bool marker = marker_i || (immersed && kind[j] == Kind::membrane);  // a marker is in no fluid sum
        pj[b + c] = j;
        crx[static_cast<std::size_t>(c)] = rx;
        cry[static_cast<std::size_t>(c)] = ry;
        cr2[static_cast<std::size_t>(c)] = r2;
        c += static_cast<int>(r2 < s2 && !marker);
      }
      // Their kernel values, each pair in its place (no pair depends on
      // another: CubicSpline2D::values_within() takes two at a time).
      int e = kernel.values_within(c, cr2.data(), pw + b, pf + b);
      // A pair whose q rounds to 2 has no kernel value and is dropped (rare:
      // the candidates were taken within the support).
      if (e < c) {
        e = 0;
        for (int k = 0; k < c; ++k) {
          const auto u = static_cast<std::size_t>(k), v = static_cast<std::size_t>(e);
          const bool within = kernel.within(std::sqrt(cr2[u]));
          pj[b + e] = pj[b + k];
          pw[b + e] = pw[b + k];
          pf[b + e] = pf[b + k];
          crx[v] = crx[u];
          cry[v] = cry[u];
          e += static_cast<int>(within);
        }
      }
      end[i] = b + e;
      if constexpr (Rates) {
        const double* vol = volume_.data();
        const double rhoi = rho[i], vxi = vx[i], vyi = vy[i];
        const Kind ki = kind[i];
        const int owner_i = owner[i];
        double div = 0.0, diff = 0.0;
        for (int k = 0; k < e; ++k) {
          const auto u = static_cast<std::size_t>(k);
          const int j = pj[b + k];
          const double vjf = vol[j] * pf[b + k];
          div += vjf * ((vxi - vx[j]) * crx[u] + (vyi - vy[j]) * cry[u]);
          // Added as +0 outside one body, without a branch: diff starts at +0
          // and a sum is −0 only of two −0, so +0 leaves every bit of it.
          const auto keep = -static_cast<std::uint64_t>(one_body(ki, owner_i, kind, owner, n_moving, j));
          diff += std::bit_cast<double>(keep & std::bit_cast<std::uint64_t>((rhoi - rho[j]) * vjf));
        }
        p_.drho[i] = rhoi * div + delta_term * diff;
      }
    }
  }
}

void Simulation::continuity() { pair_pass<true>(); }
void Simulation::pair_kernels() { pair_pass<false>(); }

void Simulation::compute_interactions() {
  const bool uniform = par_.fluid.viscosity == par_.fluid.cytoplasm_viscosity;
  const bool rep = par_.sph.wall_repulsion;
  if (implicit()) {  // viscosity is solved for, not evaluated
    if (rep)
      interactions_impl<true, true, false>();
    else
      interactions_impl<true, false, false>();
  } else if (uniform && !rep) {
    interactions_impl<true, false, true>();
  } else if (uniform) {
    interactions_impl<true, true, true>();
  } else if (!rep) {
    interactions_impl<false, false, true>();
  } else {
    interactions_impl<false, true, true>();
  }
  if (!cells_.empty()) membrane_repulsion();
}

// The membrane nodes are l0 apart, so a fluid particle could in principle slip
// between two of them under a strong pressure difference. A Lennard-Jones-like
// repulsion from the segment (the source's wall force applied to the membrane
// line) prevents it: it acts only closer than d0 = 0.4 dx, below the initial
// half-spacing margin, and its reaction is shared by the segment's two nodes
// in the ratio of the foot point, so momentum is conserved.
void Simulation::membrane_repulsion() {
  const double d0 = 0.4 * num_.spacing;
  const double d_rep = num_.c0 * num_.c0;
  const double length = channel_.length();
  const int* start = lists_.start.data();
  const int* index = lists_.index.data();
  contacts_.clear();
  if (immersed_) return;  // fluid may pass immersed markers, as in IB
  for (const CellCoupling& cell : cells_) {
    const int n = cell.node_count();
    for (int k = 0; k < n; ++k) {
      const int a = cell.particle_index(k);
      const int b = cell.particle_index((k + 1) % n);
      const double ax = p_.x[a], ay = p_.y[a];
      const double ex = min_image(p_.x[b] - ax, length), ey = p_.y[b] - ay;
      for (int q = start[a]; q < start[a + 1]; ++q) {
        const int j = index[q];
        if (j >= n_moving_ || p_.kind[j] == Kind::membrane) continue;
        const double rx = min_image(p_.x[j] - ax, length), ry = p_.y[j] - ay;
        const double t = membrane::segment_parameter(rx, ry, ex, ey);
        const double dx = rx - t * ex, dy = ry - t * ey;
        const double d2 = dx * dx + dy * dy;
        if (d2 >= d0 * d0 || d2 == 0.0) continue;
        const double mag = repulsion::acceleration(d_rep, d0 * d0, d2);
        const double d = std::sqrt(d2);
        contacts_.push_back({j, a, b, t, dx / d, dy / d, repulsion::stiffness(d_rep, d0 * d0, d2)});
        p_.ax[j] += mag * dx;
        p_.ay[j] += mag * dy;
        p_.ax[a] -= (1.0 - t) * mag * dx;
        p_.ay[a] -= (1.0 - t) * mag * dy;
        p_.ax[b] -= t * mag * dx;
        p_.ay[b] -= t * mag * dy;
      }
    }
  }
}

// Particle shifting: δr_i = −A h U Δt ∇C_i, at most 5 % of dx per step, with
// U the particle's own speed |v_i| (sph.shifting_speed = "local") or the
// flow's expected peak speed u_ref for every particle ("reference", δ+-SPH's
// global velocity scale; an undriven fluid is then not shifted). Next to a
// wall |v_i| is small, so "local" hardly shifts the near-wall fluid; in a
// stenosis that fluid then opens gaps from the curved walls (the kernel sum C
// there fell from 1.003 to 0.98–0.99) and the flux steps up 1–2 % after
// 0.15 ms (docs/BENCHMARKS.md 17 parts 8 and 9).
void Simulation::compute_shift(double dt) {
  if (par_.sph.shifting == 0.0) return;
  const double a_shift = par_.sph.shifting;
  const double cap = 0.05 * num_.spacing;
  const double k = a_shift * kernel_.h() * dt;
  const bool reference = par_.sph.shifting_speed == cases::SphShiftSpeed::reference;
  const double u_flow = num_.shift_speed;
  double smax = 0.0;
#pragma omp parallel for schedule(static) reduction(max : smax)
  for (int i = 0; i < n_moving_; ++i) {
    if (p_.kind[i] == Kind::membrane) continue;  // the membrane is a Lagrangian structure: never shifted
    const double speed = reference ? u_flow : std::hypot(p_.vx[i], p_.vy[i]);
    double sx = -k * speed * grad_cx_[i];
    double sy = -k * speed * grad_cy_[i];
    const double s = std::hypot(sx, sy);
    if (s > cap) {
      sx *= cap / s;
      sy *= cap / s;
    }
    p_.sx[i] = sx;
    p_.sy[i] = sy;
    smax = std::max(smax, std::min(s, cap));
  }
  st_.shift_max = smax;
}

// The continuity equation sees the flow's velocity, not the shift. Shifting
// the near-wall fluid towards the wall, which the pressure and the wall
// repulsion then push back, is a net source of volume: with
// sph.shifting_speed = "reference" and nothing else the fluid's mean density
// fell 0.8 % in 0.3 ms of study A's plasma flow, the viscous terms (∝ (m/ρ)²)
// grew with it and the flux fell 3.5 %. In the closed periodic channel the
// fluid's volume is fixed, so the fluid particles' mean volume is held at
// m/ρ0: every fluid density is scaled by ρ0 ⟨1/ρ⟩ and its pressure moved
// with it along the equation of state, which leaves every density ratio, so
// every pressure gradient between fluid particles, unchanged to first order.
// Called by each step once the new densities and pressures are set and
// before anything is derived from them (the walls' extrapolated values, the
// interaction pass), so that a run resumed from a checkpoint derives the same.
void Simulation::hold_fluid_volume() {
  if (par_.sph.shifting == 0.0 || par_.sph.shifting_speed != cases::SphShiftSpeed::reference) return;
  double inv_sum = 0.0;  // a serial sum: the same bits at every thread count
  int count = 0;
  for (int i = 0; i < n_moving_; ++i) {
    if (p_.kind[i] == Kind::membrane) continue;
    inv_sum += 1.0 / p_.rho[i];
    ++count;
  }
  if (count == 0) return;
  const double f = num_.rho0 * inv_sum / static_cast<double>(count);
  const double c2 = num_.c0 * num_.c0;  // both schemes' linear equation of state
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n_moving_; ++i) {
    if (p_.kind[i] == Kind::membrane) continue;
    const double rho = p_.rho[i] * f;
    p_.p[i] += c2 * (rho - p_.rho[i]);
    p_.rho[i] = rho;
  }
}

void Simulation::choose_dt(double limit_to) {
  st_.dt.acoustic = par_.sph.cfl_acoustic * kernel_.h() / (num_.c0 + std::sqrt(st_.v2max));
  st_.dt.viscous = num_.dt_viscous;
  st_.dt.force = st_.a2max > 0.0 ? par_.sph.cfl_force * std::sqrt(kernel_.h() / std::sqrt(st_.a2max))
                                 : std::numeric_limits<double>::infinity();
  if (implicit()) {
    // Sound, viscosity, the membrane's springs and the repulsions are
    // implicit: the flow bounds the step, by advection (|v|max, never below
    // the expected peak speed u_ref, so that a slow start or a slower flow
    // than expected does not stretch the step) and by how fast it changes
    // (the net acceleration |vⁿ⁺¹ − vⁿ|/Δt of the last step, in a2max).
    // Measured 2026-12-14 (docs/BENCHMARKS.md §14): with the wall repulsion
    // explicit, particles next to the throat's walls carried net
    // accelerations of 1–3e5 m/s² (1.4e3 with the repulsion off), which bound
    // half of study A's steps and made cfl 0.5 unstable; with it implicit no
    // step of study A is force-bound.
    const double v = std::max(std::sqrt(st_.v2max), num_.reference_speed);
    st_.dt.advective = par_.sph.cfl_advective * kernel_.h() / v;
    st_.dt.dt = st_.dt.advective;
    st_.dt.limit = StepLimit::advective;
    // The first step is the explicit scheme's (an impulsive start is resolved
    // as finely as there); from there the step grows by at most 25 % a step,
    // well inside variable-step BDF2's zero-stability bound (ratio < 2.414).
    const double explicit_dt = std::min(st_.dt.viscous, st_.dt.acoustic);
    if (st_.dt_prev == 0.0 && explicit_dt < st_.dt.dt) st_.dt.dt = explicit_dt;
    if (st_.dt_prev > 0.0 && 1.25 * st_.dt_prev < st_.dt.dt) st_.dt.dt = 1.25 * st_.dt_prev;
    if (st_.dt.force < st_.dt.dt) {
      st_.dt.dt = st_.dt.force;
      st_.dt.limit = StepLimit::force;
    }
    // Land on the next output time without a sliver (the following steps
    // would regrow from it at 25 % a step): the last two steps before it
    // share what remains. (Splitting the whole interval into equal steps
    // instead locks the step: with four or fewer steps an interval, rounding
    // their count up cancels the 25 % growth, measured 2026-12-14.)
    if (limit_to < std::numeric_limits<double>::infinity() && limit_to > 0.0) {
      if (limit_to <= st_.dt.dt * (1.0 + 1e-12))
        st_.dt.dt = limit_to;
      else if (limit_to < 2.0 * st_.dt.dt)
        st_.dt.dt = 0.5 * limit_to;
    }
    st_.dt.membrane = 0.0;
    st_.dt.substeps = 1;
    return;
  }
  st_.dt.dt = st_.dt.viscous;
  st_.dt.limit = StepLimit::viscous;
  if (st_.dt.acoustic < st_.dt.dt) {
    st_.dt.dt = st_.dt.acoustic;
    st_.dt.limit = StepLimit::acoustic;
  }
  if (st_.dt.force < st_.dt.dt) {
    st_.dt.dt = st_.dt.force;
    st_.dt.limit = StepLimit::force;
  }
  st_.dt.dt = std::min(st_.dt.dt, limit_to);
  if (!cells_.empty()) {
    double limit = cells_.front().dt_limit();
    for (const CellCoupling& c : cells_) limit = std::min(limit, c.dt_limit());
    st_.dt.membrane = par_.sph.cfl_membrane * limit;
    st_.dt.substeps = std::max(1, static_cast<int>(std::ceil(st_.dt.dt / st_.dt.membrane)));
  }
}

void Simulation::step() {
  if (implicit()) {
    step_implicit();
    return;
  }
  const double dt = st_.dt.dt;
  const double half = 0.5 * dt;
  const double length = channel_.length();
  double v2max = 0.0;
  // Störmer-Verlet with the density as a coordinate: kick v to the half step,
  // drift x, advance ρ a whole step with the half-step velocities (continuity
  // pass), then the pressure of the new density kicks v to the full step. (Two
  // half kicks of ρ, each with the rate of the pass that also gave the
  // pressure, made the velocity-density pair a forward-Euler oscillator whose
  // acoustic modes grow by (ω Δt)²/2 a step: viscosity and δ-SPH damped it at
  // the default sound speed, not at 10 times it; docs/STABILITY.md.)
#pragma omp parallel for schedule(static) reduction(max : v2max)
  for (int i = 0; i < n_moving_; ++i) {
    p_.vx[i] += half * p_.ax[i];
    p_.vy[i] += half * p_.ay[i];
    if (p_.kind[i] == Kind::membrane) continue;  // drifted by the membrane substeps below
    double x = p_.x[i] + dt * p_.vx[i] + p_.sx[i];
    if (x >= length)
      x -= length;
    else if (x < 0.0)
      x += length;
    p_.x[i] = x;
    p_.y[i] += dt * p_.vy[i] + p_.sy[i];
    v2max = std::max(v2max, p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i]);
  }
  double vmax = std::sqrt(v2max);
  if (!cells_.empty()) vmax = std::max(vmax, CellCoupling::advance_all(cells_, p_, dt, st_.dt.substeps, par_.contact));
  st_.displacement_bound += vmax * dt + st_.shift_max;
  if (2.0 * st_.displacement_bound > num_.skin) rebuild_lists();
  extrapolate_walls(WallFields::velocities);
  continuity();
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n_moving_; ++i) p_.rho[i] += dt * p_.drho[i];
  equation_of_state();
  hold_fluid_volume();
  extrapolate_walls(WallFields::pressures);
  compute_interactions();
  // Second kick.
  v2max = 0.0;
#pragma omp parallel for schedule(static) reduction(max : v2max)
  for (int i = 0; i < n_moving_; ++i) {
    p_.vx[i] += half * p_.ax[i];
    p_.vy[i] += half * p_.ay[i];
    v2max = std::max(v2max, p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i]);
  }
  st_.v2max = v2max;
  st_.time += dt;
  ++st_.steps;
  choose_dt(std::numeric_limits<double>::infinity());
  compute_shift(st_.dt.dt);
}

void Simulation::advance_to(double t) {
  while (st_.time < t * (1.0 - 1e-12)) {
    choose_dt(t - st_.time);
    // A step that collapsed far below the viscous bound means a force has
    // blown up: stop here and let check() say so, instead of crawling on.
    if (st_.dt.dt < kCollapse * num_.dt_viscous && t - st_.time > kCollapse * num_.dt_viscous) return;
    step();
    if (solve_failure_) return;
  }
}

FlowDiagnostics Simulation::diagnostics() const {
  FlowDiagnostics d;
  double umax = -std::numeric_limits<double>::infinity(), usum = 0.0, ke = 0.0, derr = 0.0;
  int nf = 0;
#pragma omp parallel for schedule(static) reduction(max : umax, derr) reduction(+ : usum, ke, nf)
  for (int i = 0; i < n_moving_; ++i) {
    ke += 0.5 * num_.mass * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i]);
    derr = std::max(derr, std::abs(p_.rho[i] / num_.rho0 - 1.0));
    if (p_.kind[i] == Kind::membrane) continue;
    umax = std::max(umax, p_.vx[i]);
    usum += p_.vx[i];
    ++nf;
  }
  d.u_max = umax;
  d.u_mean = nf > 0 ? usum / nf : 0.0;
  d.kinetic_energy = ke;
  d.max_density_error = derr;
  return d;
}

SimulationState Simulation::state() const {
  SimulationState s;
  s.step = st_;
  s.particles = p_;
  s.start = lists_.start;
  s.index = lists_.index;
  s.wall_start = lists_.wall_start;
  s.wall_index = lists_.wall_index;
  // Every cell's nodes side by side (one cell: its nodes, as before several).
  int cols = 0;
  for (const CellCoupling& c : cells_) cols += c.node_count();
  s.membrane.resize(2, cols);
  cols = 0;
  for (const CellCoupling& c : cells_) {
    s.membrane.middleCols(cols, c.node_count()) = c.positions();
    cols += c.node_count();
  }
  return s;
}

// A state from a file is checked before it is used: what would index out of
// range, convert a NaN or leave the walls must be refused here, not met in a
// step (a damaged or hand-edited checkpoint; tests/fuzz/fuzz_checkpoint_reader).
void Simulation::validate(const SimulationState& s) const {
  auto refuse = [](const std::string& why) { throw std::invalid_argument(why); };
  if (s.particles.size() != p_.size() || static_cast<int>(s.start.size()) != n_moving_ + 1 ||
      static_cast<int>(s.wall_start.size()) != wall_count() + 1 ||
      s.membrane.cols() != n_moving_ - num_.fluid_particles) {
    refuse("the state belongs to another scene (particle or membrane node counts differ)");
  }
  const ParticleArrays& q = s.particles;
  const auto n = static_cast<std::size_t>(q.size());
  for (const auto* a : q.reals()) {
    if (a->size() != n) refuse("particle arrays of different lengths");
    if (!std::all_of(a->begin(), a->end(), [](double v) { return std::isfinite(v); }))
      refuse("a particle value is not finite");
  }
  if (q.kind.size() != n || q.id.size() != n) refuse("particle kinds or ids have the wrong length");
  const double length = channel_.length();
  const double y_bound = 0.5 * channel_.inlet_height() + 2.0 * num_.support;
  std::vector<char> seen(n, 0);
  int nodes = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool wall = static_cast<int>(i) >= n_moving_;
    const auto k = static_cast<unsigned>(q.kind[i]);
    if (k > static_cast<unsigned>(Kind::wall) || wall != (q.kind[i] == Kind::wall)) refuse("a particle of no kind");
    if (wall && (q.x[i] != p_.x[i] || q.y[i] != p_.y[i] || q.id[i] != p_.id[i])) refuse("a wall particle has moved");
    if (!(q.x[i] >= 0.0 && q.x[i] < length && std::abs(q.y[i]) <= y_bound)) refuse("a particle outside the channel");
    if (!(q.rho[i] > 0.0)) refuse("a particle of density <= 0");
    if (q.id[i] < 0 || static_cast<std::size_t>(q.id[i]) >= n || seen[static_cast<std::size_t>(q.id[i])]++)
      refuse("particle ids are not a permutation");
    if (q.kind[i] == Kind::membrane) {
      ++nodes;
      if (q.id[i] < num_.fluid_particles || q.id[i] >= n_moving_)
        refuse("a membrane particle that is no node of a cell");
    } else if (!wall) {
      // A fluid particle keeps the kind it was made with: cytoplasm of its cell, or plasma.
      const int id = q.id[i];
      if (id >= num_.fluid_particles ||
          (q.kind[i] == Kind::cytoplasm) != (owner_by_id_[static_cast<std::size_t>(id)] >= 0))
        refuse("a fluid particle of another kind than it was made with (plasma or its cell's cytoplasm)");
    }
  }
  if (nodes != n_moving_ - num_.fluid_particles) refuse("the membrane particles are not the cells' nodes");
  if (!s.membrane.allFinite()) refuse("a membrane node position is not finite");
  // Neighbour lists in CSR form: offsets from 0 to the index length, never
  // decreasing; moving particles see any particle, walls moving ones only.
  auto csr = [&](const std::vector<int>& st, const std::vector<int>& idx, int limit, int self_offset) {
    if (st.front() != 0 || static_cast<std::size_t>(st.back()) != idx.size() || !std::is_sorted(st.begin(), st.end())) {
      refuse("the neighbour lists are inconsistent");
    }
    for (std::size_t a = 0; a + 1 < st.size(); ++a) {
      for (int k = st[a]; k < st[a + 1]; ++k) {
        const int j = idx[static_cast<std::size_t>(k)];
        if (j < 0 || j >= limit || j == static_cast<int>(a) + self_offset) refuse("a neighbour index out of range");
      }
    }
  };
  csr(s.start, s.index, p_.size(), 0);
  csr(s.wall_start, s.wall_index, n_moving_, n_moving_);
  const StepState& t = s.step;
  const TimeStep& d = t.dt;
  if (!(std::isfinite(t.time) && t.time >= 0.0 && t.steps >= 0 && t.rebuilds >= 0 && std::isfinite(d.dt) &&
        d.dt > 0.0 && d.substeps >= 1 && d.substeps <= 1000000 && std::isfinite(t.displacement_bound) &&
        t.displacement_bound >= 0.0 && std::isfinite(t.v2max) && std::isfinite(t.a2max) && std::isfinite(t.dt_prev) &&
        t.dt_prev >= 0.0)) {
    refuse("the step counters or the time step are out of range");
  }
}

void Simulation::restore(const SimulationState& s) {
  validate(s);
  st_ = s.step;
  p_ = s.particles;
  lists_.start = s.start;
  lists_.index = s.index;
  lists_.wall_start = s.wall_start;
  lists_.wall_index = s.wall_index;
  int col = 0;
  for (CellCoupling& c : cells_) {
    c.set_positions(s.membrane.middleCols(col, c.node_count()));
    c.map_particles(p_, n_moving_);
    col += c.node_count();
  }
  CellCoupling::add_contacts(cells_, par_.contact);
  update_owners();
  // ∇C is derived data of the last interaction pass; recompute it as the
  // uninterrupted run has it (the pass is a pure function of the state). The
  // pass also sets a2max, which for the implicit scheme is the last step's
  // net acceleration instead: keep the state's.
  const std::vector<double> ax = p_.ax, ay = p_.ay, drho = p_.drho;
  const double a2max = st_.a2max;
  equation_of_state();
  extrapolate_walls();
  pair_kernels();
  compute_interactions();
  p_.ax = ax;
  p_.ay = ay;
  p_.drho = drho;
  st_.a2max = a2max;
}

std::optional<CellDiagnostics> Simulation::cell_diagnostics() const {
  if (cells_.empty()) return std::nullopt;
  return cells_.front().diagnostics(p_, channel_);
}

Eigen::Vector2d Simulation::probe_velocity(const Eigen::Vector2d& q) const {
  const double length = channel_.length();
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (int i = 0; i < p_.size(); ++i) {
    const double rx = min_image(q.x() - p_.x[i], length);
    const double ry = q.y() - p_.y[i];
    const double r = std::hypot(rx, ry);
    if (r >= kernel_.support()) continue;
    const double w = kernel_.w(r) * num_.mass / p_.rho[i];
    sw += w;
    sx += w * p_.vx[i];
    sy += w * p_.vy[i];
  }
  return sw > 0.0 ? Eigen::Vector2d(sx / sw, sy / sw) : Eigen::Vector2d::Zero();
}

double Simulation::volume_flux(double x, int n) const {
  const double half = channel_.half_height(x);
  const double dy = 2.0 * half / n;
  double q = 0.0;
  for (int k = 0; k < n; ++k) q += probe_velocity({x, -half + (k + 0.5) * dy}).x() * dy;  // midpoint rule
  return q;
}

std::string Simulation::step_factors_note() const {
  const cases::SphParams defaults;
  const cases::SphParams& s = par_.sph;
  std::string raised;
  auto add = [&](const char* key, double value, double standard) {
    if (value <= standard * (1 + 1e-12)) return;
    char b[96];
    std::snprintf(b, sizeof b, "%s%s = %g (default %g)", raised.empty() ? "" : ", ", key, value, standard);
    raised += b;
  };
  if (implicit()) {
    add("sph.cfl_advective", s.cfl_advective, defaults.cfl_advective);
  } else {
    add("sph.cfl_acoustic", s.cfl_acoustic, defaults.cfl_acoustic);
    add("sph.cfl_viscous", s.cfl_viscous, defaults.cfl_viscous);
  }
  add("sph.cfl_force", s.cfl_force, defaults.cfl_force);
  add("sph.cfl_membrane", s.cfl_membrane, defaults.cfl_membrane);
  if (!raised.empty()) return "the case raises " + raised + "; rerun with the defaults";
  return "rerun with a smaller step (halve sph.cfl_" + std::string(to_string(st_.dt.limit)) +
         ") and report the case if the defaults blow up";
}

std::optional<cases::Failure> Simulation::check() const {
  auto at = [&](int i, std::string what) {
    return cases::Failure{std::move(what), st_.time, st_.steps, p_.id[i], {p_.x[i], p_.y[i]}};
  };
  if (solve_failure_) return solve_failure_;
  for (int i = 0; i < n_moving_; ++i) {
    if (!std::isfinite(p_.x[i]) || !std::isfinite(p_.y[i]) || !std::isfinite(p_.vx[i]) || !std::isfinite(p_.vy[i]) ||
        !std::isfinite(p_.rho[i])) {
      return at(i, "non-finite position, velocity or density");
    }
  }
  if (st_.dt.dt < kCollapse * num_.dt_viscous) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "time step collapsed to %.3g s (limit: %s), a force has blown up", st_.dt.dt,
                  std::string(to_string(st_.dt.limit)).c_str());
    int worst = 0;
    for (int i = 0; i < n_moving_; ++i) {
      if (p_.ax[i] * p_.ax[i] + p_.ay[i] * p_.ay[i] > p_.ax[worst] * p_.ax[worst] + p_.ay[worst] * p_.ay[worst])
        worst = i;
    }
    return at(worst, buf);
  }
  // The weakly compressible model is built for |Δρ/ρ0| ≈ 1 %. A density
  // error past 5 % that was already past 2.5 % at the previous check stops
  // the run here, before the density fails (20 %, below), with what went
  // wrong. How fast it rose tells which: a pressure the sound speed cannot
  // carry (a stiff cell jammed in the stenosis, a lubrication film) builds on
  // the flow's time scale, hundreds of steps; a numerical blow-up (a step
  // beyond the scheme's stability bounds) grows geometrically, by percents
  // per step. Past 1 % per step (a doubling in under 70 steps) it is a blow-up.
  {
    int worst = 0;
    double err = 0.0;
    for (int i = 0; i < n_moving_; ++i) {
      const double e = std::abs(p_.rho[i] / num_.rho0 - 1.0);
      if (e > err) {
        err = e;
        worst = i;
      }
    }
    const double before = last_density_error_;
    const bool rewound = st_.steps < last_check_steps_;  // a restored earlier state: no rate to compare
    const long steps_between = std::max(1L, st_.steps - last_check_steps_);
    last_density_error_ = err;
    last_check_steps_ = st_.steps;
    if (err > 0.05 && err <= 0.2 && before > 0.025 && !rewound) {
      const double growth_per_step = std::pow(err / before, 1.0 / static_cast<double>(steps_between)) - 1.0;
      const double sd = channel_.signed_distance({p_.x[worst], p_.y[worst]});
      std::string where = p_.kind[worst] == Kind::cytoplasm ? "cytoplasm (inside the cell)" : "plasma";
      if (p_.kind[worst] == Kind::membrane) where = "membrane";
      char buf[1024];
      if (growth_per_step > 0.01) {
        std::snprintf(buf, sizeof buf,
                      "numerical blow-up: the density error grew from %.1f %% to %.1f %% in %ld steps (%.1f %% per "
                      "step, geometric growth, not a pressure building up) in the %s %.3g um from the wall. The time "
                      "step %.3g s (set by the %s bound) is beyond what the %s scheme holds here: %s",
                      100 * before, 100 * err, steps_between, 100 * growth_per_step, where.c_str(), sd * 1e6, st_.dt.dt,
                      std::string(to_string(st_.dt.limit)).c_str(), implicit() ? "implicit" : "explicit",
                      step_factors_note().c_str());
        return at(worst, buf);
      }
      const double dp = std::abs(p_.p[worst] - num_.background_pressure);
      const double c_needed = std::sqrt(dp / (0.01 * num_.rho0));
      // The combined stress grid (docs/STABILITY.md) found a second cause
      // inside the cell: at a spacing well above the membrane's node spacing
      // the few cytoplasm particles' density grows by itself (from 0.1 % to
      // 5 % in 0.03 ms, the cell still at its rest shape), which refining
      // cures as well as a larger c0 does.
      std::string coarse;
      const cases::MembraneSpec* own =
          p_.kind[worst] == Kind::cytoplasm ? &cells_[static_cast<std::size_t>(owner(worst))].spec() : nullptr;
      if (own != nullptr && num_.spacing > 1.25 * own->l0) {
        const auto inside = std::count(p_.kind.begin(), p_.kind.begin() + n_moving_, Kind::cytoplasm);
        char c[240];
        std::snprintf(c, sizeof c,
                      "; or, if the cell is not squeezed, the cytoplasm's own density growing at this spacing "
                      "(%.3g um, above the membrane's node spacing %.3g um; %ld particles inside): refine "
                      "sph.spacing to %.2g um or less",
                      num_.spacing * 1e6, own->l0 * 1e6, static_cast<long>(inside), 1.25 * own->l0 * 1e6);
        coarse = c;
      }
      std::snprintf(buf, sizeof buf,
                    "the flow left the weakly compressible model: density %.1f %% off rho0 (%.1f %% at the previous "
                    "check, %ld steps before: a steady rise, not a blow-up) in the %s %.3g um from the wall, pressure "
                    "%.3g Pa; the sound speed c0 = %.3g m/s keeps density within 1 %% only up to rho0 c0^2 / 100 = "
                    "%.3g Pa (a stiff cell jammed in the stenosis or a thin lubrication film builds more). Rerun with "
                    "sph.sound_speed = \"%.2g m/s\" or more (holds this pressure at 1 %%; the time step shrinks by "
                    "%.2g), or with the IB reference (--method ib), which is incompressible%s",
                    100 * err, 100 * before, steps_between, where.c_str(), sd * 1e6, dp, num_.c0,
                    0.01 * num_.rho0 * num_.c0 * num_.c0, c_needed, c_needed / num_.c0, coarse.c_str());
      return at(worst, buf);
    }
  }
  for (int i = 0; i < n_moving_; ++i) {
    const double v = std::hypot(p_.vx[i], p_.vy[i]);
    if (v > num_.c0) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "particle speed %.3g m/s exceeds the sound speed %.3g m/s", v, num_.c0);
      return at(i, buf);
    }
    const double dev = p_.rho[i] / num_.rho0 - 1.0;
    // Weakly compressible means |Δρ/ρ0| ~ Ma² = 1 %; 20 % is a failed run.
    if (std::abs(dev) > 0.2) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "density %.4g kg/m^3 is %.0f %% off rho0", p_.rho[i], 100 * dev);
      return at(i, buf);
    }
  }
  // The first particle inside a wall, in index order (the same one at every thread count).
  int inside = n_moving_;
#pragma omp parallel for schedule(static) reduction(min : inside)
  for (int i = 0; i < n_moving_; ++i)
    if (i < inside && channel_.signed_distance({p_.x[i], p_.y[i]}) < 0.0) inside = i;
  if (inside < n_moving_) {
    const double sd = channel_.signed_distance({p_.x[inside], p_.y[inside]});
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s particle %.3g um inside the wall",
                  p_.kind[inside] == Kind::membrane ? "membrane" : "fluid", -sd * 1e6);
    return at(inside, buf);
  }
  const bool several = cells_.size() > 1;
  for (std::size_t ci = 0; ci < cells_.size(); ++ci) {
    const CellCoupling& cell = cells_[ci];
    const auto& x = cell.positions();
    const std::string which = several ? " of cell " + std::to_string(ci) : std::string();
    if (const auto& f = cell.fold()) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "membrane fold%s: turning angle %.1f deg at node %d", which.c_str(),
                    f->angle * 180 / std::numbers::pi, f->node);
      return cases::Failure{buf, st_.time, st_.steps, cell.first_id() + f->node, x.col(f->node)};
    }
    if (const auto cross = membrane::self_intersection(x)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "membrane%s intersects itself: segments at nodes %d and %d cross", which.c_str(),
                    cross->first, cross->second);
      return cases::Failure{buf, st_.time, st_.steps, cell.first_id() + cross->first, x.col(cross->first)};
    }
    // The cell's area is held by the incompressible cytoplasm and the area
    // term; a drift past 5 % means fluid leaks through the membrane. The
    // perimeter may stretch physically, but not by a quarter.
    const double area = membrane::area(x);
    const double perimeter = membrane::perimeter(x);
    const double area_target = cell.spec().area_target();
    const double perimeter_rest = cell.spec().nodes * cell.spec().l0;
    if (std::abs(area / area_target - 1.0) > 0.05 || std::abs(perimeter / perimeter_rest - 1.0) > 0.25 ||
        !std::isfinite(area)) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "cell%s area %.4g um^2 (target %.4g) or perimeter %.4g um (rest %.4g) out of bounds",
                    several ? (" " + std::to_string(ci)).c_str() : "", area * 1e12, area_target * 1e12, perimeter * 1e6,
                    perimeter_rest * 1e6);
      const Eigen::Vector2d c = membrane::centroid(x);
      return cases::Failure{buf, st_.time, st_.steps, cell.first_id(), c};
    }
    // Two cells' membranes crossing: the contact law failed to keep them apart.
    for (std::size_t cj = ci + 1; cj < cells_.size(); ++cj) {
      const membrane::Nodes& y = cells_[cj].positions();
      if (const auto cross = membrane::periodic_ring_crossing(x, y, channel_.length())) {
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "the membranes of cells %zu and %zu cross (segments at node %d of cell %zu and node %d of "
                      "cell %zu)",
                      ci, cj, cross->first, ci, cross->second, cj);
        return cases::Failure{buf, st_.time, st_.steps, cell.first_id() + cross->first, x.col(cross->first)};
      }
    }
  }
  if (!cells_.empty() && !immersed_) {
    // Plasma inside a cell, or cytoplasm outside its own: a particle crossed a
    // membrane (immersed markers let fluid pass, as in IB: no check).
    std::vector<Eigen::Vector4d> boxes;
    for (const CellCoupling& c : cells_) boxes.push_back(c.bounds());
    auto inside_of = [&](int i, std::size_t c) {
      const Eigen::Vector4d& box = boxes[c];
      const double xs = cases::nearest_image(p_.x[i], 0.5 * (box(0) + box(2)), channel_.length());
      const bool near = xs > box(0) && xs < box(2) && p_.y[i] > box(1) && p_.y[i] < box(3);
      return near && cells_[c].contains(p_.x[i], p_.y[i]);
    };
    for (int i = 0; i < n_moving_; ++i) {
      const Kind k = p_.kind[i];
      if (k == Kind::membrane) continue;
      if (k == Kind::cytoplasm) {
        const int own_cell = owner(i);
        const auto own = static_cast<std::size_t>(std::max(own_cell, 0));
        if (own_cell < 0 || !inside_of(i, own))
          return at(i, several ? "a cytoplasm particle crossed the membrane out of cell " + std::to_string(own)
                               : std::string("a cytoplasm particle crossed the membrane out of the cell"));
        continue;
      }
      for (std::size_t c = 0; c < cells_.size(); ++c) {
        if (inside_of(i, c))
          return at(i, several ? "a plasma particle crossed the membrane into cell " + std::to_string(c)
                               : std::string("a plasma particle crossed the membrane into the cell"));
      }
    }
  }
  return std::nullopt;
}

}  // namespace rbc::sph
