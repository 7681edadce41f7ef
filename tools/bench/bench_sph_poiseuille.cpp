// Plane Poiseuille start-up with SPH: error against the series solution and
// cost, over spacing and smoothing ratio. Prints one table row per run.
// The explicit scheme unless the extra lines set sph.time_integration: this is
// the particle-steps/s benchmark set beside PySPH (an explicit code, §2 of
// docs/BENCHMARKS.md), and its figures are the explicit scheme's.
//
//   bench_sph_poiseuille [t_end_ms=0.1] [spacings_um=0.4,0.2,0.1] [ratios=1.5] [extra [sph] TOML lines]
#include <rbc/cases/analytic.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/sph/simulation.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::stod(item));
  return v;
}

struct Errors {
  double u_max_rel, l2_rel, linf_rel;
};

// Per-particle errors against the series solution, relative to the steady peak.
Errors errors(const rbc::sph::Simulation& sim, const rbc::cases::Scene& s) {
  const auto& p = sim.particles();
  const double h = s.channel.height_inlet;
  const double umax = rbc::cases::poiseuille_u_max(s.driving.pressure_gradient, h, s.fluid.viscosity);
  double se = 0.0, emax = 0.0, peak = 0.0, peak_exact = 0.0;
  for (int i = 0; i < sim.moving_count(); ++i) {
    const double ue = rbc::cases::analytic::poiseuille_startup(p.y[i], sim.time(), s.driving.pressure_gradient, h,
                                                               s.fluid.viscosity, s.fluid.density);
    const double e = p.vx[i] - ue;
    se += e * e;
    emax = std::max(emax, std::abs(e));
    peak = std::max(peak, p.vx[i]);
    peak_exact = std::max(peak_exact, ue);
  }
  return {(peak - peak_exact) / umax, std::sqrt(se / sim.moving_count()) / umax, emax / umax};
}

}  // namespace

int main(int argc, char** argv) {
  const double t_end = (argc > 1 ? std::stod(argv[1]) : 0.1) * 1e-3;
  const auto spacings = parse_list(argc > 2 ? argv[2] : "0.4,0.2,0.1");
  const auto ratios = parse_list(argc > 3 ? argv[3] : "1.5");
  std::string extra = argc > 4 ? argv[4] : "";
  if (extra.find("time_integration") == std::string::npos) extra += "\ntime_integration = \"explicit\"";
  std::printf("%8s %6s %9s %8s %12s %12s %12s %10s %14s\n", "dx_um", "h/dx", "particles", "steps", "umax_err_%",
              "L2_err_%", "Linf_err_%", "wall_s", "Mpart-steps/s");
  for (const double ratio : ratios) {
    for (const double dx : spacings) {
      std::ostringstream text;
      text << "[geometry]\nshape = \"straight\"\nlength = \"" << std::max(4.0, 12 * ratio * dx) << " um\"\n"
           << "[time]\nend = " << t_end << "\n[sph]\nspacing = \"" << dx << " um\"\nsmoothing_ratio = " << ratio << "\n"
           << extra << "\n";
      const rbc::cases::Scene s = rbc::cases::read_case_text(text.str(), "bench");
      rbc::sph::Simulation sim(s);
      const auto t0 = std::chrono::steady_clock::now();
      sim.advance_to(t_end);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const Errors e = errors(sim, s);
      std::printf("%8.3f %6.2f %9d %8ld %12.4f %12.4f %12.4f %10.3f %14.3f\n", dx, ratio, sim.moving_count(),
                  sim.steps(), 100 * e.u_max_rel, 100 * e.l2_rel, 100 * e.linf_rel, wall,
                  sim.moving_count() * static_cast<double>(sim.steps()) / wall * 1e-6);
      std::fflush(stdout);
    }
  }
  return 0;
}
