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
// --method ib runs the same sweeps with the IB reference (resolution: the
// mesh refinement; time step: multiples of the case's ib.time_step, which the
// semi-implicit coupling does not compute from a limit).
//
// --scheme implicit runs the SPH sweeps with sph.time_integration =
// "implicit" (time step: multiples of its advective and force factors, 0.25
// each; sampled every 2.5 us so that the samples do not cap the step).
//
//   bench_stress [--quick] [--end-ms 0.15] [--method sph|ib] [--scheme explicit|implicit]
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/simulation.hpp>
#ifdef RBC_HAVE_IB
#include <rbc/ib/solver.hpp>

#include <deal.II/base/mpi.h>
#define RBC_IB_BUILT true
#else
#define RBC_IB_BUILT false
#endif

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace {

// The example cases: where `rbcflow bench` found them (RBCFLOW_CASES_DIR), else
// beside an installed program (<prefix>/libexec/rbcflow -> <prefix>/share/rbcflow/cases),
// else the source tree this program was built from.
std::filesystem::path cases_dir(const char* argv0) {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("RBCFLOW_CASES_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) exe = argv0;
  const fs::path installed = exe.parent_path().parent_path().parent_path() / "share" / "rbcflow" / "cases";
  if (fs::is_directory(installed, ec)) return installed;
  return fs::path(RBC_SOURCE_DIR) / "cases";
}

struct Variant {
  std::string parameter, value;
  std::vector<std::string> overrides;
};

// One method behind one interface: advance to a time, then either a failure
// message (the solver's own detection) or the cell as it is.
class Stepper {
 public:
  virtual ~Stepper() = default;
  /// Advances to t; returns the solver's failure message, empty if none.
  virtual std::string advance_to(double t) = 0;
  [[nodiscard]] virtual rbc::membrane::CellMetrics cell() const = 0;
  [[nodiscard]] virtual const rbc::membrane::Nodes& nodes() const = 0;
  [[nodiscard]] virtual long steps() const = 0;
};

class SphStepper final : public Stepper {
 public:
  explicit SphStepper(const rbc::cases::Scene& s) : sim_(s) {}
  std::string advance_to(double t) override {
    sim_.advance_to(t);
    const auto bad = sim_.check();
    return bad ? bad->message() : std::string();
  }
  [[nodiscard]] rbc::membrane::CellMetrics cell() const override { return sim_.cell_diagnostics().value(); }
  [[nodiscard]] const rbc::membrane::Nodes& nodes() const override { return sim_.cell()->positions(); }
  [[nodiscard]] long steps() const override { return sim_.steps(); }

 private:
  rbc::sph::Simulation sim_;
};

#ifdef RBC_HAVE_IB
class IbStepper final : public Stepper {
 public:
  explicit IbStepper(const rbc::cases::Scene& s) : solver_(s, MPI_COMM_WORLD) {}
  std::string advance_to(double t) override {
    while (solver_.time() < t - 1e-9 * solver_.numbers().dt) {
      if (const auto bad = solver_.step()) return bad->message();
    }
    return {};
  }
  [[nodiscard]] rbc::membrane::CellMetrics cell() const override {
    const double u = rbc::membrane::mean_velocity(solver_.node_velocity()).x();
    return rbc::membrane::measure_cell(*solver_.cell(), u,
                                       [&](const Eigen::Vector2d& q) { return solver_.channel().signed_distance(q); });
  }
  [[nodiscard]] const rbc::membrane::Nodes& nodes() const override { return *solver_.cell(); }
  [[nodiscard]] long steps() const override { return solver_.steps(); }

 private:
  rbc::ib::Solver solver_;
};
#endif

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  double end_ms = 0.15;
  std::string method = "sph", scheme = "explicit";
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[i], "--end-ms") == 0 && i + 1 < argc) {
      end_ms = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--method") == 0 && i + 1 < argc) {
      method = argv[++i];
    } else if (std::strcmp(argv[i], "--scheme") == 0 && i + 1 < argc) {
      scheme = argv[++i];
    } else {
      std::fprintf(stderr,
                   "usage: bench_stress [--quick] [--end-ms T] [--method sph|ib] [--scheme explicit|implicit] (not: "
                   "%s)\n",
                   argv[i]);
      return 2;
    }
  }
#ifdef RBC_HAVE_IB
  std::optional<dealii::Utilities::MPI::MPI_InitFinalize> mpi;
  if (method == "ib") mpi.emplace(argc, argv, 1);
#endif
  if (method != "sph" && !(method == "ib" && RBC_IB_BUILT)) {
    std::fprintf(stderr, "bench_stress: --method %s is not available in this build\n", method.c_str());
    return 2;
  }
  const bool ib = method == "ib";
  const bool implicit = scheme == "implicit";
  if ((scheme != "explicit" && !implicit) || (implicit && ib)) {
    std::fprintf(stderr, "bench_stress: --scheme explicit or implicit, and only with --method sph\n");
    return 2;
  }
  const std::string base_case = (cases_dir(argv[0]) / "stenosis_35um.toml").string();
  std::vector<std::string> base{"membrane.x0=14 um", "time.end=" + std::to_string(end_ms) + " ms",
                                "output.shape_times=[]", "study.values=[\"5e-10 J/m\"]"};
  std::vector<Variant> variants;
  auto add = [&](const std::string& par, const std::string& val, std::vector<std::string> ov) {
    variants.push_back({par, val, std::move(ov)});
  };
  if (implicit) base.push_back("sph.time_integration=implicit");
  // The SPH time-step factors scaled by f: the explicit scheme's four, or the implicit one's two.
  auto dt_factors = [&](double f) {
    char a[64], b[64], c[64], d[64];
    if (implicit) {
      std::snprintf(a, sizeof a, "sph.cfl_advective=%g", 0.25 * f);
      std::snprintf(b, sizeof b, "sph.cfl_force=%g", 0.25 * f);
      return std::vector<std::string>{a, b};
    }
    std::snprintf(a, sizeof a, "sph.cfl_acoustic=%g", 0.25 * f);
    std::snprintf(b, sizeof b, "sph.cfl_viscous=%g", 0.125 * f);
    std::snprintf(c, sizeof c, "sph.cfl_force=%g", 0.25 * f);
    std::snprintf(d, sizeof d, "sph.cfl_membrane=%g", 1.0 * f);
    return std::vector<std::string>{a, b, c, d};
  };
  if (quick && !ib) {
    // The CI subset: coarse, and the extremes most likely to break.
    base.push_back("sph.spacing=0.4 um");
    add("K_b", "5e-12 J/m", {"membrane.kb=5e-12"});
    add("G", "x5", {"driving.pressure_gradient=5e7"});
    add("dt", "x4", dt_factors(4.0));
  } else if (quick) {
    base.push_back("ib.membrane_refinement=0");
    add("K_b", "5e-12 J/m", {"membrane.kb=5e-12"});
    add("G", "x5", {"driving.pressure_gradient=5e7"});
    add("dt", "x16", {"ib.time_step=16e-3 ms"});
  } else {
    for (const char* kb : {"5e-12", "5e-11", "5e-10", "5e-9", "5e-8"})
      add("K_b", std::string(kb) + " J/m", {std::string("membrane.kb=") + kb});
    for (const auto& [f, v] : {std::pair{"x0.1", "5e-9"}, {"x1", "5e-8"}, {"x10", "5e-7"}})
      add("K_l", f, {std::string("membrane.kl=") + v});
    for (const auto& [f, v] : {std::pair{"x0.2", "2e6"}, {"x1", "1e7"}, {"x5", "5e7"}})
      add("G", f, {std::string("driving.pressure_gradient=") + v});
    if (ib) {
      // Mesh: 1.23 um cells without a band; 1.23 um with 0.61 um in the band (the
      // default); 0.61 um with 0.31 um in the band. (2.45 um cells cannot hold the
      // cell at x0 = 14 um: the case is refused.)
      add("mesh", "1.23 um", {"ib.membrane_refinement=0"});
      add("mesh", "1.23 + band 0.61 um", {});
      add("mesh", "0.61 + band 0.31 um", {"ib.refinement=2"});
      for (const double f : {0.5, 1.0, 2.0, 4.0, 16.0}) {
        char a[64], name[16];
        std::snprintf(a, sizeof a, "ib.time_step=%g ms", 1e-3 * f);
        std::snprintf(name, sizeof name, "x%g", f);
        add("dt", name, {a});
      }
    } else {
      for (const char* dx : {"0.4", "0.3", "0.2", "0.15"})
        add("dx", std::string(dx) + " um", {std::string("sph.spacing=") + dx + " um"});
      for (const double f : {0.5, 1.0, 2.0, 4.0}) {
        char name[16];
        std::snprintf(name, sizeof name, "x%g", f);
        add("dt", name, dt_factors(f));
      }
    }
  }
  std::printf(
      "| parameter | value | outcome | steps | wall s | peak DI | max area drift %% | max perimeter drift %% | "
      "min gap um | detail | uncaught non-physical |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  int uncaught = 0;
  for (const auto& v : variants) {
    std::vector<std::string> ov = base;
    ov.insert(ov.end(), v.overrides.begin(), v.overrides.end());
    rbc::cases::Scene s;
    try {
      s = rbc::cases::read_case(base_case, ov);
    } catch (const rbc::cases::CaseError& e) {
      std::fprintf(stderr, "bench_stress: %s\n", e.what());
      return 2;
    }
    const double se = s.membrane->area_target();
    const double p0 = s.membrane->nodes * s.membrane->l0;
    const double umax =
        rbc::cases::poiseuille_u_max(s.driving.pressure_gradient, s.channel.height_inlet, s.fluid.viscosity);
    const rbc::cases::ChannelGeometry channel(s.channel);
    const auto t0 = std::chrono::steady_clock::now();
    std::unique_ptr<Stepper> sim;
#ifdef RBC_HAVE_IB
    if (ib) sim = std::make_unique<IbStepper>(s);
#endif
    if (!sim) sim = std::make_unique<SphStepper>(s);
    std::string outcome = "completed", detail, problem;
    double peak_di = 0.0, worst_area = 0.0, worst_perimeter = 0.0, min_gap = 1.0;
    // Sampled every 0.5 us, or every step when the steps are longer (the
    // implicit SPH every 2.5 us: its output times would otherwise cap its step).
    const double dt_sample = ib ? std::max(0.5e-6, s.ib.time_step) : implicit ? 2.5e-6 : 0.5e-6;
    for (int k = 1; k * dt_sample <= s.time.end * (1 + 1e-9); ++k) {
      if (const std::string bad = sim->advance_to(k * dt_sample); !bad.empty()) {
        outcome = "caught";
        detail = bad;
        break;
      }
      const auto c = sim->cell();
      const auto& x = sim->nodes();
      peak_di = std::max(peak_di, c.di);
      worst_area = std::max(worst_area, std::abs(c.area / se - 1));
      worst_perimeter = std::max(worst_perimeter, std::abs(c.perimeter / p0 - 1));
      min_gap = std::min(min_gap, c.gap);
      // The independent checks.
      if (!x.allFinite())
        problem = "non-finite membrane";
      else if (rbc::membrane::self_intersection(x))
        problem = "membrane intersects itself";
      else if (std::abs(c.area / se - 1) > 0.05)
        problem = "area drift > 5 %";
      else if (std::abs(c.perimeter / p0 - 1) > 0.25)
        problem = "perimeter drift > 25 %";
      else if (!(c.di > 0 && c.di < 10))
        problem = "DI out of (0, 10)";
      else if (!(c.gap > 0))
        problem = "membrane in the wall";
      else if (std::abs(c.u_cell) > 2 * umax)
        problem = "cell faster than twice the Poiseuille peak";
      else if (channel.signed_distance(c.centroid) <= 0)
        problem = "centroid outside the channel";
      if (!problem.empty()) break;
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!problem.empty()) {
      outcome = "UNCAUGHT";
      ++uncaught;
    }
    std::printf("| %s | %s | %s | %ld | %.1f | %.3f | %.3f | %.3f | %.3f | %s | %s |\n", v.parameter.c_str(),
                v.value.c_str(), outcome.c_str(), sim->steps(), wall, peak_di, 100 * worst_area, 100 * worst_perimeter,
                min_gap * 1e6, detail.c_str(), problem.c_str());
    std::fflush(stdout);
  }
  std::printf("\n%d passed, %d failed\n", static_cast<int>(variants.size()) - uncaught, uncaught);
  return uncaught == 0 ? 0 : 1;
}
