// Stability stress suite: the cell through the 35 um stenosis with one
// parameter pushed at a time, each run classified as
//   completed  - ran to the end and every physical check below holds,
//   caught     - stopped by the solver's own blow-up detection (what/where/when),
//   UNCAUGHT   - ran to the end although the independent checks below fail.
// The last column must stay empty; an entry is a bug in the detection.
//
// The independent checks (not the solver's): finite values; the membrane
// polygon does not intersect itself; area within 5 % of s_e; perimeter within
// 25 % of N l0; 0 < DI < 10; membrane-wall gap > 0; the cell's speed is below
// twice the Poiseuille peak; the centroid stays inside the channel.
//
//   bench_stress [--quick] [--end-ms 0.15]
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/simulation.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Variant {
  std::string parameter, value;
  std::vector<std::string> overrides;
};

bool segments_cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, const Eigen::Vector2d& d) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
  };
  const double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  return o1 * o2 < 0 && o3 * o4 < 0;
}

bool self_intersects(const rbc::membrane::Nodes& x) {
  const int n = static_cast<int>(x.cols());
  for (int i = 0; i < n; ++i) {
    for (int j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // neighbours through the closing spring
      if (segments_cross(x.col(i), x.col((i + 1) % n), x.col(j), x.col((j + 1) % n))) return true;
    }
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  double end_ms = 0.15;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) quick = true;
    if (std::strcmp(argv[i], "--end-ms") == 0 && i + 1 < argc) end_ms = std::stod(argv[++i]);
  }
  const std::string base_case = std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um.toml";
  std::vector<std::string> base{"membrane.x0=14 um", "time.end=" + std::to_string(end_ms) + " ms", "output.shape_times=[]",
                                "study.values=[\"5e-10 J/m\"]"};
  std::vector<Variant> variants;
  auto add = [&](const std::string& par, const std::string& val, std::vector<std::string> ov) {
    variants.push_back({par, val, std::move(ov)});
  };
  if (quick) {
    // The CI subset: coarse, and the extremes most likely to break.
    base.push_back("sph.spacing=0.4 um");
    add("K_b", "5e-12 J/m", {"membrane.kb=5e-12"});
    add("G", "x5", {"driving.pressure_gradient=5e7"});
    add("dt", "x4", {"sph.cfl_acoustic=1.0", "sph.cfl_viscous=0.5", "sph.cfl_force=1.0", "sph.cfl_membrane=4.0"});
  } else {
    for (const char* kb : {"5e-12", "5e-11", "5e-10", "5e-9", "5e-8"}) add("K_b", std::string(kb) + " J/m", {std::string("membrane.kb=") + kb});
    for (const auto& [f, v] : {std::pair{"x0.1", "5e-9"}, {"x1", "5e-8"}, {"x10", "5e-7"}}) add("K_l", f, {std::string("membrane.kl=") + v});
    for (const auto& [f, v] : {std::pair{"x0.2", "2e6"}, {"x1", "1e7"}, {"x5", "5e7"}}) add("G", f, {std::string("driving.pressure_gradient=") + v});
    for (const char* dx : {"0.4", "0.3", "0.2", "0.15"}) add("dx", std::string(dx) + " um", {std::string("sph.spacing=") + dx + " um"});
    for (const double f : {0.5, 1.0, 2.0, 4.0}) {
      char a[64], b[64], c[64], d[64];
      std::snprintf(a, sizeof a, "sph.cfl_acoustic=%g", 0.25 * f);
      std::snprintf(b, sizeof b, "sph.cfl_viscous=%g", 0.125 * f);
      std::snprintf(c, sizeof c, "sph.cfl_force=%g", 0.25 * f);
      std::snprintf(d, sizeof d, "sph.cfl_membrane=%g", 1.0 * f);
      char name[16];
      std::snprintf(name, sizeof name, "x%g", f);
      add("dt", name, {a, b, c, d});
    }
  }
  std::printf("| parameter | value | outcome | steps | wall s | peak DI | max area drift %% | max perimeter drift %% | "
              "min gap um | detail | uncaught non-physical |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  int uncaught = 0;
  for (const auto& v : variants) {
    std::vector<std::string> ov = base;
    ov.insert(ov.end(), v.overrides.begin(), v.overrides.end());
    const rbc::cases::Scene s = rbc::cases::read_case(base_case, ov);
    const double se = s.membrane->area_target();
    const double p0 = s.membrane->nodes * s.membrane->l0;
    const double umax = rbc::cases::poiseuille_u_max(s.driving.pressure_gradient, s.channel.height_inlet, s.fluid.viscosity);
    const auto t0 = std::chrono::steady_clock::now();
    rbc::sph::Simulation sim(s);
    std::string outcome = "completed", detail, problem;
    double peak_di = 0.0, worst_area = 0.0, worst_perimeter = 0.0, min_gap = 1.0;
    const double dt_sample = 0.5e-6;
    for (int k = 1; k * dt_sample <= s.time.end * (1 + 1e-9); ++k) {
      sim.advance_to(k * dt_sample);
      if (const auto bad = sim.check()) {
        outcome = "caught";
        detail = bad->message();
        break;
      }
      const auto c = sim.cell_diagnostics().value();
      const auto& x = sim.cell()->positions();
      peak_di = std::max(peak_di, c.di);
      worst_area = std::max(worst_area, std::abs(c.area / se - 1));
      worst_perimeter = std::max(worst_perimeter, std::abs(c.perimeter / p0 - 1));
      min_gap = std::min(min_gap, c.gap);
      // The independent checks.
      if (!x.allFinite()) problem = "non-finite membrane";
      else if (self_intersects(x)) problem = "membrane intersects itself";
      else if (std::abs(c.area / se - 1) > 0.05) problem = "area drift > 5 %";
      else if (std::abs(c.perimeter / p0 - 1) > 0.25) problem = "perimeter drift > 25 %";
      else if (!(c.di > 0 && c.di < 10)) problem = "DI out of (0, 10)";
      else if (!(c.gap > 0)) problem = "membrane in the wall";
      else if (std::abs(c.u_cell) > 2 * umax) problem = "cell faster than twice the Poiseuille peak";
      else if (sim.channel().signed_distance(c.centroid) <= 0) problem = "centroid outside the channel";
      if (!problem.empty()) break;
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!problem.empty()) {
      outcome = "UNCAUGHT";
      ++uncaught;
    }
    std::printf("| %s | %s | %s | %ld | %.1f | %.3f | %.3f | %.3f | %.3f | %s | %s |\n", v.parameter.c_str(),
                v.value.c_str(), outcome.c_str(), sim.steps(), wall, peak_di, 100 * worst_area, 100 * worst_perimeter,
                min_gap * 1e6, detail.c_str(), problem.c_str());
    std::fflush(stdout);
  }
  std::printf("\n%d passed, %d failed\n", static_cast<int>(variants.size()) - uncaught, uncaught);
  return uncaught == 0 ? 0 : 1;
}
