#include <rbc/cases/reader.hpp>
#include <rbc/ib/run.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/io/atomic_file.hpp>
#include <rbc/io/contract.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/run_support.hpp>
#include <rbc/membrane/metrics.hpp>

#include <deal.II/base/data_out_base.h>
#include <deal.II/base/mpi.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>

namespace rbc::ib {

namespace {

namespace c = io::contract;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_ib_stop_signal(int sig) { g_signal = sig; }

// MPI and PETSc, initialised once per process and finalised at exit.
std::unique_ptr<dealii::Utilities::MPI::MPI_InitFinalize> g_mpi;

void ensure_mpi() {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (initialised != 0) return;
  static int argc = 1;
  static char name[] = "rbcflow";
  static char* argv_storage[] = {name, nullptr};
  static char** argv = argv_storage;
  g_mpi = std::make_unique<dealii::Utilities::MPI::MPI_InitFinalize>(argc, argv, 1);
}

// A PVD record of the VTU snapshots, rewritten after each one (rank 0).
class PvdRecord {
 public:
  PvdRecord(std::filesystem::path dir, std::string name) : dir_(std::move(dir)), name_(std::move(name)) {}
  void add(Solver& solver, bool root) {
    const auto index = static_cast<unsigned>(entries_.size());
    solver.write_fields(dir_.string(), name_, index);
    char pvtu[64];
    std::snprintf(pvtu, sizeof pvtu, "%s_%04u.pvtu", name_.c_str(), index);
    entries_.emplace_back(solver.time(), pvtu);
    if (!root) return;
    std::ofstream f(dir_ / (name_ + ".pvd"));
    dealii::DataOutBase::write_pvd_record(f, entries_);
    if (const membrane::Nodes* x = solver.cell()) {
      // The membrane as a closed polyline (VTK XML PolyData) with its own time record.
      char vtp[64];
      std::snprintf(vtp, sizeof vtp, "%s_membrane_%04u.vtp", name_.c_str(), index);
      write_membrane_vtp(dir_ / vtp, *x, solver.channel().length(), solver.node_velocity());
      membrane_entries_.emplace_back(solver.time(), vtp);
      std::ofstream m(dir_ / (name_ + "_membrane.pvd"));
      dealii::DataOutBase::write_pvd_record(m, membrane_entries_);
    }
  }

 private:
  std::filesystem::path dir_;
  std::string name_;
  std::vector<std::pair<double, std::string>> entries_, membrane_entries_;

  static void write_membrane_vtp(const std::filesystem::path& file, const membrane::Nodes& x, double length,
                                 const membrane::Nodes& v) {
    const auto n = x.cols();
    // Drawn inside the periodic channel: shifted by the whole periods of its leftmost node.
    const double shift = length * std::floor(x.row(0).minCoeff() / length);
    std::ofstream f(file);
    f << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\">\n<PolyData>\n"
      << "<Piece NumberOfPoints=\"" << n << "\" NumberOfLines=\"1\">\n<Points>\n"
      << "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    f.precision(10);
    for (Eigen::Index k = 0; k < n; ++k) f << x(0, k) - shift << ' ' << x(1, k) << " 0\n";
    f << "</DataArray>\n</Points>\n<PointData Vectors=\"velocity\">\n"
      << "<DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (Eigen::Index k = 0; k < n; ++k) f << v(0, k) << ' ' << v(1, k) << " 0\n";
    f << "</DataArray>\n</PointData>\n<Lines>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
    for (Eigen::Index k = 0; k <= n; ++k) f << (k % n) << ' ';
    f << "\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">" << n + 1
      << "</DataArray>\n</Lines>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  }
};

}  // namespace

bool is_root() {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (initialised == 0) return true;
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  return rank == 0;
}

io::RunResult run(const cases::Scene& scene, const io::RunOptions& opt) {
  if (opt.resume) {
    throw cases::CaseError(scene.source_file, 0, "--resume", "the IB reference does not write checkpoints; rerun it");
  }
  ensure_mpi();
  MPI_Comm comm = MPI_COMM_WORLD;
  const bool root = dealii::Utilities::MPI::this_mpi_process(comm) == 0;
  if (root) std::filesystem::create_directories(opt.out);
  MPI_Barrier(comm);
  const std::string case_text = cases::to_case_toml(scene);
  if (root) io::write_text_atomic(opt.out / c::case_used, case_text);

  const auto t_start = Clock::now();
  Solver solver(scene, comm);
  const double setup_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  const IbNumbers& num = solver.numbers();
  const double t_end = scene.time.end;
  const bool has_cell = solver.cell() != nullptr;
  const auto& g = solver.channel();

  std::vector<std::string> cols{std::string(c::col::t), std::string(c::col::dt), std::string(c::col::u_max),
                                std::string(c::col::u_mean), std::string(c::col::kinetic_energy), "divergence_l2"};
  if (has_cell) {
    for (auto& k : io::cell_columns()) cols.push_back(k);
  }
  std::optional<io::CsvWriter> ts;
  std::optional<io::CellOutputs> cell_out;
  if (root) {
    ts.emplace(opt.out / c::timeseries, cols);
    if (has_cell) cell_out.emplace(opt.out, g.upper_outline(901), false);
  }
  auto metrics = [&] {
    const double u_cell = membrane::mean_velocity(solver.node_velocity()).x();
    return io::measure_cell(*solver.cell(), u_cell, [&](const Eigen::Vector2d& q) { return g.signed_distance(q); });
  };
  auto sample = [&] {
    const FlowDiagnostics d = solver.diagnostics();  // collective
    if (!root) return;
    std::vector<double> row{solver.time(), num.dt, d.u_max, d.u_mean, d.kinetic_energy, d.divergence_l2};
    if (has_cell) {
      const auto r = metrics().row();
      row.insert(row.end(), r.begin(), r.end());
    }
    ts->row(row);
  };
  auto profile = [&] {
    std::optional<double> cx;
    if (has_cell) cx = membrane::centroid(*solver.cell()).x();
    // Every rank probes (collective); rank 0 writes.
    io::write_profile(root ? opt.out / c::profile : std::filesystem::path(), scene, g, cx, solver.time(),
                      [&](const Eigen::Vector2d& q) { return solver.probe_velocity(q); });
  };
  std::optional<PvdRecord> fields;
  if (scene.output.fields) fields.emplace(opt.out, "fields");

  io::RunResult res;
  res.status = "completed";
  const std::vector<double>& shape_times = scene.output.shape_times;
  std::size_t next_shape = 0;
  double next_sample = scene.time.sample_interval, next_field = scene.time.field_interval;
  bool profile_done = false;
  const double x_throat = 0.5 * (g.throat_start() + g.throat_end());
  if (cell_out && !g.is_stenosed()) cell_out->throat_done = true;
  sample();
  if (fields) fields->add(solver, root);
  while (has_cell && next_shape < shape_times.size() && shape_times[next_shape] <= 0.0) {
    if (root) cell_out->keep_shape(0.0, *solver.cell());
    ++next_shape;
  }

  g_signal = 0;
  auto old_int = std::signal(SIGINT, on_ib_stop_signal);
  auto old_term = std::signal(SIGTERM, on_ib_stop_signal);
  io::Progress progress("ib", 0.0, t_end, opt.progress && root);
  const auto t_loop = Clock::now();
  const double eps = 1e-9 * num.dt;
  while (solver.time() < t_end - 0.5 * num.dt) {
    if (const auto bad = solver.step()) {
      res.status = "unstable";
      res.message = bad->message();
      PvdRecord last_good(opt.out, "last_good");
      last_good.add(solver, root);
      break;
    }
    const double t = solver.time();
    if (t >= next_sample - eps) {
      sample();
      if (cell_out) cell_out->keep_throat_shape(t, *solver.cell(), membrane::centroid(*solver.cell()).x(), x_throat, g.length());
      next_sample += scene.time.sample_interval;
    }
    if (t >= next_field - eps) {
      if (fields) fields->add(solver, root);
      next_field += scene.time.field_interval;
    }
    while (has_cell && next_shape < shape_times.size() && t >= shape_times[next_shape] - eps) {
      if (root) cell_out->keep_shape(t, *solver.cell());
      ++next_shape;
    }
    if (!profile_done && t >= scene.output.profile_time - eps) {
      profile();
      profile_done = true;
    }
    const int sig = dealii::Utilities::MPI::max(static_cast<int>(g_signal), comm);
    if (sig != 0) {
      res.status = "interrupted";
      res.signal = sig;
      res.message = std::string(sig == SIGINT ? "SIGINT" : "SIGTERM") + " at t = " + std::to_string(t * 1e3) +
                    " ms; the outputs up to then are complete (the IB method does not resume)";
      break;
    }
    char detail[160];
    const double el = std::chrono::duration<double>(Clock::now() - t_loop).count();
    std::snprintf(detail, sizeof detail, "step %ld  dt %.3g s  %llu dofs  %.2f s/step", solver.steps(), num.dt, num.dofs,
                  el / static_cast<double>(std::max(1L, solver.steps())));
    progress.update(t, detail);
  }
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  progress.finish();
  if (res.status == "completed" && !profile_done) profile();

  const double loop_s = std::chrono::duration<double>(Clock::now() - t_loop).count();
  res.wall_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  res.steps = solver.steps();
  res.unknowns = static_cast<long long>(num.dofs);
  res.unknown_steps_per_s = loop_s > 0 ? static_cast<double>(num.dofs) * static_cast<double>(res.steps) / loop_s : 0.0;
  const FlowDiagnostics d = solver.diagnostics();
  if (root) {
    nlohmann::json j{{c::key::status, res.status},
                     {c::key::method, "ib"},
                     {"case", scene.name},
                     {c::key::wall_time, res.wall_time_s},
                     {"setup_time_s", setup_s},
                     {c::key::steps, res.steps},
                     {c::key::dofs, num.dofs},
                     {"cells", num.cells},
                     {"mpi_ranks", num.ranks},
                     {"dof_steps_per_s", res.unknown_steps_per_s},
                     {"time_per_step_s", res.steps > 0 ? loop_s / static_cast<double>(res.steps) : 0.0},
                     {c::key::u_max, d.u_max},
                     {"u_mean_mps", d.u_mean},
                     {"divergence_l2", d.divergence_l2},
                     {c::key::t_end, solver.time()},
                     {"profile_time_s", scene.output.profile_time},
                     {"numerics",
                      {{"degree", num.degree},
                       {"h_min_m", num.h_min},
                       {"dt_s", num.dt},
                       {"dt_explicit_scale_s", num.dt_explicit},
                       {"coupling", scene.ib.coupling == cases::IbCoupling::semi_implicit ? "semi-implicit" : "explicit"},
                       {"convection", scene.ib.convection},
                       {"factorisations", solver.factorisations()},
                       {"membrane_refinement", scene.ib.membrane_refinement},
                       {"band_refits", solver.adaptations()},
                       {"factorisation_time_s", solver.factorisation_seconds()}}}};
    if (has_cell) {
      const auto& m = *scene.membrane;
      j["cell"] = io::cell_json(metrics(), m.area_target(), m.nodes * m.l0);
    }
    if (!g.is_stenosed()) {
      j["u_max_poiseuille_mps"] =
          cases::poiseuille_u_max(scene.driving.pressure_gradient, g.inlet_height(), scene.fluid.viscosity);
    }
    if (!res.message.empty()) j["message"] = res.message;
    io::write_json_atomic(opt.out / c::summary, j);
    if (res.status == "completed" && scene.output.plots && opt.plot) opt.plot(opt.out);
  }
  return res;
}

}  // namespace rbc::ib
