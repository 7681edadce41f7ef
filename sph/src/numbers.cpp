// The numbers of an SPH scene and what its run needs, from the scene alone
// (see rbc/sph/numbers.hpp); the Simulation derives its own from the same code.
#include <rbc/cases/analytic.hpp>
#include <rbc/cases/cell.hpp>
#include <rbc/cases/channel.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/sph/numbers.hpp>
#include <rbc/sph/setup.hpp>

#include "numbers_impl.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace rbc::sph {

namespace {

constexpr double kSkinFraction = 0.1;  // Verlet skin as a fraction of the kernel support

// The expected peak speed of the flow the driving sets: Poiseuille at the
// inlet, raised by continuity in the throat, or the moving wall; 0 undriven.
double expected_flow_speed(const cases::Scene& s, const cases::ChannelGeometry& g) {
  const double u_pois =
      cases::poiseuille_u_max(std::abs(s.driving.pressure_gradient), g.inlet_height(), s.fluid.viscosity);
  return std::max(u_pois * g.inlet_height() / g.min_height(), std::abs(s.driving.top_wall_velocity));
}

// The velocity scale of the numerics (sound speed, advective step).
double reference_speed(const cases::Scene& s, const cases::ChannelGeometry& g) {
  const double u = expected_flow_speed(s, g);
  return u > 0.0 ? u : 0.1;  // a fluid at rest still needs a sound speed: 1 m/s
}

// Weakly compressible: density may vary by δ = 1 %. Following Morris et al.
// (JCP 136, 1997), c0² ≥ max(U²/δ, ν U/(L δ), |g| L_p/δ): the flow speed, the
// viscous stresses across the narrowest height, and the pressure the body
// force builds up along L_p when the flow is obstructed (by a stenosis or a
// cell; L_p = 0 in a plain channel, where the pressure stays uniform).
double default_sound_speed(const cases::Scene& s, const cases::ChannelGeometry& g) {
  constexpr double delta = 0.01;
  const double u = reference_speed(s, g);
  const double nu = std::max(s.fluid.viscosity, s.fluid.cytoplasm_viscosity) / s.fluid.density;
  const double lp = (g.is_stenosed() || s.membrane) ? g.length() : 0.0;
  const double gbody = std::abs(s.driving.pressure_gradient) / s.fluid.density;
  const double c2 = std::max({u * u / delta, nu * u / (g.min_height() * delta), gbody * lp / delta});
  return std::sqrt(c2);
}

}  // namespace

SphNumbers derive_numbers(const cases::Scene& s, const cases::ChannelGeometry& g) {
  SphNumbers n;
  n.spacing = s.sph.spacing;
  n.h = s.sph.smoothing_ratio * s.sph.spacing;
  n.support = 2.0 * n.h;
  n.skin = kSkinFraction * n.support;
  // The periodic cell lists need three cells of (support + skin) along x.
  if (g.length() < 3.0 * (n.support + n.skin)) {
    char msg[256];
    std::snprintf(
        msg, sizeof msg,
        "is %.4g um, shorter than three SPH neighbour cells (3 x 1.1 x 2h = %.4g um at sph.spacing = %.4g um, "
        "sph.smoothing_ratio = %.4g); lengthen the channel or refine sph.spacing",
        g.length() * 1e6, 3.0 * (n.support + n.skin) * 1e6, n.spacing * 1e6, s.sph.smoothing_ratio);
    throw cases::CaseError(s.source_file, 0, "geometry.length", msg);
  }
  // The implicit step moves a particle further than half any useful skin, so
  // its lists are rebuilt after every step, at the positions they then serve
  // until the next one: a skin would only lengthen them.
  if (s.sph.integration == cases::SphIntegration::implicit) n.skin = 0.0;
  n.rho0 = s.fluid.density;
  n.c0 = s.sph.sound_speed.value_or(default_sound_speed(s, g));
  n.background_pressure = s.sph.background_pressure;
  if (s.sph.driving == cases::SphDriving::body_force) {
    n.body_force = s.driving.pressure_gradient / s.fluid.density;
  } else {
    n.drive_gradient = s.driving.pressure_gradient;
    n.drive_walls = s.sph.driving == cases::SphDriving::particle_pressure;
  }
  const double mu_max = std::max(s.fluid.viscosity, s.fluid.cytoplasm_viscosity);
  n.dt_viscous = s.sph.cfl_viscous * n.rho0 * n.h * n.h / mu_max;
  n.dt_acoustic0 = s.sph.cfl_acoustic * n.h / n.c0;
  n.reference_speed = reference_speed(s, g);
  n.shift_speed = expected_flow_speed(s, g);
  n.dt_advective0 = s.sph.cfl_advective * n.h / n.reference_speed;
  return n;
}

SphNumbers sph_numbers(const cases::Scene& scene) {
  const cases::ChannelGeometry g(scene.channel);
  SphNumbers n = derive_numbers(scene, g);
  const LatticeCount c = count_channel(g, n.spacing, n.support);
  n.fluid_count = c.fluid;
  n.wall_count = c.wall;
  n.mass = n.rho0 / lattice_kernel_sum(c.dx, c.dy, n.h);
  return n;
}

double wall_clearance(const cases::Scene& scene) { return scene.sph.spacing; }

cases::Estimate estimate(const cases::Scene& scene) {
  const SphNumbers n = sph_numbers(scene);
  const bool implicit = scene.sph.integration == cases::SphIntegration::implicit;
  // Every cell's nodes ([[cells]] may differ; a layout's are the [membrane]'s).
  double nodes = 0.0;
  if (!scene.cells.empty()) {
    for (const cases::MembraneSpec& c : scene.cells) nodes += c.nodes;
  } else if (scene.membrane) {
    nodes = static_cast<double>(cases::cell_count(scene)) * scene.membrane->nodes;
  }
  cases::Estimate e;
  e.method = "sph";
  e.unknown = "particle";
  e.unknowns = n.fluid_count + nodes;
  const double all = n.fluid_count + n.wall_count + nodes;
  e.counts = cases::format_count(n.fluid_count) + " fluid + " + cases::format_count(n.wall_count) + " wall" +
             (scene.membrane ? " + " + std::to_string(static_cast<long>(nodes)) + " membrane" : "") + " particles";
  char buf[160];
  // Resident memory measured with /usr/bin/time on study A at dx = 0.2, 0.1,
  // 0.05 um (11 749 to 172 000 particles): 160 MiB of code and libraries,
  // then 1.7 KB per particle explicit (arrays, neighbour lists) and 3.9 KB
  // implicit (the velocity and pressure matrices besides).
  e.bytes = 160.0 * 0x1p20 + all * (implicit ? 3.9e3 : 1.7e3);
  const double dt = implicit ? n.dt_advective0 : std::min(n.dt_viscous, n.dt_acoustic0);
  e.steps = std::ceil(scene.time.end / dt);
  // particle-steps/s, study A on 2 threads (BENCHMARKS 14): explicit 77 495 steps
  // of 10 369 particles in 305 s; implicit 2 392 steps in 46-49 s (a9ac250).
  const double rate = implicit ? 5.2e5 : 2.6e6;
  e.step_seconds = e.steps * e.unknowns / rate;
  if (scene.membrane) e.setup_seconds = cases::rest_shape_cost(*scene.membrane).seconds;
  std::snprintf(buf, sizeof buf, "%.2g particle-steps/s (study A, %s, 2 threads of the reference machine)", rate,
                implicit ? "implicit" : "explicit");
  e.throughput = buf;
  e.size_keys = "sph.spacing";
  return e;
}

}  // namespace rbc::sph
