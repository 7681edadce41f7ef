#include <rbc/cases/reader.hpp>
#include <rbc/ib/run.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/io/atomic_file.hpp>
#include <rbc/io/checkpoint.hpp>
#include <rbc/io/contract.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/record.hpp>
#include <rbc/io/run_support.hpp>
#include <rbc/membrane/metrics.hpp>

#include <deal.II/base/data_out_base.h>
#include <deal.II/base/mpi.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>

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

// The snapshots of one output name: VTU/PVTU listed in `name.pvd`, HDF5
// listed in the XDMF time series `name.xdmf`, and the membrane as VTP in
// `name_membrane.pvd`. The lists are rewritten after each snapshot (rank 0,
// temporary file and rename), and go into checkpoints so that a resumed run
// carries on the same lists.
class SnapshotRecord {
 public:
  SnapshotRecord(std::filesystem::path dir, std::string name) : dir_(std::move(dir)), name_(std::move(name)) {}

  void add(Solver& solver, bool root) {
    const auto index = static_cast<unsigned>(entries_.size());
    const FieldFiles files = solver.write_fields(dir_.string(), name_, index);
    Entry e{solver.time(), files.pvtu, {}, files.xdmf_entry};
    if (const membrane::Nodes* x = solver.cell()) {
      char vtp[64];
      std::snprintf(vtp, sizeof vtp, "%s_membrane_%05u.vtp", name_.c_str(), index);
      e.vtp = vtp;
      if (root) write_membrane_vtp(dir_ / vtp, *x, solver.channel().length(), solver.node_velocity());
    }
    entries_.push_back(std::move(e));
    if (root) write_lists();
  }

  void put(io::Record& r) const {
    std::vector<double>& times = r.reals[name_ + ".times"];
    for (std::size_t i = 0; i < entries_.size(); ++i) {
      times.push_back(entries_[i].t);
      const std::string k = name_ + "." + std::to_string(i);
      r.texts[k + ".pvtu"] = entries_[i].pvtu;
      r.texts[k + ".vtp"] = entries_[i].vtp;
      r.texts[k + ".xdmf"] = entries_[i].xdmf;
    }
  }

  void get(const io::Record& r) {
    entries_.clear();
    const std::vector<double>& times = r.real(name_ + ".times");
    for (std::size_t i = 0; i < times.size(); ++i) {
      const std::string k = name_ + "." + std::to_string(i);
      entries_.push_back({times[i], r.text(k + ".pvtu"), r.text(k + ".vtp"), r.text(k + ".xdmf")});
    }
  }

 private:
  struct Entry {
    double t;
    std::string pvtu, vtp, xdmf;
  };
  std::filesystem::path dir_;
  std::string name_;
  std::vector<Entry> entries_;

  void write_lists() const {
    std::vector<std::pair<double, std::string>> vtu, vtp;
    std::string xdmf =
        "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n  <Domain>\n"
        "    <Grid Name=\"CellTime\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (const Entry& e : entries_) {
      vtu.emplace_back(e.t, e.pvtu);
      if (!e.vtp.empty()) vtp.emplace_back(e.t, e.vtp);
      xdmf += e.xdmf;
    }
    xdmf += "    </Grid>\n  </Domain>\n</Xdmf>\n";
    auto pvd = [](const std::vector<std::pair<double, std::string>>& list) {
      std::ostringstream os;
      dealii::DataOutBase::write_pvd_record(os, list);
      return os.str();
    };
    io::write_text_atomic(dir_ / (name_ + ".pvd"), pvd(vtu));
    io::write_text_atomic(dir_ / (name_ + ".xdmf"), xdmf);
    if (!vtp.empty()) io::write_text_atomic(dir_ / (name_ + "_membrane.pvd"), pvd(vtp));
  }

  static void write_membrane_vtp(const std::filesystem::path& file, const membrane::Nodes& x, double length,
                                 const membrane::Nodes& v) {
    const auto n = x.cols();
    // Drawn inside the periodic channel: shifted by the whole periods of its leftmost node.
    const double shift = length * std::floor(x.row(0).minCoeff() / length);
    std::ostringstream f;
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
    io::write_text_atomic(file, f.str());
  }
};

// ---- checkpoints ---------------------------------------------------------------

constexpr const char* kCheckpointFormat = "rbcflow-ib-checkpoint";
constexpr double kCheckpointVersion = 1.0;


io::Record to_record(const SolverState& st, const io::OutputCursor& cursor, const SnapshotRecord* fields,
                     const std::string& case_text) {
  io::Record r;
  io::stamp(r, kCheckpointFormat, kCheckpointVersion, case_text);
  io::put(r, cursor);
  r.scalars["time"] = st.time;
  r.scalars["steps"] = static_cast<double>(st.steps);
  r.scalars["dofs"] = static_cast<double>(st.dofs);
  r.scalars["ranks"] = st.ranks;
  r.reals["x"] = io::flatten(st.x);
  r.reals["v"] = io::flatten(st.v);
  r.reals["x_at_adapt"] = io::flatten(st.x_at_adapt);
  r.scalars["band_fits"] = static_cast<double>(st.band_fits.size());
  std::vector<double>& fits = r.reals["band_fit_positions"];
  for (const membrane::Nodes& f : st.band_fits) fits.insert(fits.end(), f.data(), f.data() + f.size());
  r.reals["solution"] = st.solution;
  r.reals["support_x"] = st.support_x;
  r.reals["support_y"] = st.support_y;
  r.reals["component"] = st.component;
  if (fields) fields->put(r);
  return r;
}

std::pair<SolverState, io::OutputCursor> from_record(const io::Record& r, const std::string& case_text,
                                                     const std::filesystem::path& file) {
  io::check_stamp(r, kCheckpointFormat, kCheckpointVersion, case_text, file);
  SolverState st;
  st.time = r.scalar("time");
  st.steps = static_cast<long>(r.scalar("steps"));
  st.dofs = static_cast<unsigned long long>(r.scalar("dofs"));
  st.ranks = static_cast<int>(r.scalar("ranks"));
  st.x = io::unflatten(r.real("x"));
  st.v = io::unflatten(r.real("v"));
  st.x_at_adapt = io::unflatten(r.real("x_at_adapt"));
  const auto n_fits = static_cast<std::size_t>(r.scalar("band_fits"));
  const std::vector<double>& fits = r.real("band_fit_positions");
  const auto per_fit = static_cast<std::size_t>(st.x.size());
  if (st.v.size() != st.x.size() || fits.size() != n_fits * per_fit) {
    throw std::runtime_error(file.string() + ": membrane arrays of inconsistent length (corrupt?)");
  }
  for (std::size_t k = 0; k < n_fits; ++k) {
    st.band_fits.push_back(io::unflatten({fits.begin() + static_cast<long>(k * per_fit),
                                  fits.begin() + static_cast<long>((k + 1) * per_fit)}));
  }
  st.solution = r.real("solution");
  st.support_x = r.real("support_x");
  st.support_y = r.real("support_y");
  st.component = r.real("component");
  return {st, io::get_cursor(r)};
}

}  // namespace

bool is_root() {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (initialised == 0) return true;
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  return rank == 0;
}

IbNumbers ib_numbers(const cases::Scene& scene) {
  ensure_mpi();
  const Solver solver(scene, MPI_COMM_WORLD);
  return solver.numbers();
}

io::RunResult run(const cases::Scene& scene, const io::RunOptions& opt) {
  ensure_mpi();
  MPI_Comm comm = MPI_COMM_WORLD;
  const bool root = dealii::Utilities::MPI::this_mpi_process(comm) == 0;
  const std::string case_text = cases::to_case_toml(scene);
  const auto checkpoint_file = opt.out / "checkpoint.h5";
  if (!opt.resume) {
    if (root) std::filesystem::create_directories(opt.out);
    MPI_Barrier(comm);
    if (root) io::write_text_atomic(opt.out / c::case_used, case_text);
  }

  const auto t_start = Clock::now();
  Solver solver(scene, comm);
  std::optional<SnapshotRecord> fields;
  if (scene.output.fields) fields.emplace(opt.out, "fields");
  const bool has_cell = solver.cell() != nullptr;
  const auto& g = solver.channel();
  io::OutputCursor cursor{scene.time.sample_interval, scene.time.field_interval, 0, false,
                          !has_cell || !g.is_stenosed()};
  if (opt.resume) {
    // Every rank reads the checkpoint; each takes its own part of the solution.
    const io::Record r = io::read_record(checkpoint_file);
    auto [st, cur] = from_record(r, case_text, checkpoint_file);
    try {
      solver.restore(st);
    } catch (const std::exception& e) {
      throw std::runtime_error(checkpoint_file.string() + ": " + e.what());
    }
    cursor = cur;
    if (fields) fields->get(r);
  }
  const double setup_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  const IbNumbers& num = solver.numbers();
  const double t_end = scene.time.end;
  const long steps_at_start = solver.steps();

  std::vector<std::string> cols{std::string(c::col::t), std::string(c::col::dt), std::string(c::col::u_max),
                                std::string(c::col::u_mean), std::string(c::col::kinetic_energy), "divergence_l2"};
  if (has_cell) {
    for (auto& k : io::cell_columns()) cols.push_back(k);
  }
  std::optional<io::CsvWriter> ts;
  std::optional<io::CellOutputs> cell_out;
  if (root) {
    // A resumed run drops what was written after its checkpoint, then appends.
    if (opt.resume) {
      io::truncate_csv_after(opt.out / c::timeseries, solver.time() * (1 + 1e-12));
      if (has_cell) io::truncate_csv_after(opt.out / c::shapes, solver.time() * (1 + 1e-12));
    }
    ts.emplace(opt.out / c::timeseries, cols, opt.resume);
    if (has_cell) {
      cell_out.emplace(opt.out, g.upper_outline(901), opt.resume);
      cell_out->throat_done = cursor.throat_done;
    }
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
  // Collective: the state is gathered on rank 0, which writes it.
  auto checkpoint = [&](const std::filesystem::path& file, const SnapshotRecord* snapshots) {
    const SolverState st = solver.state();
    if (root) io::write_record_atomic(file, to_record(st, cursor, snapshots, case_text));
  };

  io::RunResult res;
  res.status = "completed";
  const std::vector<double>& shape_times = scene.output.shape_times;
  const double x_throat = 0.5 * (g.throat_start() + g.throat_end());
  if (!opt.resume) {
    sample();
    if (fields) fields->add(solver, root);
    while (has_cell && cursor.next_shape < shape_times.size() && shape_times[cursor.next_shape] <= 0.0) {
      if (root) cell_out->keep_shape(0.0, *solver.cell());
      ++cursor.next_shape;
    }
  }
  const double checkpoint_interval = scene.output.checkpoint_interval;
  double next_checkpoint = checkpoint_interval > 0
                               ? (std::floor(solver.time() / checkpoint_interval + 1e-9) + 1) * checkpoint_interval
                               : std::numeric_limits<double>::infinity();

  g_signal = 0;
  auto old_int = std::signal(SIGINT, on_ib_stop_signal);
  auto old_term = std::signal(SIGTERM, on_ib_stop_signal);
  io::Progress progress("ib", solver.time(), t_end, opt.progress && root);
  const auto t_loop = Clock::now();
  const double eps = 1e-9 * num.dt;
  double dof_steps = 0.0;  // the band mesh changes size: unknowns summed over the steps
  while (solver.time() < t_end - 0.5 * num.dt) {
    if (const auto bad = solver.step()) {
      res.status = "unstable";
      res.message = bad->message();
      // The state before the failed step, as fields to look at and as a checkpoint.
      SnapshotRecord last_good(opt.out, "last_good");
      last_good.add(solver, root);
      checkpoint(opt.out / "last_good_checkpoint.h5", fields ? &*fields : nullptr);
      break;
    }
    dof_steps += static_cast<double>(num.dofs);  // the mesh this step solved on (a re-fit comes first)
    const double t = solver.time();
    if (t >= cursor.next_sample - eps) {
      sample();
      if (cell_out) {
        cell_out->keep_throat_shape(t, *solver.cell(), membrane::centroid(*solver.cell()).x(), x_throat, g.length());
      }
      if (cell_out) cursor.throat_done = cell_out->throat_done;  // rank 0's cursor is the one checkpointed
      cursor.next_sample += scene.time.sample_interval;
    }
    if (t >= cursor.next_field - eps) {
      if (fields) fields->add(solver, root);
      cursor.next_field += scene.time.field_interval;
    }
    while (has_cell && cursor.next_shape < shape_times.size() && t >= shape_times[cursor.next_shape] - eps) {
      if (root) cell_out->keep_shape(t, *solver.cell());
      ++cursor.next_shape;
    }
    if (!cursor.profile_done && t >= scene.output.profile_time - eps) {
      profile();
      cursor.profile_done = true;
    }
    if (t >= next_checkpoint - eps) {
      checkpoint(checkpoint_file, fields ? &*fields : nullptr);
      next_checkpoint += checkpoint_interval;
    }
    const int sig = dealii::Utilities::MPI::max(static_cast<int>(g_signal), comm);
    if (sig != 0) {
      checkpoint(checkpoint_file, fields ? &*fields : nullptr);
      res.status = "interrupted";
      res.signal = sig;
      res.message = std::string(sig == SIGINT ? "SIGINT" : "SIGTERM") + " at t = " + std::to_string(t * 1e3) +
                    " ms; resume with: rbcflow run --resume " + opt.out.string() +
                    (num.ranks > 1 ? " (on " + std::to_string(num.ranks) + " MPI ranks: bit for bit on as many)" : std::string());
      break;
    }
    char detail[160];
    const double el = std::chrono::duration<double>(Clock::now() - t_loop).count();
    std::snprintf(detail, sizeof detail, "step %ld  dt %.3g s  %llu dofs  %.2f s/step", solver.steps(), num.dt, num.dofs,
                  el / static_cast<double>(std::max(1L, solver.steps() - steps_at_start)));
    progress.update(t, detail);
  }
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  progress.finish();
  if (res.status == "completed" && !cursor.profile_done) profile();
  if (res.status == "completed") checkpoint(checkpoint_file, fields ? &*fields : nullptr);

  const double loop_s = std::chrono::duration<double>(Clock::now() - t_loop).count();
  res.wall_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  res.steps = solver.steps();
  res.unknowns = static_cast<long long>(num.dofs);
  res.unknown_steps_per_s = loop_s > 0 ? dof_steps / loop_s : 0.0;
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
                     {"resumed", opt.resume},
                     {"dof_steps_per_s", res.unknown_steps_per_s},
                     {"time_per_step_s",
                      res.steps > steps_at_start ? loop_s / static_cast<double>(res.steps - steps_at_start) : 0.0},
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
