#pragma once
/// \file
/// \brief Weakly compressible SPH in a periodic channel (MODEL.md §2–4, §7).
///
/// Continuity density with δ-SPH diffusion (Molteni & Colagrossi 2009),
///
///   dρ_i/dt = ρ_i Σ_j V_j v_ij·∇_i W_ij + 2 δ h c0 Σ_{j fluid} (ρ_i − ρ_j) V_j (1/r) ∂W/∂r,
///
/// linear equation of state p = c0² (ρ − ρ0) + p_b, the momentum equation of Adami,
/// Hu & Adams (JCP 231, 2012; "Adami 2012"):
///
///   dv_i/dt = 1/m_i Σ_j (V_i² + V_j²) [ −p̃_ij ∇_i W_ij + η̃_ij v_ij (1/r_ij) ∂W/∂r ] + g      (A12 eq. 8)
///   p̃_ij = (ρ_j p_i + ρ_i p_j)/(ρ_i + ρ_j),  η̃_ij = 2 η_i η_j/(η_i + η_j)
///
/// and their generalised wall boundary condition: wall particles carry a
/// pressure extrapolated from the fluid including the body force, and the
/// mirrored velocity 2 u_wall − ũ for no slip (A12 eqs. 22–23), which also
/// enters the continuity equation and so resists penetration. Particles are
/// kept evenly spread by particle shifting (Skillen et al., CMAME 265, 2013):
/// δr_i = −A h |v_i| Δt ∇C_i with the anti-clumping weight 1 + 0.2 (W_ij/W(dx))⁴;
/// a particle at rest is never shifted. Time integration (sph.time_integration):
/// "implicit", the default (sph/src/implicit.cpp: viscosity, the stiff forces
/// and the pressure solved each step, BDF2, the step bounded by the flow), or
/// "explicit": kick–drift–kick (Störmer–Verlet) with the density advanced as a
/// coordinate, by the half-step velocities, before the pressure kick; adaptive step.

#include <rbc/cases/channel.hpp>
#include <rbc/cases/failure.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/io/record.hpp>
#include <rbc/sph/cell.hpp>
#include <rbc/sph/kernel.hpp>
#include <rbc/sph/linear_solver.hpp>
#include <rbc/sph/neighbours.hpp>
#include <rbc/sph/numbers.hpp>
#include <rbc/sph/particles.hpp>

#include <Eigen/Core>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rbc::sph {

/// \brief Which bound set the time step.
enum class StepLimit { acoustic, viscous, force, advective };
[[nodiscard]] std::string_view to_string(StepLimit l);

/// \brief The step limits of the last step (s) and the one that was taken.
struct TimeStep {
  double dt = 0.0;
  StepLimit limit = StepLimit::viscous;
  double acoustic = 0.0;   ///< cfl_acoustic · h / (c0 + |v|max)
  double viscous = 0.0;    ///< cfl_viscous · ρ0 h² / μ_max
  double force = 0.0;      ///< cfl_force · sqrt(h / |a|max)
  double advective = 0.0;  ///< implicit: cfl_advective · h / max(|v|max, u_ref)
  double membrane = 0.0;   ///< the membrane substep, cfl_membrane / ω_max (0 without a cell)
  int substeps = 1;        ///< membrane substeps per fluid step (multiple time stepping)
};

/// \brief Bulk flow numbers of the moving fluid.
struct FlowDiagnostics {
  double u_max = 0.0;              ///< largest x-velocity of a fluid particle, m/s
  double u_mean = 0.0;             ///< mean x-velocity of the fluid particles, m/s
  double kinetic_energy = 0.0;     ///< Σ ½ m v², J/m
  double max_density_error = 0.0;  ///< max |ρ/ρ0 − 1|
};

/// \brief Work of the implicit steps so far (not part of the state: a
/// resumed run counts from its start).
struct ImplicitStats {
  long steps = 0;
  long velocity_iterations = 0, pressure_iterations = 0;
  int velocity_max_iterations = 0, pressure_max_iterations = 0;
  double assemble_s = 0.0, velocity_s = 0.0, pressure_s = 0.0, total_s = 0.0;
};

/// \brief The scalars of a simulation's step-to-step state.
struct StepState {
  double time = 0.0;
  long steps = 0;
  int rebuilds = 0;                 ///< neighbour-list rebuilds so far
  double displacement_bound = 0.0;  ///< largest displacement since the last rebuild (bound)
  double v2max = 0.0, a2max = 0.0;  ///< largest |v|² and |a|² of the last step
  double shift_max = 0.0;           ///< largest particle shift of the next drift
  double dt_prev = 0.0;             ///< implicit integration: the last step (0: the next is the first, backward Euler)
  TimeStep dt;                      ///< the step to take next and its limits
};

/// \brief Everything that determines the future of a simulation: restoring it
/// continues bit for bit as if never interrupted (the neighbour lists are part
/// of it, since their order sets the order of every sum). Described once, by
/// describe(); save() and load() are its two readings.
struct SimulationState {
  StepState step;
  ParticleArrays particles;
  std::vector<int> start, index, wall_start, wall_index;
  Eigen::Matrix2Xd membrane;  ///< unwrapped node positions (0 columns without a cell)

  /// \brief Calls visit(name, member) for every member (the one table of the state).
  template <class State, class Visit>
  static void describe(State& s, Visit&& visit);
  /// \brief Into a checkpoint record, and back; load throws
  /// std::runtime_error for arrays of inconsistent length.
  void save(io::Record& r) const;
  [[nodiscard]] static SimulationState load(const io::Record& r);
};

/// \brief The scene's parameters a simulation uses, held once and never
/// changed (as deal.II's step-70 holds its parameter object).
struct Params {
  cases::SphParams sph;
  cases::FluidParams fluid;
  std::optional<cases::MembraneSpec> membrane;
  membrane::ContactLaw contact;  ///< between the membranes of different cells
};

/// \brief One SPH simulation of a scene.
class Simulation {
 public:
  explicit Simulation(const cases::Scene& scene);

  /// \brief Advances by one adaptive step.
  void step();
  /// \brief Advances until time() ≥ t (the last step is shortened to land on t).
  void advance_to(double t);

  [[nodiscard]] double time() const { return st_.time; }
  [[nodiscard]] long steps() const { return st_.steps; }
  [[nodiscard]] const ParticleArrays& particles() const { return p_; }
  [[nodiscard]] int moving_count() const { return n_moving_; }
  [[nodiscard]] int wall_count() const { return p_.size() - n_moving_; }
  [[nodiscard]] const TimeStep& last_step() const { return st_.dt; }
  [[nodiscard]] const SphNumbers& numbers() const { return num_; }
  [[nodiscard]] const cases::ChannelGeometry& channel() const { return channel_; }
  [[nodiscard]] int neighbour_rebuilds() const { return st_.rebuilds; }
  /// \brief The prescribed x-velocity of each wall particle (by wall index).
  [[nodiscard]] const std::vector<double>& wall_velocity_x() const { return wall_u_; }
  [[nodiscard]] bool implicit() const { return par_.sph.integration == cases::SphIntegration::implicit; }
  /// \brief sph.membrane_coupling = "immersed": the membrane nodes are markers constrained to the fluid.
  [[nodiscard]] bool immersed() const { return immersed_; }
  [[nodiscard]] const ImplicitStats& implicit_stats() const { return stats_; }
  /// \brief The cell (the first of several), or nullptr in a scene without one.
  [[nodiscard]] const CellCoupling* cell() const { return cells_.empty() ? nullptr : &cells_.front(); }
  /// \brief Every cell, in the scene's order (node ids follow it).
  [[nodiscard]] const std::vector<CellCoupling>& cells() const { return cells_; }
  [[nodiscard]] std::optional<CellDiagnostics> cell_diagnostics() const;
  /// \brief The cell a moving particle belongs to: its node's or its
  /// cytoplasm's cell, −1 for plasma (by particle index; follows the sorting).
  [[nodiscard]] int owner(int i) const { return owner_[static_cast<std::size_t>(i)]; }
  /// \brief Whether a moving particle of kind ki and cell owner_i and
  /// particle j are one fluid body, within which δ-SPH diffuses density: j
  /// moving, of kind ki, and for cytoplasm of the same cell (never across a
  /// membrane, nor between two cells' cytoplasms, nor into a wall). Takes i's
  /// values and the arrays so that the pair passes' inner loops keep them in
  /// registers and their raw pointers.
  [[nodiscard]] static bool one_body(Kind ki, int owner_i, const Kind* kind, const int* owner, int n_moving, int j) {
    // Without short circuits (kind and owner cover the walls too): the pair
    // passes ask it of pairs in no predictable order.
    return (j < n_moving) & (kind[j] == ki) & ((ki != Kind::cytoplasm) | (owner[j] == owner_i));
  }
  /// \brief The same by particle id (walls: −1).
  [[nodiscard]] int owner_of_id(int id) const;

  /// \brief The complete state, for a checkpoint.
  [[nodiscard]] SimulationState state() const;
  /// \brief Continues from a state of a simulation of the same scene; throws
  /// std::invalid_argument, and changes nothing, if the state does not fit the
  /// scene (counts, kinds, ids, walls, neighbour lists, finite values in the
  /// channel, step counters): see validate().
  void restore(const SimulationState& s);
  /// \brief Throws std::invalid_argument saying what of `s` cannot be restored here.
  void validate(const SimulationState& s) const;

  [[nodiscard]] FlowDiagnostics diagnostics() const;
  /// \brief Velocity at a point by Shepard-normalised SPH interpolation over
  /// fluid and wall particles (walls carry their no-slip ghost velocity, so
  /// the interpolant vanishes at a fixed wall). O(N): for probes, not for loops.
  [[nodiscard]] Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const;
  /// \brief Volume flux ∫ u dy through the section at x (n probe points).
  [[nodiscard]] double volume_flux(double x, int n = 200) const;
  /// \brief Checks the state for NaN/Inf, a steady rise of the density error past
  /// 5 % (the compressibility stop: it names the sound speed needed), density more
  /// than 20 % off ρ0, fluid or membrane inside a wall, a folded membrane
  /// (|θ| > 0.95π), cell area more than 5 % or perimeter more than 25 % off,
  /// plasma inside the cell or cytoplasm outside it. Returns the first failure.
  [[nodiscard]] std::optional<cases::Failure> check() const;

 private:
  void rebuild_lists();
  void equation_of_state();
  enum class WallFields { velocities, pressures, both };
  void extrapolate_walls(WallFields which = WallFields::both);
  /// The pass over all listed pairs that keeps those within the support with
  /// their kernel values (pair_j_, pair_w_, pair_f_ up to pair_end_) for
  /// compute_interactions() and the implicit assembly at the same positions;
  /// with Rates also the explicit step's dρ/dt (continuity and δ-SPH).
  template <bool Rates>
  void pair_pass();
  void continuity();    ///< pair_pass<true>
  void pair_kernels();  ///< pair_pass<false>, before an interaction pass that follows no continuity pass
  template <bool UniformViscosity, bool Repulsion, bool Viscous>
  void interactions_impl();
  /// One pass over all pairs: dv/dt and the concentration gradient.
  /// With implicit integration dv/dt leaves out viscosity (it is solved for).
  void compute_interactions();
  /// The implicit step (implicit.cpp): viscosity and the membrane's
  /// linearised force in one velocity solve, then the pressure.
  void step_implicit();
  /// The viscous (and membrane) system for the velocity predictor: (1/(βΔt) − L − βΔt J/m) v = v_h/(βΔt) + …,
  /// v_h in (vx, vy); the positions move by α2 (mx, my) + βΔt v.
  void assemble_velocity(double dt, double alpha2, Eigen::VectorXd& rhs);
  /// The pressure system; rhs is −(∇·v*)/Δt.
  void assemble_pressure(double dt, double dte, const Eigen::VectorXd& v, Eigen::VectorXd& rhs);
  /// The walls' kernel weights over their moving neighbours (wall_w_), once per step.
  void wall_weights();
  /// No-slip ghost velocities of the walls from a velocity vector (interleaved).
  void ghost_velocities(const Eigen::VectorXd& v, std::vector<double>& gx, std::vector<double>& gy) const;
  void compute_shift(double dt);
  void hold_fluid_volume();
  /// Keeps fluid off the membrane line: a repulsion between a fluid particle
  /// and a membrane segment closer than 0.4 dx, shared by the segment's nodes.
  void membrane_repulsion();
  void choose_dt(double limit_to);
  [[nodiscard]] double viscosity_of(Kind k) const;
  /// The viscosity of a pair of kinds, the harmonic mean 2 η_i η_j / (η_i + η_j)
  /// of their viscosities, each pair's division done once (a pair of kinds,
  /// not of particles); a wall takes the other particle's viscosity.
  struct PairViscosity {
    std::array<double, 16> eta{};
    [[nodiscard]] double operator()(Kind i, Kind j) const {
      return eta[4 * static_cast<std::size_t>(i) + static_cast<std::size_t>(j)];
    }
  };
  [[nodiscard]] PairViscosity pair_viscosity() const;

  cases::ChannelGeometry channel_;
  CubicSpline2D kernel_;
  SphNumbers num_;
  const Params par_;
  ParticleArrays p_;
  int n_moving_ = 0;
  std::vector<double> wall_u_;  ///< prescribed wall x-velocity, by wall index
  std::vector<CellCoupling> cells_;
  std::vector<int> owner_by_id_;  ///< by particle id: the cell of a cytoplasm or membrane particle, −1 otherwise
  std::vector<int> owner_;        ///< the same by particle index, every particle (set at every sort)
  void update_owners();
  NeighbourLists lists_;
  std::vector<double> grad_cx_, grad_cy_;  ///< ∇C_i of the last interaction pass
  /// The pairs within the support (pair_pass): particle i's are entries
  /// [lists_.start[i], pair_end_[i]), each with its neighbour j, W and
  /// (1/r) dW/dr, in the neighbour list's order with the skin's pairs left out.
  std::vector<int> pair_j_, pair_end_;
  std::vector<double> pair_w_, pair_f_;
  /// m/ρ of every particle, moving and wall, at the densities of the pass in
  /// progress: one division a particle instead of one a pair.
  std::vector<double> volume_;
  const double* update_volumes();
  /// The largest |ρ/ρ0 − 1| at the last check(): its compressibility stop
  /// needs the density error to have risen over two checks.
  mutable double last_density_error_ = 0.0;
  mutable long last_check_steps_ = 0;  ///< the step count at the last check()
  /// The time-step factors (sph.cfl_*) set above their defaults, named with
  /// both values, or what to lower if none is: for the blow-up message.
  [[nodiscard]] std::string step_factors_note() const;
  double w_dx_ = 0.0;  ///< W(dx), for the anti-clumping weight
  StepState st_;
  // Implicit integration: solvers, the last systems (kept to reuse their
  // storage) and what the solves cost.
  std::shared_ptr<const LinearSolver> velocity_solver_, pressure_solver_;
  VelocitySystem sys_vel_;
  std::vector<VelocitySystem::PairBlock> pairs_scratch_;  ///< each particle's wall-repulsion block (particle −1: none)
  /// sph.viscous_correction = "moment": each particle's A_i (xx, xy, yy), from this step's neighbours
  std::vector<std::array<double, 3>> viscous_moment_;
  SparseMatrix a_pre_;
  /// Row storage the assemblies write into before compressing (kept between
  /// steps: allocating and zeroing it each step cost more than filling it).
  struct RowBuffer {
    struct Entry {
      int col;
      double val;
    };
    std::vector<Entry> entries;
    std::vector<int> off, len;
    /// Sizes the row bounds for n rows (off[0] = 0; the assembly fills in the rest).
    void size_rows(int n) {
      off.resize(static_cast<std::size_t>(n) + 1);
      len.resize(static_cast<std::size_t>(n));
      off[0] = 0;
    }
    /// Grows the entries to the offsets' total; never shrinks or clears them
    /// (each is written before it is read).
    void fit_entries() {
      if (entries.size() < static_cast<std::size_t>(off.back())) entries.resize(static_cast<std::size_t>(off.back()));
    }
  } rows_vel_, rows_pre_;
  /// Wall a's moving neighbours inside the support: (index, W) at
  /// wall_start[a] + k, k < count[a], and their sum Σ W (derived each step).
  struct WallWeights {
    std::vector<int> count, index;
    std::vector<double> w, sum;
  } wall_w_;
  /// A fluid particle inside the membrane repulsion's range of segment (a, b),
  /// foot point at parameter t, unit normal n (segment to fluid) and the
  /// law's stiffness k (found by membrane_repulsion(); the implicit step
  /// puts −Δt ∂a/∂x of these contacts into its velocity matrix).
  struct MembraneContact {
    int fluid, a, b;
    double t, nx, ny, k;
  };
  std::vector<MembraneContact> contacts_;
  /// sph.membrane_coupling = "immersed": the nodes are massless markers in an
  /// uncut fluid (no fluid sum sees them; tied to the fluid's kernel mean).
  bool immersed_ = false;
  ImplicitStats stats_;
  std::optional<cases::Failure> solve_failure_;
};

}  // namespace rbc::sph
