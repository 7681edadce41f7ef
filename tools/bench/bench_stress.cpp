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
// --coupling immersed runs them with sph.membrane_coupling = "immersed" (the
// membrane nodes as massless markers constrained to the fluid; implicit only).
//
// The scheme and the coupling (particles unless --coupling immersed) are
// always named in the runs' overrides, so the suite tests what it says
// whichever the case files' defaults are.
//
// --grid N runs combinations instead (issue #16, item 2): N runs of the
// cell in study B's channel with the throat given by its height
// (cases/stenosis_35um_throat.toml), each a combination of K_b, G, the
// resolution (SPH spacing or IB mesh), a time-step factor, the throat height
// (3 to 9 um) and the start position. The design is stratified: every level of
// every factor appears in N / (its level count) runs, rounded, the levels
// shuffled per factor by a Mersenne twister seeded with --seed (mt19937's raw
// output is fixed by the standard, so the design is the same on every
// machine). --grid with --quick runs six of the design's runs at a coarse
// resolution (the CI subset). A case the reader refuses (a cell that does not
// fit) is listed as refused, not run.
//
//   bench_stress [--quick] [--end-ms 0.15] [--method sph|ib] [--scheme explicit|implicit]
//                [--coupling particles|immersed]
//   bench_stress --grid N [--seed S] [--runs K-L] [--quick] [--end-ms 0.1] [--method sph|ib]
//                [--scheme explicit|implicit] [--coupling particles|immersed]
//
// The product's default (sph.time_integration = "implicit", membrane_coupling
// = "immersed") is `--scheme implicit --coupling immersed`, in either mode.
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
#include <random>
#include <string>
#include <utility>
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
  std::string parameter, value;  // the one-at-a-time sweeps' row label
  std::vector<std::string> overrides;
  std::vector<std::string> levels;  // the grid's: one label per factor
};

// One factor of the combined grid: its name and its levels (label, overrides).
struct Factor {
  std::string name;
  std::vector<std::pair<std::string, std::vector<std::string>>> levels;
};

// The stratified design: run i takes level order[f][i] of factor f, where
// every factor's column holds each level equally often (to one) in an order
// shuffled by Fisher-Yates with mt19937's raw output.
std::vector<Variant> grid_design(const std::vector<Factor>& factors, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Variant> runs(static_cast<std::size_t>(n));
  for (const auto& f : factors) {
    std::vector<std::size_t> column(runs.size());
    for (std::size_t i = 0; i < column.size(); ++i) column[i] = i % f.levels.size();
    for (std::size_t i = column.size(); i > 1; --i) std::swap(column[i - 1], column[rng() % i]);
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const auto& [label, ov] = f.levels[column[i]];
      runs[i].levels.push_back(label);
      runs[i].overrides.insert(runs[i].overrides.end(), ov.begin(), ov.end());
    }
  }
  return runs;
}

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
  bool end_given = false;
  int grid = 0, first_run = 1, last_run = 1 << 30;
  unsigned seed = 1;
  std::string method = "sph", scheme = "explicit", coupling = "particles";
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[i], "--grid") == 0 && i + 1 < argc) {
      grid = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--runs") == 0 && i + 1 < argc) {
      // A slice of the design, "K-L" (1-based, inclusive), to share it between
      // machines or finish it later; the rows keep their run numbers.
      if (std::sscanf(argv[++i], "%d-%d", &first_run, &last_run) != 2 || first_run < 1 || last_run < first_run) {
        std::fprintf(stderr, "bench_stress: --runs K-L with 1 <= K <= L (not: %s)\n", argv[i]);
        return 2;
      }
    } else if (std::strcmp(argv[i], "--seed") == 0 && i + 1 < argc) {
      seed = static_cast<unsigned>(std::strtoul(argv[++i], nullptr, 10));
    } else if (std::strcmp(argv[i], "--end-ms") == 0 && i + 1 < argc) {
      end_ms = std::atof(argv[++i]);
      end_given = true;
    } else if (std::strcmp(argv[i], "--method") == 0 && i + 1 < argc) {
      method = argv[++i];
    } else if (std::strcmp(argv[i], "--scheme") == 0 && i + 1 < argc) {
      scheme = argv[++i];
    } else if (std::strcmp(argv[i], "--coupling") == 0 && i + 1 < argc) {
      coupling = argv[++i];
    } else {
      std::fprintf(stderr,
                   "usage: bench_stress [--quick] [--end-ms T] [--method sph|ib] [--scheme explicit|implicit] "
                   "[--coupling particles|immersed] [--grid N [--seed S] [--runs K-L]] (not: %s)\n",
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
  const bool immersed = coupling == "immersed";
  if ((coupling != "particles" && !immersed) || (immersed && !implicit)) {
    std::fprintf(stderr, "bench_stress: --coupling particles or immersed, and immersed only with --scheme implicit\n");
    return 2;
  }
  if (grid < 0) {
    std::fprintf(stderr, "bench_stress: --grid N takes N >= 1 runs\n");
    return 2;
  }
  if (grid > 0 && !end_given) end_ms = quick ? 0.05 : 0.1;
  std::string base_case =
      (cases_dir(argv[0]) / (grid > 0 ? "stenosis_35um_throat.toml" : "stenosis_35um.toml")).string();
  std::vector<std::string> base{"time.end=" + std::to_string(end_ms) + " ms", "output.shape_times=[]"};
  if (grid == 0) {
    base.emplace_back("membrane.x0=14 um");
    base.emplace_back("study.values=[\"5e-10 J/m\"]");
  }
  std::vector<Variant> variants;
  auto add = [&](const std::string& par, const std::string& val, std::vector<std::string> ov) {
    variants.push_back({par, val, std::move(ov), {}});
  };
  // Named, not left to the default: the default changed once (2026-12-20), and
  // an unnamed "explicit" then ran the implicit scheme.
  if (!ib) base.push_back(implicit ? "sph.time_integration=implicit" : "sph.time_integration=explicit");
  // The coupling too (the implicit scheme's default became "immersed" on
  // 2026-12-21); particle shifting is left to the scheme's default.
  if (!ib) base.push_back(immersed ? "sph.membrane_coupling=immersed" : "sph.membrane_coupling=particles");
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
  if (grid > 0) {
    // Levels: K_b from study B's soft cell to the stiff one that plugs the
    // throat; G x0.2 to x5; the suite's resolutions (SPH 0.4 to 0.2 um; IB 1.23
    // um cells without and with the 0.61 um band); time-step factors 0.5 to 2
    // (2 fails one at a time, above); throats from 3 um (narrower than the cell
    // can pass) to 9 um (nearly straight); starts from the inlet to the stenosis.
    std::vector<Factor> factors;
    factors.push_back({"K_b J/m", {}});
    for (const char* kb : {"5e-11", "5e-10", "5e-9", "5e-8"})
      factors.back().levels.push_back({kb, {std::string("membrane.kb=") + kb}});
    factors.push_back({"G Pa/m", {}});
    for (const char* g : {"2e6", "1e7", "5e7"})
      factors.back().levels.push_back({g, {std::string("driving.pressure_gradient=") + g}});
    if (ib) {
      factors.push_back({"mesh um", {{"1.23", {"ib.membrane_refinement=0"}}, {"1.23+0.61", {}}}});
    } else {
      factors.push_back({"dx um", {}});
      for (const char* dx : {"0.4", "0.3", "0.2"})
        factors.back().levels.push_back({dx, {std::string("sph.spacing=") + dx + " um"}});
    }
    factors.push_back({"dt", {}});
    for (const double f : {0.5, 1.0, 2.0}) {
      char name[16], a[64];
      std::snprintf(name, sizeof name, "x%g", f);
      std::snprintf(a, sizeof a, "ib.time_step=%g ms", 1e-3 * f);
      factors.back().levels.push_back({name, ib ? std::vector<std::string>{a} : dt_factors(f)});
    }
    factors.push_back({"throat um", {}});
    for (const char* h : {"3", "4.5", "5.72", "7.5", "9"})
      factors.back().levels.push_back({h, {std::string("geometry.throat_height=") + h + " um"}});
    factors.push_back({"x0 um", {}});
    for (const char* x : {"4.9", "9.5", "14"})
      factors.back().levels.push_back({x, {std::string("membrane.x0=") + x + " um"}});
    variants = grid_design(factors, grid, seed);
    for (std::size_t i = 0; i < variants.size(); ++i) variants[i].parameter = std::to_string(i + 1);
    if (first_run > 1 || last_run < grid) {
      const auto b = variants.begin();
      variants = {b + std::min(first_run - 1, grid), b + std::min(last_run, grid)};
    }
    if (quick) {
      // The CI subset (to 0.05 ms unless --end-ms): the design's first six
      // runs at the coarsest resolution the one-at-a-time suite completes with (SPH 0.3 um: at 0.4 um the fluid
      // is coarser than the membrane and every run is caught; IB 1.23 um).
      // Half steps only cost (none broke), so the subset leaves them out.
      const std::string& coarse_level = factors[2].levels[ib ? 0 : 1].first;
      std::vector<Variant> coarse;
      for (const auto& v : variants)
        if (coarse.size() < 6 && v.levels[2] == coarse_level && v.levels[3] != "x0.5") coarse.push_back(v);
      variants = coarse;
    }
    std::printf("| run |");
    for (const auto& f : factors) std::printf(" %s |", f.name.c_str());
    std::printf(
        " outcome | steps | wall s | peak DI | max area drift %% | max perimeter drift %% | min gap um | "
        "centroid x at end um | detail | uncaught non-physical |\n|---|");
    for (std::size_t i = 0; i < factors.size(); ++i) std::printf("---|");
    std::printf("---|---|---|---|---|---|---|---|---|---|\n");
  } else if (quick && !ib) {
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
  if (grid == 0) {
    std::printf(
        "| parameter | value | outcome | steps | wall s | peak DI | max area drift %% | max perimeter drift %% | "
        "min gap um | detail | uncaught non-physical |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  }
  int uncaught = 0, refused = 0, caught = 0;
  for (const auto& v : variants) {
    std::vector<std::string> ov = base;
    ov.insert(ov.end(), v.overrides.begin(), v.overrides.end());
    rbc::cases::Scene s;
    try {
      s = rbc::cases::read_case(base_case, ov);
    } catch (const rbc::cases::CaseError& e) {
      if (grid == 0) {
        std::fprintf(stderr, "bench_stress: %s\n", e.what());
        return 2;
      }
      // A combination the reader refuses (a cell that does not fit between the
      // walls at its start) is not a run.
      ++refused;
      std::printf("| %s |", v.parameter.c_str());
      for (const auto& l : v.levels) std::printf(" %s |", l.c_str());
      std::printf(" refused | 0 | 0.0 | | | | | | %s | |\n", e.what());
      std::fflush(stdout);
      continue;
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
    double peak_di = 0.0, worst_area = 0.0, worst_perimeter = 0.0, min_gap = 1.0, x_end = s.membrane->x0;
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
      x_end = c.centroid.x();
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
    caught += outcome == "caught" ? 1 : 0;
    if (grid > 0) {
      std::printf("| %s |", v.parameter.c_str());
      for (const auto& l : v.levels) std::printf(" %s |", l.c_str());
      std::printf(" %s | %ld | %.1f | %.3f | %.3f | %.3f | %.3f | %.2f | %s | %s |\n", outcome.c_str(), sim->steps(),
                  wall, peak_di, 100 * worst_area, 100 * worst_perimeter, min_gap * 1e6, x_end * 1e6, detail.c_str(),
                  problem.c_str());
      std::fflush(stdout);
      continue;
    }
    std::printf("| %s | %s | %s | %ld | %.1f | %.3f | %.3f | %.3f | %.3f | %s | %s |\n", v.parameter.c_str(),
                v.value.c_str(), outcome.c_str(), sim->steps(), wall, peak_di, 100 * worst_area, 100 * worst_perimeter,
                min_gap * 1e6, detail.c_str(), problem.c_str());
    std::fflush(stdout);
  }
  if (grid > 0) {
    const int ran = static_cast<int>(variants.size()) - refused;
    std::printf("\n%d runs: %d completed, %d caught, %d UNCAUGHT; %d combinations refused by the reader\n", ran,
                ran - caught - uncaught, caught, uncaught, refused);
  }
  std::printf("\n%d passed, %d failed\n", static_cast<int>(variants.size()) - uncaught, uncaught);
  return uncaught == 0 ? 0 : 1;
}
