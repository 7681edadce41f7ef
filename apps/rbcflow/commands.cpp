#include "commands.hpp"

#include <rbc/cases/cell.hpp>
#include <rbc/cases/channel.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/cases/resources.hpp>
#include <rbc/comparison/compare.hpp>
#include <rbc/io/atomic_file.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/run/checkpoint.hpp>
#include <rbc/run/contract.hpp>
#include <rbc/run/driver.hpp>
#include <rbc/run/outputs.hpp>
#include <rbc/run/progress.hpp>

#include <nlohmann/json.hpp>

#include <mpi.h>
#include <unistd.h>

#ifdef RBC_HAVE_SPH
#include <rbc/sph/numbers.hpp>
#include <rbc/sph/run.hpp>
#include <rbc/sph/simulation.hpp>
#endif
#ifdef RBC_HAVE_IB
#include <rbc/ib/estimate.hpp>
#include <rbc/ib/root.hpp>

#include "ib_module.hpp"
#endif

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <new>
#include <optional>

namespace rbc::app {

namespace {

// The default cell when membrane-rest is given no case: MODEL.md §1 as it is.
constexpr const char* kDefaultCellCase = "[case]\nname = \"model-membrane\"\n[time]\nend = \"1 ms\"\n[membrane]\n";

std::optional<cases::Scene> load(const CaseArgs& a) {
  try {
    if (a.file.empty()) return cases::read_case_text(kDefaultCellCase, "<built-in MODEL.md membrane>", a.overrides);
    return cases::read_case(a.file, a.overrides);
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return std::nullopt;
  }
}

// A method's estimate as `check` prints it, under the method's block, and as its JSON.
void print_estimate(const cases::Estimate& e, nlohmann::json& out) {
  out["estimate"] = {{"counts", e.counts},
                     {"unknown", e.unknown},
                     {"unknowns", e.unknowns},
                     {"memory_bytes", e.bytes},
                     {"steps", e.steps},
                     {"step_seconds", e.step_seconds},
                     {"setup_seconds", e.setup_seconds},
                     {"throughput", e.throughput}};
  std::printf("  estimate                 %s; memory %s\n", e.counts.c_str(), cases::format_bytes(e.bytes).c_str());
  std::printf("                           %.3g steps, %.3g %s-steps: ~%s", e.steps, e.steps * e.unknowns,
              e.unknown.c_str(), run::format_duration(e.step_seconds + e.setup_seconds).c_str());
  if (e.setup_seconds >= 1.0) std::printf(" (set-up %s)", run::format_duration(e.setup_seconds).c_str());
  std::printf(" at %s\n", e.throughput.c_str());
}

// Prints a method's estimate under its block and holds it to the budget: false
// (with the refusal on stderr) when it is beyond.
bool estimate_within_budget(const cases::Scene& s, const cases::Estimate& e, const cases::Budget& budget,
                            nlohmann::json& out) {
  print_estimate(e, out);
  out["within_budget"] = true;
  try {
    cases::require_within_budget(s, e, budget);
  } catch (const cases::CaseError& err) {
    out["within_budget"] = false;
    std::printf("  refused                  beyond the memory budget (%s)\n",
                cases::format_bytes(budget.bytes).c_str());
    std::fprintf(stderr, "error: %s\n", err.what());
    return false;
  }
  return true;
}

#ifdef RBC_HAVE_SPH
// `check` for SPH: the lattice, the sound speed and the step bounds, counted
// from the geometry (nothing is built), and what the run needs.
bool check_sph(const cases::Scene& s, const cases::Budget& budget, nlohmann::json& out) {
  try {
    const sph::SphNumbers n = sph::sph_numbers(s);
    const bool implicit = s.sph.integration == cases::SphIntegration::implicit;
    out = {{"spacing_m", n.spacing},
           {"smoothing_length_m", n.h},
           {"support_m", n.support},
           {"sound_speed_mps", n.c0},
           {"time_integration", implicit ? "implicit" : "explicit"},
           {"dt_viscous_s", n.dt_viscous},
           {"dt_acoustic_s", n.dt_acoustic0}};
    if (implicit) out["dt_advective_s"] = n.dt_advective0;
    const bool by_pressure = s.sph.driving != cases::SphDriving::body_force;
    out["driving"] = by_pressure ? (n.drive_walls ? "particle_pressure" : "particle_pressure_fluid") : "body_force";
    std::printf("sph\n");
    std::printf("  spacing dx, h, support   %.4g um, %.4g um, %.4g um\n", n.spacing * 1e6, n.h * 1e6, n.support * 1e6);
    std::printf("  sound speed c0           %.4g m/s\n", n.c0);
    if (implicit) {
      std::printf("  time integration         implicit (viscosity, pressure and membrane solved for)\n");
      std::printf("  dt limits                advective %.4g s (at u_ref = %.4g m/s; also the net acceleration)\n",
                  n.dt_advective0, n.reference_speed);
      std::printf("                           not binding: viscous %.4g s, acoustic %.4g s\n", n.dt_viscous,
                  n.dt_acoustic0);
    } else {
      std::printf("  time integration         explicit\n");
      if (by_pressure)
        std::printf(
            "  driving                  pressure G (L - x) on %s particles (the source's; not the body force)\n",
            n.drive_walls ? "all" : "fluid and membrane");
      std::printf("  dt limits                viscous %.4g s, acoustic %.4g s (at rest)\n", n.dt_viscous,
                  n.dt_acoustic0);
    }
    if (s.membrane) {  // the reader sets it for [[cells]] and [cell_layout] too
      const bool immersed = s.sph.coupling == cases::SphCoupling::immersed;
      out["membrane_coupling"] = immersed ? "immersed" : "particles";
      std::printf("  membrane coupling        %s\n",
                  immersed ? "immersed (massless markers moving with the fluid's kernel mean)"
                           : "particles (the nodes are SPH particles)");
    }
    return estimate_within_budget(s, sph::estimate(s), budget, out);
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return false;
  }
}
#endif

#ifdef RBC_HAVE_IB
// `check` for the IB: the mesh and what the run needs, from formulas. A scene
// only SPH can run is still a valid case: say why, and go on.
bool check_ib(const cases::Scene& s, const cases::Budget& budget, nlohmann::json& out) {
  std::printf("ib\n");
  std::optional<cases::Estimate> e;
  try {
    e = ib::estimate(s);
  } catch (const cases::CaseError& err) {
    std::printf("  not for this scene: %s\n", err.what());
    out = {{"not_for_this_scene", err.what()}};
    return true;
  }
  const char* coupling = s.ib.coupling == cases::IbCoupling::semi_implicit ? "semi-implicit" : "explicit";
  out = {{"time_step_s", s.ib.time_step}};
  if (s.membrane) out["coupling"] = coupling;
  std::printf("  time step                %.4g s", s.ib.time_step);
  if (s.membrane) std::printf(" (%s coupling)", coupling);
  std::printf("\n");
  return estimate_within_budget(s, *e, budget, out);
}
#endif

// The methods this build has: how to run one, what its unknowns are called,
// where it keeps the last good state, and whether this process prints.
struct MethodEntry {
  const char* name;
  run::RunResult (*run)(const cases::Scene&, const run::RunOptions&);
  run::RunResult (*run_alone)(const cases::Scene&, const run::RunOptions&);  // on this MPI rank only
  const char* unknown;                                                       // what its unknowns are: "particle", "dof"
  const char* last_good;                                                     // the fields file of the last good state
  bool (*prints)();                                                          // false on the other MPI ranks
  // `check`: prints the method's numbers and fills its JSON block; false for bad input.
  bool (*check)(const cases::Scene&, const cases::Budget&, nlohmann::json&);
  cases::Estimate (*estimate)(const cases::Scene&);  // what a run needs, from formulas
  double (*wall_clearance)(const cases::Scene&);     // how far from the walls its cells must start
};

constexpr MethodEntry kMethods[] = {
#ifdef RBC_HAVE_SPH
    {"sph", &sph::run, &sph::run, "particle", "last_good.xdmf", [] { return true; }, &check_sph, &sph::estimate,
     &sph::wall_clearance},
#endif
#ifdef RBC_HAVE_IB
    {"ib", &ib_run, &ib_run_alone, "dof", "last_good.pvd", &ib::is_root, &check_ib, &ib::estimate, &ib::wall_clearance},
#endif
};

// Where the cells sit, placed as a run places them (a random layout from its
// seed; one cell only when relaxing it is quick), and whether each method
// finds them far enough from the walls. The method `run` takes by default
// (SPH, the product) refuses a scene too near them (false: bad input); for
// another method it is said and recorded, as for a scene only SPH runs.
bool check_placement(const cases::Scene& s, const cases::ChannelGeometry& g, nlohmann::json& cell) {
  std::vector<cases::PlacedCell> cells;
  try {
    if (!s.cells.empty() || s.cell_layout) {
      cells = cases::place_cells(s, g, 0.0);
      std::printf("cells                      %zu placed, at least contact.range = %.4g um apart\n", cells.size(),
                  s.contact.range * 1e6);
      std::printf("  %4s %10s %10s %12s %8s %12s\n", "cell", "x0 um", "y0 um", "K_b J/m", "rest DI", "wall gap um");
      nlohmann::json list = nlohmann::json::array();
      for (std::size_t i = 0; i < cells.size(); ++i) {
        const auto& c = cells[i];
        const double gap = cases::wall_gap(g, c.nodes);
        std::printf("  %4zu %10.4f %10.4f %12.3g %8.4f %12.4f\n", i, c.spec.x0 * 1e6, c.spec.y0 * 1e6, c.spec.kb,
                    c.rest_length / c.rest_height, gap * 1e6);
        list.push_back({{"x0_m", c.spec.x0},
                        {"y0_m", c.spec.y0},
                        {"kb_J_per_m", c.spec.kb},
                        {"rest_di", c.rest_length / c.rest_height},
                        {"wall_gap_m", gap}});
      }
      cell["cells"] = list;
    } else {
      const cases::RestShapeCost cost = cases::rest_shape_cost(*s.membrane);
      if (cost.seconds > 0.5) {
        cell["rest_shape_relaxed_by_check"] = false;
        std::printf("  rest shape               not relaxed by check: ~%.3g FIRE iterations, ~%s\n", cost.iterations,
                    run::format_duration(cost.seconds).c_str());
        return true;
      }
      membrane::RestShapeResult rest;
      cases::PlacedCell c = cases::placed_cell(s, &rest);
      const double gap = cases::wall_gap(g, c.nodes);
      cell["rest_shape_relaxed_by_check"] = true;
      cell["rest_di"] = membrane::deformation_index(rest.nodes);
      cell["rest_iterations"] = rest.iterations;
      cell["wall_gap_m"] = gap;
      std::printf("  rest shape               DI %.4f after %d FIRE iterations; %.4g um from the nearest wall\n",
                  membrane::deformation_index(rest.nodes), rest.iterations, gap * 1e6);
      cells.push_back(std::move(c));
    }
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return false;
  }
  bool ok = true;
  for (const MethodEntry& m : kMethods) {
    try {
      (void)m.estimate(s);  // a scene the method does not model: its own check says so
    } catch (const cases::CaseError&) {
      continue;
    }
    const double need = m.wall_clearance(s);
    nlohmann::json& mj = cell["wall_clearance"][m.name];
    mj["needed_m"] = need;
    try {
      cases::require_wall_clearance(s, g, cells, need);
      mj["ok"] = true;
      std::printf("  wall clearance, %-8s %.4g um needed: ok\n", m.name, need * 1e6);
    } catch (const cases::CaseError& e) {
      mj["ok"] = false;
      mj["error"] = e.what();
      if (m.name == RunArgs{}.method) {
        std::fprintf(stderr, "error: %s\n", e.what());
        ok = false;
      } else {
        std::printf("  wall clearance, %-8s %.4g um needed: run --method %s refuses this placement: %s\n", m.name,
                    need * 1e6, m.name, e.what());
      }
    }
  }
  return ok;
}

}  // namespace

int cmd_check(const CaseArgs& a, const std::filesystem::path& json_out) {
  const auto scene = load(a);
  if (!scene) return bad_input;
  const auto& s = *scene;
  const cases::ChannelGeometry g(s.channel);
  const double umax = cases::poiseuille_u_max(s.driving.pressure_gradient, g.inlet_height(), s.fluid.viscosity);
  const double re = s.fluid.density * umax * g.inlet_height() / s.fluid.viscosity;
  // What check prints, as numbers (SI units, key suffixes name them), for --json.
  nlohmann::json j{{"case", s.name}, {"description", s.description}, {"file", s.source_file}};
  j["geometry"] = {{"length_m", g.length()}, {"inlet_height_m", g.inlet_height()}, {"stenosed", g.is_stenosed()}};
  std::printf("case %s: %s (%s)\n", s.name.c_str(), s.description.c_str(), s.source_file.c_str());
  std::printf("geometry\n");
  std::printf("  length L                 %10.4f um (periodic in x)\n", g.length() * 1e6);
  std::printf("  inlet height h1          %10.4f um\n", g.inlet_height() * 1e6);
  if (g.is_stenosed()) {
    j["geometry"].update({{"throat_height_m", g.throat_height()},
                          {"transition_length_m", g.transition_length()},
                          {"entry_arc_angle_rad", g.entry_arc_angle()},
                          {"stenosis_m", {g.stenosis_start(), g.stenosis_end()}},
                          {"throat_m", {g.throat_start(), g.throat_end()}}});
    std::printf("  throat height h3         %10.4f um\n", g.throat_height() * 1e6);
    std::printf("  wall drop delta          %10.4f um per wall\n", 0.5 * (g.inlet_height() - g.throat_height()) * 1e6);
    std::printf("  transition length L_t    %10.4f um, arc angle %.2f deg\n", g.transition_length() * 1e6,
                g.entry_arc_angle() * 180.0 / 3.14159265358979323846);
    std::printf("  stenosis                 %10.4f .. %.4f um\n", g.stenosis_start() * 1e6, g.stenosis_end() * 1e6);
    std::printf("  throat                   %10.4f .. %.4f um\n", g.throat_start() * 1e6, g.throat_end() * 1e6);
  }
  j["flow"] = {{"u_max_poiseuille_mps", umax}, {"reynolds", re}};
  std::printf("flow (plane Poiseuille at the inlet height)\n");
  std::printf("  u_max = G h1^2/(8 mu)    %10.5f m/s\n", umax);
  std::printf("  Re = rho u_max h1 / mu   %10.5f\n", re);
  if (s.membrane) {
    const auto& m = *s.membrane;
    j["cell"] = {{"area_target_m2", m.area_target()},
                 {"perimeter_rest_m", m.nodes * m.l0},
                 {"radius_m", m.radius},
                 {"x0_m", m.x0},
                 {"y0_m", m.y0},
                 {"kl_J_per_m", m.kl},
                 {"kb_J_per_m", m.kb},
                 {"ks_J_per_m", m.ks}};
    std::printf(s.cells.empty() && !s.cell_layout ? "cell\n"
                                                  : "cell ([membrane]: the values every cell starts from)\n");
    std::printf("  target area s_e          %10.4f um^2 (%.4g m^2)\n", m.area_target() * 1e12, m.area_target());
    std::printf("  rest perimeter N l0      %10.4f um\n", m.nodes * m.l0 * 1e6);
    std::printf("  initial circle R0        %10.4f um at (%.3f, %.3f) um\n", m.radius * 1e6, m.x0 * 1e6, m.y0 * 1e6);
    std::printf("  K_l, K_b, K_s            %.3g, %.3g, %.3g J/m\n", m.kl, m.kb, m.ks);
  }
  j["time"] = {{"end_s", s.time.end}, {"sample_interval_s", s.time.sample_interval}};
  std::printf("time: end %.4g ms, samples every %.4g ms\n", s.time.end * 1e3, s.time.sample_interval * 1e3);
  try {
    cases::require_relaxable(s);
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return bad_input;
  }
  if (s.membrane && !check_placement(s, g, j["cell"])) return bad_input;
  const cases::Budget budget = cases::memory_budget(s, a.memory_gib);
  j["memory_budget_bytes"] = budget.bytes;
  j["memory_budget_source"] = budget.source;
  std::printf("memory budget              %s (%s)\n", cases::format_bytes(budget.bytes).c_str(), budget.source.c_str());
  bool within = true;
  for (const MethodEntry& m : kMethods) within = m.check(s, budget, j[m.name]) && within;
  if (!within) return bad_input;
  if (s.study) {
    j["study"] = {{"parameter", s.study->parameter}, {"values", s.study->values}};
    std::printf("study: %s over", s.study->parameter.c_str());
    for (const auto& v : s.study->values) std::printf(" %s", v.c_str());
    std::printf("\n");
  }
  if (!json_out.empty()) {
    run::stamp_version(j);
    io::write_json_atomic(json_out, j);
  }
  std::printf("ok\n");
  return ok;
}

int cmd_membrane_rest(const CaseArgs& a, const std::filesystem::path& out, bool plots) {
  auto scene = load(a);
  if (!scene) return bad_input;
  if (!scene->membrane) {
    std::fprintf(stderr, "error: %s: the case has no [membrane] section, so there is no cell to relax\n",
                 scene->source_file.c_str());
    return bad_input;
  }
  const auto& m = *scene->membrane;
  try {
    cases::require_relaxable(*scene);
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return bad_input;
  }
  try {
    std::filesystem::create_directories(out);
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = cases::relaxed_cell(m);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!r.failure.empty()) {
      std::fprintf(stderr, "error: %s: rest shape: %s\n", scene->source_file.c_str(), r.failure.c_str());
      return failure;
    }
    {
      io::CsvWriter csv(out / "rest_shape.csv", {"x_m", "y_m"});
      for (Eigen::Index i = 0; i < r.nodes.cols(); ++i) csv.row({r.nodes(0, i), r.nodes(1, i)});
    }
    const double area = membrane::area(r.nodes);
    const double perim = membrane::perimeter(r.nodes);
    const double centre_thickness = membrane::thickness_at(r.nodes, 0.0);
    double max_thickness = 0.0;
    const double hy = membrane::height_y(r.nodes);
    for (int k = -200; k <= 200; ++k)
      max_thickness = std::max(max_thickness, membrane::thickness_at(r.nodes, 0.5 * hy * k / 201.0));
    nlohmann::json j{{"status", r.converged ? "converged" : "not_converged"},
                     {"di", membrane::deformation_index(r.nodes)},
                     {"length_m", membrane::length_x(r.nodes)},
                     {"height_m", hy},
                     {"area_m2", area},
                     {"area_target_m2", m.area_target()},
                     {"perimeter_m", perim},
                     {"perimeter_rest_m", m.nodes * m.l0},
                     {"centre_thickness_m", centre_thickness},
                     {"max_thickness_m", max_thickness},
                     {"biconcave", centre_thickness < max_thickness},
                     {"energy_J_per_m", r.energy},
                     {"max_force_N_per_m", r.max_force},
                     {"force_tolerance_N_per_m", m.rest_force_tolerance * m.kl / m.l0},
                     {"iterations", r.iterations},
                     {"wall_time_s", wall},
                     {"nodes", m.nodes}};
    run::stamp_version(j);
    io::write_json_atomic(out / "summary.json", j);
    run::write_case_used(out / "case.used.toml", cases::to_case_toml(*scene));
    std::printf("rest shape %s after %d FIRE iterations (%.3f s), max |F| = %.3g N/m\n",
                r.converged ? "converged" : "did NOT converge", r.iterations, wall, r.max_force);
    std::printf("  area      %.6g um^2  (s_e %.6g, %+.4f %%)\n", area * 1e12, m.area_target() * 1e12,
                100.0 * (area / m.area_target() - 1.0));
    std::printf("  perimeter %.6g um    (N l0 %.6g, %+.4f %%)\n", perim * 1e6, m.nodes * m.l0 * 1e6,
                100.0 * (perim / (m.nodes * m.l0) - 1.0));
    std::printf("  length %.4f um, height %.4f um, DI %.4f\n", membrane::length_x(r.nodes) * 1e6, hy * 1e6,
                membrane::deformation_index(r.nodes));
    std::printf("  thickness at centre %.4f um, thickest %.4f um: %s\n", centre_thickness * 1e6, max_thickness * 1e6,
                centre_thickness < max_thickness ? "biconcave" : "not biconcave");
    if (plots) run_plot_script("plot_rest_shape.py", {out.string()});
    std::printf("wrote %s\n", out.string().c_str());
    return r.converged ? ok : failure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return failure;
  }
}

namespace {

std::string sanitize(const std::string& v) {
  std::string out;
  for (const char ch : v)
    out += (std::isalnum(static_cast<unsigned char>(ch)) || ch == '.' || ch == '-' || ch == '+') ? ch : '_';
  return out;
}

// The subfolder of one value of a study (run by `run`, looked for by `collect`).
std::string study_folder(const std::string& parameter, const std::string& value) {
  return sanitize(parameter) + "=" + sanitize(value);
}

// One value of a [study]: its scene (the case with parameter=value) and the
// subfolder its run goes to.
struct StudyPoint {
  std::string value;
  cases::Scene scene;
  std::string folder;
};

std::vector<StudyPoint> study_points(const CaseArgs& input, const cases::StudyParams& st) {
  std::vector<StudyPoint> points;
  for (const auto& v : st.values) {
    auto overrides = input.overrides;
    overrides.push_back(st.parameter + "=" + v);
    points.push_back({v, cases::read_case(input.file, overrides), study_folder(st.parameter, v)});
  }
  return points;
}

// Runs a command body, turning what it throws into the exit code: bad input
// (a CaseError, its message naming file and key) or a runtime failure.
template <class Body>
int guarded(Body&& body) {
  try {
    return body();
  } catch (const cases::CaseError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return bad_input;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "error: out of memory while %s (the memory budget admitted the scene's estimate; lower "
                 "--memory-gib or resources.memory_gib to what this machine can give)\n",
                 cases::current_phase().c_str());
    return failure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return failure;
  }
}

// The exit code of a finished run, with its messages on stderr.
int exit_code(const run::RunResult& r, const std::string& last_good) {
  if (r.status == run::Status::interrupted) {
    std::fprintf(stderr, "stopped: %s\n", r.message.c_str());
    return 128 + r.signal;
  }
  if (r.status != run::Status::completed) {
    std::fprintf(stderr, "error: the run went unstable: %s\n  last good state: %s\n", r.message.c_str(),
                 last_good.c_str());
    return unstable;
  }
  return ok;
}

// What a run of `m` needs, from formulas, before the method builds anything;
// throws CaseError for a scene beyond the budget or a hopeless rest shape.
cases::Estimate require_runnable(const cases::Scene& scene, const MethodEntry& m, const RunArgs& a) {
  cases::require_relaxable(scene);
  const cases::Estimate need = m.estimate(scene);
  cases::require_within_budget(scene, need, cases::memory_budget(scene, a.input.memory_gib));
  return need;
}

const MethodEntry* find_method(const std::string& name) {
  for (const MethodEntry& e : kMethods) {
    if (name == e.name) return &e;
  }
  return nullptr;
}

// The output folder, before anything is computed: it can be written, and it does not
// hold the run of another case (unless --force). A folder holding a run of this same
// case is run again (the parameters read back exactly, so the rerun repeats the run);
// --resume continues it instead. Throws CaseError (exit 2) naming the folder.
void check_output_folder(const cases::Scene& scene, const RunArgs& a, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  const std::string where = "--out " + out.string();
  // Nothing is created here (a refused run writes nothing): the folder, or the nearest
  // folder above it that exists, must be writable (access() sees a read-only mount even
  // for root).
  fs::path probe = out;
  std::error_code ec;
  while (!probe.empty() && !fs::exists(probe, ec)) probe = probe.parent_path();
  if (probe.empty()) probe = ".";
  if (!fs::is_directory(probe, ec))
    throw cases::CaseError(where, 0, "", probe.string() + " is not a folder; nothing was run");
  if (::access(probe.c_str(), W_OK | X_OK) != 0) {
    const std::string why = std::strerror(errno);
    throw cases::CaseError(where, 0, "",
                           (probe == out ? std::string("the output folder cannot be written (")
                                         : "the output folder cannot be created in " + probe.string() + " (") +
                               why + "); nothing was run");
  }
  const fs::path used = out / "case.used.toml";
  if (a.resume || a.force || !fs::exists(used)) return;
  if (run::read_case_used(used) != cases::to_case_toml(scene)) {
    throw cases::CaseError(where, 0, "",
                           "the folder holds a run of another case (its case.used.toml differs from this case's "
                           "parameters); nothing was run or overwritten. Choose another --out, or give --force to "
                           "replace that run");
  }
}

// The text of one [section] of a case.used.toml (empty when absent).
std::string toml_section(const std::string& text, const std::string& name) {
  const std::string head = "\n[" + name + "]\n";
  const auto at = text.find(head);
  if (at == std::string::npos) return {};
  const auto end = text.find("\n[", at + head.size());
  return text.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

// --flux-reference DIR, before anything is computed: DIR holds a run of the same
// channel, fluid, driving and numerics by the same method, without cells, that
// reaches this run's end. Throws CaseError (exit 2) naming the folder and what differs.
void check_flux_reference(const cases::Scene& scene, const RunArgs& a) {
  namespace fs = std::filesystem;
  if (a.flux_reference.empty()) return;
  const std::string where = "--flux-reference " + a.flux_reference.string();
  auto refuse = [&](const std::string& why) { throw cases::CaseError(where, 0, "", why + "; nothing was run"); };
  if (cases::cell_count(scene) == 0) refuse("this case has no cells, so there is no flux to set against the reference");
  const fs::path used = a.flux_reference / "case.used.toml", ts = a.flux_reference / run::contract::timeseries;
  const fs::path summary = a.flux_reference / "summary.json";
  for (const fs::path& f : {used, ts, summary}) {
    if (!fs::exists(f)) refuse("expected a finished run's folder, and " + f.string() + " is missing");
  }
  const cases::Scene ref = cases::read_case(used);
  if (cases::cell_count(ref) > 0) {
    refuse("the reference run has " + std::to_string(cases::cell_count(ref)) +
           " cell(s); it must be the same channel without cells (make it with: rbcflow run CASE --without-cells)");
  }
  const std::string mine = cases::to_case_toml(scene), theirs = cases::to_case_toml(ref);
  for (const std::string section : {"geometry", "fluid", "driving", a.method == "ib" ? "ib" : "sph"}) {
    if (toml_section(mine, section) != toml_section(theirs, section))
      refuse("its [" + section + "] differs from this case's (" + used.string() + "); the reference must be the same " +
             "channel, fluid, driving and numerics without cells");
  }
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(summary), nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("method") || !j["method"].is_string() ||
      !j.contains("t_end_s") || !j["t_end_s"].is_number())
    refuse(summary.string() + " is not a run's summary (expected a JSON object with \"method\" and \"t_end_s\")");
  if (j["method"].get<std::string>() != a.method)
    refuse("it was run by " + j["method"].get<std::string>() + ", this run by " + a.method);
  const double end = j["t_end_s"].get<double>();
  if (end < scene.time.end * (1.0 - 1e-9)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "it ends at %.4g ms, before this run's end (%.4g ms)", end * 1e3,
                  scene.time.end * 1e3);
    refuse(buf);
  }
}

// One method on one scene; the exit code of the run.
int run_one(const cases::Scene& scene, const RunArgs& a, const std::filesystem::path& out) {
  const MethodEntry* m = find_method(a.method);
  if (m == nullptr) {
    std::string known;
    for (const MethodEntry& e : kMethods) known += (known.empty() ? "" : ", ") + std::string(e.name);
    std::fprintf(stderr, "error: --method %s is not available in this build (known: %s)\n", a.method.c_str(),
                 known.c_str());
    return bad_input;
  }
  check_output_folder(scene, a, out);  // every rank: none starts a collective run that another refused
  check_flux_reference(scene, a);
  const cases::Estimate need = require_runnable(scene, *m, a);
  if (a.progress && (a.alone || m->prints())) {
    std::fprintf(stderr, "[%s] %s: %s, ~%s, %.3g steps, ~%s\n", m->name, scene.name.c_str(), need.counts.c_str(),
                 cases::format_bytes(need.bytes).c_str(), need.steps,
                 run::format_duration(need.step_seconds + need.setup_seconds).c_str());
  }
  cases::Phase::set_reporting(a.progress);
  run::RunOptions opt;
  opt.out = out;
  opt.progress = a.progress;
  opt.resume = a.resume;
  opt.flux_reference = a.flux_reference;
  if (a.plots) opt.plot = [](const std::filesystem::path& d) { run_plot_script("plot_run.py", {d.string()}); };
  run::RunResult r;
  try {
    r = a.alone ? m->run_alone(scene, opt) : m->run(scene, opt);
  } catch (const cases::CaseError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;  // guarded() names the phase
  } catch (const std::exception& e) {
    // A run that cannot go on (a full disk, the file-size limit, a file it cannot read):
    // what happened, and where it can continue from.
    std::fprintf(stderr, "error: %s\n", e.what());
    const auto cp = out / "checkpoint.h5";
    if (!a.resume && std::filesystem::exists(cp)) {
      std::fprintf(stderr, "  the files written so far are complete; continue from %s with: rbcflow run --resume %s\n",
                   cp.c_str(), out.c_str());
    }
    return failure;
  }
  if (!a.alone && !m->prints()) {
    return r.status == run::Status::completed ? ok : r.status == run::Status::interrupted ? 128 + r.signal : unstable;
  }
  std::printf("[%s] %s: %s in %.2f s, %ld steps, %lld %ss, %.3g %s-steps/s -> %s\n", m->name, scene.name.c_str(),
              std::string(run::to_string(r.status)).c_str(), r.wall_time_s, r.steps, r.unknowns, m->unknown,
              r.unknown_steps_per_s, m->unknown, out.string().c_str());
  return exit_code(r,
                   (out / m->last_good).string() + " (checkpoint " + (out / "last_good_checkpoint.h5").string() + ")");
}

}  // namespace

int cmd_bench(const std::string& name, const std::vector<std::string>& args, const std::string& self) {
  struct Bench {
    const char* name;
    const char* program;  // a benchmark program (resources().bench), or a script (*.py, resources().tools)
    const char* usage;
    const char* what;
  };
  static constexpr Bench kBenches[] = {
      {"poiseuille", "bench_sph_poiseuille", "[T_END_MS] [SPACINGS_UM] [RATIOS]",
       "SPH plane Poiseuille start-up: error against the series and particle-steps/s (BENCHMARKS 1, 2)"},
      {"stress", "bench_stress", "[--method sph|ib] [--quick] [--end-ms T]",
       "stability stress suite: completed / caught / uncaught per parameter (STABILITY)"},
      {"work-precision", "work_precision.py", "OUTDIR [--quick]",
       "wall time against error, both methods, CSV + PNG (BENCHMARKS 9)"},
      {"ib-stability", "ib_stability.py", "OUTDIR [STEPS]",
       "time-step limits of the explicit and semi-implicit IB coupling (BENCHMARKS 7)"},
      {"reproduction", "reproduction.py", "OUTDIR [--ib-only]",
       "the source's figures beside both methods, nominal and at the effective driving (REPRODUCTION)"},
  };
  const Resources& res = resources();
  auto path_of = [&](const Bench& k) {
    const std::string program = k.program;
    const std::filesystem::path& dir = program.ends_with(".py") ? res.tools : res.bench;
    return dir.empty() ? std::filesystem::path() : dir / program;
  };
  auto available = [&](const Bench& k) {
    const std::filesystem::path p = path_of(k);
    return !p.empty() && std::filesystem::exists(p) &&
           (!p.string().ends_with(".py") || !std::string(RBC_PYTHON).empty());
  };
  const Bench* b = nullptr;
  for (const Bench& k : kBenches) {
    if (name == k.name) b = &k;
  }
  if (b == nullptr) {
    if (!name.empty()) std::fprintf(stderr, "error: no benchmark '%s'\n", name.c_str());
    std::FILE* to = name.empty() ? stdout : stderr;
    std::fprintf(to, "benchmarks (rbcflow bench NAME [ARGS]) of this %s rbcflow:\n",
                 res.installed ? "installed" : "build tree's");
    for (const Bench& k : kBenches) {
      std::fprintf(to, "  %-15s %s%s\n  %-15s   %s\n", k.name, k.usage, available(k) ? "" : "   [not available here]",
                   "", k.what);
    }
    return name.empty() ? ok : bad_input;
  }
  if (!available(*b)) {
    const std::string program = b->program;
    std::fprintf(stderr, "error: benchmark '%s' is not available here: %s\n", b->name,
                 program.ends_with(".py")
                     ? "its script or a Python with matplotlib is missing (apt-get install python3-matplotlib)"
                     : "its program was not built or installed (configure with -DRBC_BUILD_BENCHMARKS=ON)");
    return failure;
  }
  // The benchmark programs read the example cases from where this rbcflow found them.
  if (!res.cases.empty()) setenv("RBCFLOW_CASES_DIR", res.cases.c_str(), 1);
  std::vector<std::string> argv;
  if (std::string(b->program).ends_with(".py"))
    argv = {RBC_PYTHON, path_of(*b).string(), self};
  else
    argv = {path_of(*b).string()};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_program(argv);
}

namespace {
// Redraws the plots of one folder: ok, failure (a plot failed, or a folder inside it is
// not one to plot), or bad_input (the folder itself is not one). Folders are told apart
// by the file that marks them (study.json, comparison.json, comparison_study.csv,
// rest_shape.csv, summary.json).
int redraw(const std::filesystem::path& dir, bool top) {
  namespace fs = std::filesystem;
  auto json_of = [](const fs::path& f) { return nlohmann::json::parse(std::ifstream(f)); };
  auto plot = [](bool drawn) -> int { return drawn ? ok : failure; };
  auto inside = [&](const fs::path& sub) -> int { return redraw(sub, false) == ok ? ok : failure; };
  int worst = ok;
  if (fs::exists(dir / "study.json")) {
    for (const auto& run : json_of(dir / "study.json").at("runs"))
      worst = std::max(worst, inside(dir / fs::path(run.get<std::string>()).filename()));
    return std::max(worst, plot(run_plot_script("plot_study.py", {dir.string()})));
  }
  if (fs::exists(dir / "comparison.json")) {
    const nlohmann::json j = json_of(dir / "comparison.json");
    std::printf("plot: %s (comparison)\n", dir.c_str());
    return plot(run_plot_script("plot_compare.py",
                                {dir.string(), j.at("sph_run").get<std::string>(), j.at("ib_run").get<std::string>()}));
  }
  if (fs::exists(dir / "comparison_study.csv")) {  // a comparison per study value, in its subfolders
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_directory() && fs::exists(e.path() / "comparison.json")) worst = std::max(worst, inside(e.path()));
    }
    return worst;
  }
  if (fs::exists(dir / "rest_shape.csv")) {
    std::printf("plot: %s (rest shape)\n", dir.c_str());
    return plot(run_plot_script("plot_rest_shape.py", {dir.string()}));
  }
  if (fs::exists(dir / "summary.json") && fs::exists(dir / "case.used.toml")) {
    std::printf("plot: %s (run)\n", dir.c_str());
    return plot(run_plot_script("plot_run.py", {dir.string()}));
  }
  std::fprintf(stderr, "error: %s: %s\n", dir.c_str(),
               top && fs::exists(dir / "case.used.toml")
                   ? "the run has not finished (no summary.json): nothing to plot yet"
                   : "not a finished run, study, comparison or rest-shape folder (no summary.json, study.json, "
                     "comparison.json or rest_shape.csv)");
  return bad_input;
}
}  // namespace

int cmd_plot(const std::filesystem::path& dir) {
  try {
    return redraw(dir, true);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s: %s\n", dir.c_str(), e.what());
    return bad_input;
  }
}

std::string method_of_checkpoint(const std::filesystem::path& file) {
  try {
    return run::checkpoint_format(file) == "rbcflow-ib-checkpoint" ? "ib" : "sph";
  } catch (const std::exception&) {
    return "sph";
  }
}

namespace {

// The MPI ranks this process was started among by mpirun (1 when not).
int launched_ranks() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"}) {
    if (const char* v = std::getenv(var); v != nullptr && std::atoi(v) > 0) return std::atoi(v);
  }
  return 1;
}

// MPI for a study spread over ranks: through the IB reference when it is built (deal.II
// initialises PETSc with it; this loads its module, for an SPH study too), else
// directly; finalised at exit.
void initialise_mpi() {
#ifdef RBC_HAVE_IB
  ib_initialise_mpi();
#else
  int done = 0;
  MPI_Initialized(&done);
  if (done == 0) {
    MPI_Init(nullptr, nullptr);
    std::atexit([] { MPI_Finalize(); });
  }
#endif
}

// The study's index of --value K (cases::study_value_index), or exit 2 naming the values.
std::size_t value_index(const cases::StudyParams& st, const std::string& k, const std::string& file) {
  if (const auto i = cases::study_value_index(st, k)) return *i;
  std::string list;
  for (std::size_t i = 0; i < st.values.size(); ++i) list += (i ? ", " : "") + std::to_string(i) + ": " + st.values[i];
  throw cases::CaseError(file, 0, "study.values",
                         "--value " + k + ": not one of the study's values (" + list +
                             "; --value takes a value's index, its text, or the same quantity)");
}

// --without-cells: the scene less its cells (nothing else changes).
void drop_cells(cases::Scene& s) {
  s.membrane.reset();
  s.cells.clear();
  s.cell_layout.reset();
}

}  // namespace

int cmd_run(const RunArgs& a) {
  auto scene = load(a.input);
  if (!scene) return bad_input;
  bool cell_study_dropped = false;  // --value then names a value of the dropped study: ignored
  if (a.without_cells) {
    const auto varies_cells = [](const std::string& k) {
      return k.starts_with("membrane.") || k.starts_with("cells[") || k.starts_with("cell_layout.") ||
             k.starts_with("contact.");
    };
    if (scene->study && varies_cells(scene->study->parameter)) {
      // Without cells every value of the study is the same run: it runs once, into --out itself.
      std::fprintf(stderr,
                   "note: %s: the study varies a cell key (%s), so without cells its values are one run; "
                   "running it once into %s\n",
                   scene->source_file.c_str(), scene->study->parameter.c_str(), a.out.string().c_str());
      scene->study.reset();
      cell_study_dropped = true;
    }
    drop_cells(*scene);
  }
  return guarded([&]() -> int {
    if (!a.value.empty() && !scene->study && !cell_study_dropped) {
      std::fprintf(stderr, "error: %s: --value runs one value of a [study], and this case has none\n",
                   scene->source_file.c_str());
      return bad_input;
    }
    const int ranks = launched_ranks();
    const bool spread = scene->study && !a.resume && a.value.empty();
    if (ranks > 1 && !spread && a.method == "sph") {
      std::fprintf(stderr,
                   "error: an SPH run uses one process (OpenMP threads: OMP_NUM_THREADS); under mpirun every rank "
                   "would run it into the same folder. mpirun spreads the values of a [study] over the ranks; "
                   "run this case without mpirun\n");
      return bad_input;
    }
    if (!scene->study || a.resume) return run_one(*scene, a, a.out);
    // A one-parameter study: one subfolder per value, then the combined plots.
    const auto& st = *scene->study;
    std::vector<StudyPoint> points = study_points(a.input, st);
    if (a.without_cells) {
      for (StudyPoint& p : points) drop_cells(p.scene);
    }
    if (!a.value.empty()) {  // one value alone (a job array's task); `rbcflow collect` combines them
      const StudyPoint& p = points[value_index(st, a.value, scene->source_file)];
      return run_one(p.scene, a, a.out / p.folder);
    }
    // Under mpirun the values are spread over the ranks, each run on its rank alone.
    int rank = 0;
    if (ranks > 1) {
      initialise_mpi();
      MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    }
    RunArgs mine = a;
    mine.alone = ranks > 1;
    std::vector<std::string> dirs;
    int worst = ok;
    for (std::size_t k = 0; k < points.size(); ++k) {
      const auto dir = a.out / points[k].folder;
      dirs.push_back(dir.string());
      if (static_cast<int>(k % static_cast<std::size_t>(ranks)) != rank) continue;
      if (ranks > 1)
        std::printf("[rank %d of %d] %s = %s\n", rank, ranks, st.parameter.c_str(), points[k].value.c_str());
      worst = std::max(worst, run_one(points[k].scene, mine, dir));
    }
    if (ranks > 1) {
      MPI_Allreduce(MPI_IN_PLACE, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);  // waits for every rank's runs
      if (rank != 0) return worst;
    }
    nlohmann::json j{{"parameter", st.parameter}, {"values", st.values}, {"runs", dirs}};
    run::stamp_version(j);
    io::write_json_atomic(a.out / "study.json", j);
    if (a.plots) run_plot_script("plot_study.py", {a.out.string()});
    return worst;
  });
}

int cmd_collect(const std::filesystem::path& dir, bool plots) {
  namespace fs = std::filesystem;
  return guarded([&]() -> int {
    // The study, from the parameters any of its runs used (each case.used.toml keeps [study]).
    std::optional<cases::Scene> first;
    if (fs::is_directory(dir)) {
      for (const auto& e : fs::directory_iterator(dir)) {
        if (e.is_directory() && fs::exists(e.path() / "case.used.toml")) {
          first = cases::read_case(e.path() / "case.used.toml");
          if (first->study) break;
          first.reset();
        }
      }
    }
    if (!first) {
      std::fprintf(stderr, "error: %s: no run of a study in its subfolders (none has a case.used.toml with [study])\n",
                   dir.c_str());
      return bad_input;
    }
    const cases::StudyParams& st = *first->study;
    std::vector<std::string> dirs, missing;
    for (const auto& v : st.values) {
      const fs::path d = dir / study_folder(st.parameter, v);
      dirs.push_back(d.string());
      if (!fs::exists(d / "summary.json")) missing.push_back(v + " (" + d.string() + ")");
    }
    if (!missing.empty()) {
      std::fprintf(stderr, "error: %s: the study over %s is not complete; no finished run for:\n", dir.c_str(),
                   st.parameter.c_str());
      for (const auto& m : missing) std::fprintf(stderr, "  %s\n", m.c_str());
      return failure;
    }
    nlohmann::json j{{"parameter", st.parameter}, {"values", st.values}, {"runs", dirs}};
    run::stamp_version(j);
    io::write_json_atomic(dir / "study.json", j);
    std::printf("collect: %zu runs of %s -> %s\n", dirs.size(), st.parameter.c_str(), (dir / "study.json").c_str());
    if (plots) run_plot_script("plot_study.py", {dir.string()});
    return ok;
  });
}

namespace {

// Both methods on one scene (or their finished folders), compared into `out`;
// the comparison JSON, or nullopt with the exit code in `rc`.
std::optional<nlohmann::json> compare_one(const cases::Scene& scene, const CompareArgs& a,
                                          const std::filesystem::path& out, std::filesystem::path sph_dir,
                                          std::filesystem::path ib_dir, int& rc) {
  std::filesystem::path dirs[2] = {std::move(sph_dir), std::move(ib_dir)};
  const char* methods[2] = {"sph", "ib"};
  // Both runs are held to the budget before either starts.
  for (int m = 0; m < 2; ++m) {
    const MethodEntry* e = find_method(methods[m]);
    if (dirs[m].empty() && e != nullptr) (void)require_runnable(scene, *e, a.run);
  }
  for (int m = 0; m < 2; ++m) {
    if (!dirs[m].empty()) continue;
    dirs[m] = out / methods[m];
    RunArgs r = a.run;
    r.method = methods[m];
    rc = run_one(scene, r, dirs[m]);
    if (rc != ok) {
      std::fprintf(stderr, "error: the %s run did not complete (exit %d); nothing compared\n", methods[m], rc);
      return std::nullopt;
    }
  }
  rc = ok;
#ifdef RBC_HAVE_IB
  if (!ib::is_root()) return std::nullopt;
#endif
  const cases::ChannelGeometry g(scene.channel);
  nlohmann::json j = comparison::compare_runs(dirs[0], dirs[1], g, out);
  run::stamp_version(j);
  io::write_json_atomic(out / "comparison.json", j);
  auto num = [](const nlohmann::json& v, double scale) { return v.is_null() ? std::nan("") : v.get<double>() * scale; };
  std::printf("\n%-28s %14s %14s\n", scene.name.c_str(), "SPH", "IB");
  std::printf("%-28s %14.4f %14.4f\n", "peak DI", num(j["sph"]["peak_di"], 1), num(j["ib"]["peak_di"], 1));
  std::printf("%-28s %14.4f %14.4f\n", "  at t (ms)", num(j["sph"]["peak_di_time_s"], 1e3),
              num(j["ib"]["peak_di_time_s"], 1e3));
  std::printf("%-28s %14.3f %14.3f\n", "  at centroid x (um)", num(j["sph"]["peak_di_centroid_x_m"], 1e6),
              num(j["ib"]["peak_di_centroid_x_m"], 1e6));
  std::printf("%-28s %14.4f %14.4f\n", "transit of stenosis (ms)", num(j["sph"]["transit_time_s"], 1e3),
              num(j["ib"]["transit_time_s"], 1e3));
  std::printf("%-28s %14.1f %14.1f\n", "wall time (s)", num(j["sph"]["wall_time_s"], 1),
              num(j["ib"]["wall_time_s"], 1));
  std::printf("DI difference over t: max %.4f, RMS %.4f (%zu samples to %.3f ms); peak DI differs by %.2f %%\n",
              j["di_max_abs_difference"].get<double>(), j["di_rms_difference"].get<double>(),
              j["samples"].get<std::size_t>(), j["compared_until_s"].get<double>() * 1e3,
              100 * j["peak_di_relative_difference"].get<double>());
  if (j.contains("di_of_x_max_abs_difference")) {
    std::printf("DI difference over centroid x: max %.4f, RMS %.4f\n", j["di_of_x_max_abs_difference"].get<double>(),
                j["di_of_x_rms_difference"].get<double>());
  }
  if (j.contains("di_timing_rms_difference")) {
    std::printf(
        "DI(t) difference split: timing RMS %.4f (IB's DI where SPH's cell is), shape RMS %.4f (at the same "
        "place), correlation %+.2f; SPH's centroid %+.3f um from IB's at %.3f ms\n",
        j["di_timing_rms_difference"].get<double>(), j["di_shape_rms_difference"].get<double>(),
        j["di_timing_shape_correlation"].get<double>(), j["centroid_x_difference_at_end_m"].get<double>() * 1e6,
        j["compared_until_s"].get<double>() * 1e3);
  }
  if (j.contains("cells")) {
    const nlohmann::json& cj = j["cells"];
    std::printf("\n%-6s %10s %10s %10s %12s %12s\n", "cell", "peak SPH", "peak IB", "differs %", "DI(t) RMS",
                "DI(x) RMS");
    for (std::size_t k = 0; k < cj["per_cell"].size(); ++k) {
      const nlohmann::json& e = cj["per_cell"][k];
      std::printf("%-6zu %10.4f %10.4f %10.2f %12.4f %12.4f\n", k, num(e["sph"]["peak_di"], 1),
                  num(e["ib"]["peak_di"], 1), 100 * num(e["peak_di_relative_difference"], 1),
                  num(e["di_rms_difference"], 1),
                  e.contains("di_of_x_rms_difference") ? num(e["di_of_x_rms_difference"], 1) : std::nan(""));
    }
    auto ens = [&](const char* method, const char* key, double scale) {
      return cj[method].contains(key) ? num(cj[method][key], scale) : std::nan("");
    };
    std::printf("%-28s %14.4f %14.4f\n", "largest peak DI", ens("sph", "peak_di_max", 1), ens("ib", "peak_di_max", 1));
    std::printf("%-28s %14.4f %14.4f\n", "closest cells (um)", ens("sph", "nearest_cell_min_m", 1e6),
                ens("ib", "nearest_cell_min_m", 1e6));
  }
  std::printf("-> %s\n", (out / "comparison.json").string().c_str());
  if (a.run.plots) run_plot_script("plot_compare.py", {out.string(), dirs[0].string(), dirs[1].string()});
  return j;
}

}  // namespace

int cmd_compare(const CompareArgs& a) {
  auto scene = load(a.run.input);
  if (!scene) return bad_input;
  return guarded([&]() -> int {
    if (!scene->membrane) {
      std::fprintf(stderr, "error: %s: compare needs a [membrane] (it compares the cell's deformation)\n",
                   a.run.input.file.c_str());
      return bad_input;
    }
    int rc = ok;
    if (!scene->study) {
      compare_one(*scene, a, a.run.out, a.sph_dir, a.ib_dir, rc);
      return rc;
    }
    // A study: one comparison per value, in OUT/<parameter>=<value>/, reusing
    // the per-value folders of `rbcflow run` studies given as --sph/--ib; then
    // comparison_study.csv with one row per value.
    const auto& st = *scene->study;
    std::vector<std::pair<std::string, nlohmann::json>> rows;
    for (const StudyPoint& p : study_points(a.run.input, st)) {
      auto reuse = [&](const std::filesystem::path& d) { return d.empty() ? d : d / p.folder; };
      const auto j = compare_one(p.scene, a, a.run.out / p.folder, reuse(a.sph_dir), reuse(a.ib_dir), rc);
      if (rc != ok) return rc;
      if (j) rows.emplace_back(p.value, *j);
    }
#ifdef RBC_HAVE_IB
    if (!ib::is_root()) return ok;
#endif
    std::string csv =
        "value,peak_di_sph,peak_di_ib,peak_di_relative_difference,di_rms_difference,di_of_x_rms_difference\n";
    std::printf("\n%s study: SPH against IB\n%-16s %10s %10s %10s %12s %12s\n", st.parameter.c_str(), "value",
                "peak SPH", "peak IB", "differ %", "DI(t) RMS", "DI(x) RMS");
    for (const auto& [v, j] : rows) {
      auto get = [&](const nlohmann::json& x) { return x.is_number() ? x.get<double>() : std::nan(""); };
      const double ps = get(j["sph"]["peak_di"]), pi = get(j["ib"]["peak_di"]);
      const double rel = get(j["peak_di_relative_difference"]), rms = get(j["di_rms_difference"]);
      const double rms_x = j.contains("di_of_x_rms_difference") ? get(j["di_of_x_rms_difference"]) : std::nan("");
      std::printf("%-16s %10.4f %10.4f %10.2f %12.4f %12.4f\n", v.c_str(), ps, pi, 100 * rel, rms, rms_x);
      char line[256];
      std::snprintf(line, sizeof line, "%s,%.10g,%.10g,%.10g,%.10g,%.10g\n", v.c_str(), ps, pi, rel, rms, rms_x);
      csv += line;
    }
    io::write_text_atomic(a.run.out / "comparison_study.csv", csv);
    std::printf("-> %s\n", (a.run.out / "comparison_study.csv").string().c_str());
    return ok;
  });
}

int cmd_keys() {
  std::fputs(cases::case_reference_markdown().c_str(), stdout);
  return ok;
}

}  // namespace rbc::app
