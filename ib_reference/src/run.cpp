// The IB reference as the run driver sees it (rbc/run/method.hpp): the
// solver steps; the driver schedules and writes. Every member is called on
// every MPI rank; rank 0 writes.

#include <rbc/cases/cell.hpp>
#include <rbc/cases/periodic.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/ib/run.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/io/record.hpp>
#include <rbc/io/snapshots.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/run/contract.hpp>
#include <rbc/run/driver.hpp>

#include <deal.II/base/mpi.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>

namespace rbc::ib {

namespace {

using Clock = std::chrono::steady_clock;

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

// The solver state's one table (see io::RecordWriter). The band re-fits are
// a list of point sets, stored as their count and one concatenated array.
template <class State, class Visit>
void describe(State& st, Visit&& v) {
  v("time", st.time);
  v("steps", st.steps);
  v("dofs", st.dofs);
  v("ranks", st.ranks);
  v("x", st.x);
  v("v", st.v);
  v("x_at_adapt", st.x_at_adapt);
  v("solution", st.solution);
  v("support_x", st.support_x);
  v("support_y", st.support_y);
  v("component", st.component);
}

class IbMethod final : public run::Method {
 public:
  IbMethod(const cases::Scene& scene, MPI_Comm comm)
      : comm_(comm),
        root_(dealii::Utilities::MPI::this_mpi_process(comm) == 0),
        ib_(scene.ib),
        solver_(scene, comm),
        setup_s_(std::chrono::duration<double>(Clock::now() - t0_).count()) {}

  std::string_view name() const override { return "ib"; }
  std::string_view checkpoint_format() const override { return "rbcflow-ib-checkpoint"; }
  double checkpoint_version() const override { return 1.0; }
  bool writes() const override { return root_; }
  void synchronise() const override { MPI_Barrier(comm_); }
  int agree_on_signal(int sig) const override { return dealii::Utilities::MPI::max(sig, comm_); }
  double setup_seconds() const override { return setup_s_; }
  const cases::ChannelGeometry& channel() const override { return solver_.channel(); }

  double time() const override { return solver_.time(); }
  long steps() const override { return solver_.steps(); }
  // One step of Δt (the solver's step is fixed); a failed step leaves the state before it.
  std::optional<cases::Failure> advance(double /*target*/) override {
    auto bad = solver_.step();
    if (!bad) dof_steps_ += static_cast<double>(solver_.numbers().dofs);  // the mesh this step solved on
    return bad;
  }

  std::vector<std::string> extra_columns() const override { return {"divergence_l2"}; }
  run::FlowSample sample() const override {
    const FlowDiagnostics d = solver_.diagnostics();
    return {solver_.numbers().dt, d.u_max, d.u_mean, d.kinetic_energy, {d.divergence_l2}};
  }
  const membrane::Nodes* cell() const override { return solver_.cell(); }
  double cell_velocity() const override {
    if (solver_.cells().size() > 1) return solver_.cell_velocities().front();
    return membrane::mean_velocity(solver_.node_velocity()).x();
  }
  std::vector<const membrane::Nodes*> cells() const override { return solver_.cells(); }
  std::vector<double> cell_velocities() const override { return solver_.cell_velocities(); }
  Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const override { return solver_.probe_velocity(q); }

  void open_fields(const std::filesystem::path& dir, const io::Record* resumed) override {
    fields_.emplace(dir, "fields");
    if (resumed) fields_->get(*resumed);
  }
  void write_fields() override { add_snapshot(*fields_); }
  void write_fields_once(const std::filesystem::path& dir, const std::string& name) override {
    io::SnapshotSeries once(dir, name);
    add_snapshot(once);
  }

  void save(io::Record& r) const override {
    const SolverState st = solver_.state();  // collective; complete on rank 0
    describe(st, io::RecordWriter(r));
    r.scalars["band_fits"] = static_cast<double>(st.band_fits.size());
    std::vector<double>& fits = r.reals["band_fit_positions"];
    for (const membrane::Nodes& f : st.band_fits) fits.insert(fits.end(), f.data(), f.data() + f.size());
    if (fields_) fields_->put(r);
  }
  void restore(const io::Record& r) override {
    SolverState st;
    describe(st, io::RecordReader(r));
    const double fits_stored = r.scalar("band_fits");
    const std::vector<double>& fits = r.real("band_fit_positions");
    const auto per_fit = static_cast<std::size_t>(st.x.size());
    if (!(fits_stored >= 0.0 && fits_stored == std::floor(fits_stored) &&
          fits_stored * static_cast<double>(per_fit) == static_cast<double>(fits.size())) ||
        (per_fit == 0 && fits_stored > 0.0) || st.v.size() != st.x.size() || !st.x.allFinite() ||
        !std::all_of(fits.begin(), fits.end(), [](double v) { return std::isfinite(v); })) {
      throw std::runtime_error("membrane arrays of inconsistent length or not finite (corrupt?)");
    }
    if (!(std::isfinite(st.time) && st.time >= 0.0 && st.steps >= 0) || st.x_at_adapt.cols() != st.x.cols() ||
        !st.x_at_adapt.allFinite() ||
        !std::all_of(st.solution.begin(), st.solution.end(), [](double v) { return std::isfinite(v); })) {
      throw std::runtime_error("the time, the band's last fit or the solution is out of range (corrupt?)");
    }
    const auto n_fits = static_cast<std::size_t>(fits_stored);
    for (std::size_t k = 0; k < n_fits; ++k) {
      st.band_fits.push_back(io::unflatten(
          {fits.begin() + static_cast<long>(k * per_fit), fits.begin() + static_cast<long>((k + 1) * per_fit)}));
    }
    solver_.restore(st);
  }
  std::string resume_note() const override {
    const int ranks = solver_.numbers().ranks;
    return ranks > 1 ? " (on " + std::to_string(ranks) + " MPI ranks: bit for bit on as many)" : std::string();
  }

  double resolution() const override { return solver_.numbers().h_min; }
  std::string resolution_key() const override { return "the smallest cell"; }
  long long unknowns() const override { return static_cast<long long>(solver_.numbers().dofs); }
  double unknown_steps() const override { return dof_steps_; }
  std::string progress_detail(double loop_s, long steps_done) const override {
    char buf[160];
    std::snprintf(buf, sizeof buf, "step %ld  dt %.3g s  %llu dofs  %.2f s/step", solver_.steps(), solver_.numbers().dt,
                  solver_.numbers().dofs, loop_s / static_cast<double>(std::max(1L, steps_done)));
    return buf;
  }
  void summarise(nlohmann::json& j, const run::FlowSample& last, const run::LoopStats& loop) const override {
    const IbNumbers& num = solver_.numbers();
    j[run::contract::key::dofs] = num.dofs;
    j["cells"] = num.cells;
    j["mpi_ranks"] = num.ranks;
    j["dof_steps_per_s"] = loop.unknown_steps_per_s;
    const long done = solver_.steps() - loop.steps_at_start;
    j["time_per_step_s"] = done > 0 ? loop.loop_seconds / static_cast<double>(done) : 0.0;
    j["divergence_l2"] = last.extra.at(0);
    j["numerics"] = {{"degree", num.degree},
                     {"h_min_m", num.h_min},
                     {"dt_s", num.dt},
                     {"dt_explicit_scale_s", num.dt_explicit},
                     {"coupling", ib_.coupling == cases::IbCoupling::semi_implicit ? "semi-implicit" : "explicit"},
                     {"convection", ib_.convection},
                     {"factorisations", solver_.factorisations()},
                     {"membrane_refinement", ib_.membrane_refinement},
                     {"band_refits", solver_.adaptations()},
                     {"factorisation_time_s", solver_.factorisation_seconds()}};
  }

 private:
  // Velocity and pressure by deal.II's writers (every rank), the membrane
  // as a polyline drawn inside the periodic channel (shifted by the whole
  // periods of its leftmost node; rank 0), then the lists.
  void add_snapshot(io::SnapshotSeries& series) {
    const auto index = static_cast<unsigned>(series.size());
    const FieldFiles files = solver_.write_fields(series.dir().string(), series.name(), index);
    io::SnapshotSeries::Entry e{solver_.time(), files.pvtu, {}, files.xdmf_entry};
    if (const membrane::Nodes* x = solver_.cell()) {
      char vtp[64];
      std::snprintf(vtp, sizeof vtp, "%s_membrane_%05u.vtp", series.name().c_str(), index);
      e.vtp = vtp;
      if (root_ && solver_.cells().size() > 1) {
        // Every cell's ring, one polyline each, with its nodes' velocities.
        std::vector<Eigen::Matrix2Xd> rings, velocities;
        Eigen::Index col = 0;
        for (const membrane::Nodes* c : solver_.cells()) {
          rings.push_back(cases::drawn_in_period(*c, solver_.channel().length()));
          velocities.emplace_back(solver_.node_velocity().middleCols(col, c->cols()));
          col += c->cols();
        }
        io::write_polylines_vtp(series.dir() / vtp, rings, true, "velocity", velocities);
      } else if (root_) {
        io::write_ring_vtp(series.dir() / vtp, cases::drawn_in_period(*x, solver_.channel().length()), "velocity",
                           solver_.node_velocity());
      }
    }
    series.add(std::move(e), root_);
  }

  Clock::time_point t0_ = Clock::now();  // before the solver is set up
  MPI_Comm comm_;
  bool root_;
  cases::IbParams ib_;
  Solver solver_;
  double setup_s_;
  double dof_steps_ = 0.0;  // the band mesh changes size: unknowns summed over the steps
  std::optional<io::SnapshotSeries> fields_;
};

}  // namespace

void initialise_mpi() { ensure_mpi(); }

run::RunResult run_alone(const cases::Scene& scene, const run::RunOptions& opt) {
  ensure_mpi();
  IbMethod method(scene, MPI_COMM_SELF);
  return run::drive(method, scene, opt);
}

run::RunResult run(const cases::Scene& scene, const run::RunOptions& opt) {
  ensure_mpi();
  if (!is_root()) cases::Phase::set_reporting(false);
  IbMethod method(scene, MPI_COMM_WORLD);
  return run::drive(method, scene, opt);
}

}  // namespace rbc::ib
