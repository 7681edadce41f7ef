#pragma once
/// \file
/// \brief The numbers of an SPH scene (spacing, sound speed, step bounds,
/// particle counts) and what its run needs, derived from the scene alone:
/// nothing is built, so they answer at once for any input (`rbcflow check`,
/// the memory budget, the fuzz target). No solver code is needed to use them.

#include <rbc/cases/resources.hpp>
#include <rbc/cases/scene.hpp>

namespace rbc::sph {

/// \brief Derived numerical parameters (SI), reported by `check` and in summaries.
struct SphNumbers {
  double spacing = 0.0, h = 0.0, support = 0.0, skin = 0.0;
  double rho0 = 0.0, c0 = 0.0, mass = 0.0;
  double background_pressure = 0.0;  ///< p_b in p = c0² (ρ − ρ0) + p_b
  double body_force = 0.0;           ///< g = G/ρ, m/s² (0 when G drives through particle pressures)
  double drive_gradient = 0.0;       ///< G, Pa/m, when it drives through particle pressures G·(L − x)
  bool drive_walls = false;          ///< wall particles carry that pressure too
  double dt_viscous = 0.0;           ///< the viscous step bound (constant)
  double dt_acoustic0 = 0.0;         ///< the acoustic bound at rest
  double reference_speed = 0.0;      ///< u_ref: the expected peak speed (Poiseuille, raised in the throat)
  /// sph.shifting_speed = "reference": the flow's expected peak speed, 0 for
  /// an undriven fluid (which then is not shifted: it has no flow to disorder it)
  double shift_speed = 0.0;
  double dt_advective0 = 0.0;                   ///< implicit integration: the advective bound at u_ref
  int fluid_particles = 0, wall_particles = 0;  ///< as built (a Simulation's numbers)
  double fluid_count = 0.0, wall_count = 0.0;   ///< as counted from the geometry (sph_numbers)
};

/// \brief Derives the numbers above from a scene without building anything:
/// the particles are counted from the geometry (count_channel), in doubles, so
/// any spacing gives an answer at once (for `rbcflow check` and the estimate).
[[nodiscard]] SphNumbers sph_numbers(const cases::Scene& scene);

/// \brief How far from the walls every cell must start in an SPH run: one
/// spacing (`rbcflow check` applies the same).
[[nodiscard]] double wall_clearance(const cases::Scene& scene);

/// \brief What a run of the scene needs, from formulas (nothing is built):
/// particles counted from the geometry, memory from the per-particle cost
/// measured for each time integration, steps from the step bounds, and the
/// wall time at the throughput measured on the 2-core reference machine
/// (docs/BENCHMARKS.md). Throws cases::CaseError for a scene SPH cannot run.
[[nodiscard]] cases::Estimate estimate(const cases::Scene& scene);

}  // namespace rbc::sph
