#pragma once
/// \file
/// \brief The scene: everything a solver needs, as plain SI structs with defaults.
///
/// Built only by the case reader (reader.hpp), which checks every value; the
/// solvers take it by `const&` and never see a file or a unit.

#include <optional>
#include <string>
#include <vector>

namespace rbc::cases {

enum class ChannelShape { straight, stenosis };

/// \brief Channel geometry (MODEL.md §4). Lengths in m.
struct ChannelParams {
  ChannelShape shape = ChannelShape::stenosis;
  double length = 45e-6;          ///< L, periodic length in x
  double height_inlet = 9.8e-6;   ///< h1
  double height_outlet = 9.8e-6;  ///< h2
  double l1 = 4.9e-6, l2 = 19.6e-6, l3 = 0.6e-6, l4 = 9.7e-6;
  double r1 = 3.7e-6, r2 = 3.7e-6, r3 = 3.7e-6, r4 = 3.7e-6;
  std::optional<double> throat_height;  ///< h3 when given; then the radii are derived
};

/// \brief Newtonian plasma and cytoplasm (MODEL.md §2).
struct FluidParams {
  double density = 1000.0;              ///< ρ, kg/m³
  double viscosity = 1.0e-3;            ///< μ of plasma, Pa·s
  double cytoplasm_viscosity = 1.0e-3;  ///< μ inside the cell, Pa·s
};

/// \brief Driving (MODEL.md §3).
struct DrivingParams {
  double pressure_gradient = 1e7;  ///< G, Pa/m, applied as the body force G/ρ along +x
  double top_wall_velocity = 0.0;  ///< x-velocity of the upper wall (plane Couette), m/s
};

/// \brief The cell (MODEL.md §1). Absent from a scene without a cell.
struct MembraneSpec {
  int nodes = 88;
  double radius = 2.8e-6;                    ///< R0 of the initial circle
  double kl = 5e-8;                          ///< J/m
  double kb = 5e-10;                         ///< J/m
  double ks = 1e-5;                          ///< J/m
  double l0 = 0.2e-6;                        ///< m
  double area_ratio = 0.55;                  ///< s_e / (π R0²)
  double x0 = 4.9e-6;                        ///< centroid x of the placed rest shape
  double y0 = 0.0;                           ///< centroid y
  double rest_force_tolerance = 1e-9;        ///< rest shape converged at max|F| < tol · K_l/l0
  [[nodiscard]] double area_target() const;  ///< s_e = area_ratio · π R0²
};

/// \brief How [cell_layout] generates many cells from the [membrane] values.
enum class CellArrangement { train, random };
struct CellLayout {
  CellArrangement arrangement = CellArrangement::train;
  int count = 0;               ///< number of cells; 0: from area_fraction
  double area_fraction = 0.0;  ///< 2D haematocrit: the cells' area Σ s_e over the channel's area (count = 0)
  double spacing = 0.0;        ///< train: centroid distance along x; 0: L / count (evenly over the period)
  double x0 = 0.0;             ///< train: centroid x of the first cell (default: geometry.l1)
  double y0 = 0.0;             ///< train: centroid y of every cell
  long long seed = 1;          ///< random: seed of the placement (the same seed, the same cells)
  /// random: the least distance the placement keeps between a cell and a
  /// wall. One value for both methods, so that SPH and IB place the same
  /// cells; each method refuses a value below its own need (SPH: one
  /// spacing; IB: half a cell of its mesh).
  double wall_clearance = 1e-6;
};

/// \brief The membrane–membrane contact between different cells (the same
/// law in both methods, shared_membrane/contact.hpp): a node closer than
/// `range` to another cell's segment is pushed off it with the force
/// strength · (1 − d/range)² per unit depth, the reaction shared by the
/// segment's two nodes.
struct ContactParams {
  double range = 0.2e-6;   ///< m
  double strength = 5e-4;  ///< N/m, the force at contact (d = 0)
};

/// \brief Time span and sampling.
struct TimeParams {
  double end = 0.0;               ///< s
  double sample_interval = 5e-6;  ///< time-series sampling, s
  double field_interval = 5e-5;   ///< field snapshots, s
};

/// \brief What to write.
struct OutputParams {
  bool fields = true;
  bool plots = true;
  std::vector<double> shape_times;    ///< times at which cell shapes are kept, s
  double profile_time = 0.0;          ///< time of the u(y) profile, s (0: end)
  double checkpoint_interval = 5e-5;  ///< s between checkpoints (0: only at the end and on a signal)
};

/// \brief SPH numerical settings.
/// \brief SPH time integration: explicit kick–drift–kick (step bounded by sound
/// and viscosity) or implicit (viscosity and pressure solved, step bounded by the flow).
enum class SphIntegration { explicit_, implicit };

/// \brief How SPH applies the pressure gradient G: as the body force G/ρ
/// (MODEL.md §3), or as the source describes it, a pressure G·(L − x) given to
/// every particle from its x position and felt through the momentum equation's
/// pressure term (docs/REPRODUCTION.md): on every particle, walls included, or
/// on the fluid and membrane particles only (wall particles keep the pressure
/// extrapolated from the fluid's equation of state).
enum class SphDriving { body_force, particle_pressure, particle_pressure_fluid };

/// \brief How SPH couples the membrane to the fluid: its nodes as SPH
/// particles of the fluid (the source's model), or as massless markers
/// immersed in an uncut fluid, moved with the fluid's kernel mean and their
/// forces spread with the same kernel (IB with SPH's kernel; implicit only;
/// docs/BENCHMARKS.md 17 part 6).
enum class SphCoupling { particles, immersed };

/// \brief The speed in particle shifting's dr = -A h U dt grad C: each
/// particle's own |v| (Lind et al. 2012, Skillen et al. 2013), or the flow's
/// expected peak speed u_ref for every particle (the global velocity scale of
/// delta+-SPH, Sun et al. 2017), with the fluid's volume held (docs/BENCHMARKS.md
/// 17 part 9).
enum class SphShiftSpeed { local, reference };

/// sph.viscous_correction: "none" (the Morris / Hu–Adams viscous term as the
/// source has it) or "moment" (each pair's coefficient weighted so that the
/// term is exact on quadratic velocity fields for the particles' own
/// arrangement; implicit scheme only; docs/BENCHMARKS.md, the flow rows).
enum class SphViscousCorrection { none, moment };

struct SphParams {
  double spacing = 0.2e-6;            ///< initial lattice spacing dx, m
  double smoothing_ratio = 1.5;       ///< h / dx (cubic spline, support 2h = 3 dx)
  std::optional<double> sound_speed;  ///< c0, m/s; default from the 1 % density-variation criterion
  double background_pressure = 0.0;   ///< p_b, Pa, added to the equation of state
  double cfl_acoustic = 0.25;
  double cfl_viscous = 0.125;
  double cfl_force = 0.25;
  double cfl_membrane = 1.0;   ///< membrane substep as a fraction of 1/ω_max (velocity Verlet is stable below 2)
  bool wall_repulsion = true;  ///< the source's pairwise wall repulsion (penetration control)
  double shifting = 2.0;       ///< particle-shifting coefficient A (0: off)
  SphShiftSpeed shifting_speed = SphShiftSpeed::reference;  ///< sph.shifting_speed (the default since 2026-12-21)
  double density_diffusion = 0.1;                           ///< δ of the δ-SPH density diffusion (0: off)
  SphViscousCorrection viscous_correction = SphViscousCorrection::none;  ///< sph.viscous_correction
  int threads = 0;                                                       ///< 0: all cores
  SphIntegration integration = SphIntegration::implicit;  ///< the default since 2026-12-20 (BENCHMARKS 9, 14)
  SphDriving driving = SphDriving::body_force;            ///< explicit integration only, but for body_force
  double cfl_advective = 0.25;                            ///< implicit: time-step factor on h/|u|max
  double solver_tolerance = 1e-6;                         ///< implicit: relative residual of the linear solves
  /// implicit: each membrane node tied to the fluid around it by a friction
  /// this many times its own viscous coupling (0: free nodes; BENCHMARKS §17 part 5)
  double membrane_tie = 0.0;
  /// sph.membrane_coupling; the default since 2026-12-21, where the scene
  /// allows it (the reader falls back to particles for the explicit scheme,
  /// a viscosity contrast or a tie; BENCHMARKS §17 part 10)
  SphCoupling coupling = SphCoupling::immersed;
};

enum class IbCoupling { explicit_, semi_implicit };
enum class IbDriving { periodic_body_force, pressure_inlet };

/// \brief Immersed-boundary (deal.II) numerical settings.
struct IbParams {
  int cells_across = 4;           ///< coarse cells over the inlet height (cells along x are square-ish)
  int refinement = 2;             ///< global refinements of the coarse channel mesh
  int membrane_refinement = 0;    ///< extra refinement levels within membrane_band of the membrane
  double membrane_band = 1.5e-6;  ///< m: half-width of the refined band (re-fitted as the cell moves)
  int degree = 2;                 ///< velocity degree of Taylor–Hood Q(k)/Q(k−1)
  double time_step = 1e-6;        ///< s (semi-implicit coupling: ~350x the explicit limit here)
  IbCoupling coupling = IbCoupling::semi_implicit;
  IbDriving driving = IbDriving::periodic_body_force;
  bool convection = true;    ///< Navier–Stokes convective term (explicit)
  bool wall_contact = true;  ///< the contact law ([contact]) between every membrane node and the walls
  /// N/m: the walls' contact force at touching, when it differs from the
  /// cells' (contact.strength); unset, the walls take contact.strength.
  std::optional<double> wall_contact_strength;
  /// N/m: the strength the walls' contact uses.
  [[nodiscard]] double wall_strength(const ContactParams& c) const {
    return wall_contact_strength.value_or(c.strength);
  }
};

/// \brief What a run may use of the machine.
struct ResourceParams {
  double memory_gib = 0.0;  ///< memory budget in GiB; 0: half of the machine's physical memory
};

/// \brief A one-parameter study: the same case run once per value.
struct StudyParams {
  std::string parameter;            ///< a case key, e.g. "membrane.kb"
  std::vector<std::string> values;  ///< values as they would be given to --set
};

/// \brief Everything one run needs.
struct Scene {
  std::string name = "unnamed";
  std::string description;
  std::string source_file;  ///< where it was read from
  ChannelParams channel;
  FluidParams fluid;
  DrivingParams driving;
  /// The cell, or with `cells` or `cell_layout` the values every cell starts from.
  std::optional<MembraneSpec> membrane;
  /// [[cells]]: one complete spec per cell (the [membrane] values, then the cell's own keys).
  std::vector<MembraneSpec> cells;
  std::optional<CellLayout> cell_layout;  ///< [cell_layout]: many cells generated (cases/cell.hpp place_cells)
  ContactParams contact;
  TimeParams time;
  OutputParams output;
  SphParams sph;
  IbParams ib;
  ResourceParams resources;
  std::optional<StudyParams> study;
};

}  // namespace rbc::cases
