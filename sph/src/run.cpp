// The SPH method as the run driver sees it (rbc/run/method.hpp): the
// simulation advances; the driver schedules and writes.

#include <rbc/cases/periodic.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/io/record.hpp>
#include <rbc/run/contract.hpp>
#include <rbc/run/driver.hpp>
#include <rbc/sph/run.hpp>
#include <rbc/sph/simulation.hpp>

#include <chrono>
#include <cstdio>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rbc::sph {

namespace {

using Clock = std::chrono::steady_clock;

// Writes the particle fields of the current state as one snapshot. Walls
// carry their prescribed velocity in `velocity` and, apart, the mirrored
// no-slip velocity the fluid sees in `ghost_velocity` (zero for moving
// particles); `kind` (0 plasma, 1 cytoplasm, 2 membrane, 3 wall) and `id` are
// integers. The membrane also as a closed polyline (with its nodes'
// velocity), drawn inside the periodic channel as the IB reference draws it.
template <class Write>
void write_particles(const Simulation& sim, const std::string& case_text, Write&& write) {
  const ParticleArrays& p = sim.particles();
  const int n = p.size(), n_moving = sim.moving_count();
  Eigen::Matrix2Xd pos(2, n), vel(2, n), ghost = Eigen::Matrix2Xd::Zero(2, n);
  Eigen::VectorXd pressure(n), density(n);
  Eigen::VectorXi kind(n), id(n);
  for (int i = 0; i < n; ++i) {
    pos(0, i) = p.x[i];
    pos(1, i) = p.y[i];
    if (i < n_moving) {
      vel(0, i) = p.vx[i];
      vel(1, i) = p.vy[i];
    } else {
      vel(0, i) = sim.wall_velocity_x()[static_cast<std::size_t>(i - n_moving)];
      vel(1, i) = 0.0;
      ghost(0, i) = p.vx[i];
      ghost(1, i) = p.vy[i];
    }
    pressure(i) = p.p[i];
    density(i) = p.rho[i];
    kind(i) = static_cast<int>(p.kind[i]);
    id(i) = p.id[i];
  }
  io::ParticleSnapshot snap;
  snap.time = sim.time();
  snap.positions = &pos;
  snap.scalars = {{"pressure", &pressure}, {"density", &density}};
  snap.vectors = {{"velocity", &vel}, {"ghost_velocity", &ghost}};
  snap.integers = {{"kind", &kind}, {"id", &id}};
  snap.units = {{"pressure", "Pa"},        {"density", "kg/m^3"}, {"velocity", "m/s"},
                {"ghost_velocity", "m/s"}, {"kind", "1"},         {"id", "1"}};
  // Several cells: which cell each particle belongs to (membrane and cytoplasm; −1 plasma and walls).
  Eigen::VectorXi owner;
  if (sim.cells().size() > 1) {
    owner.resize(n);
    for (int i = 0; i < n; ++i) owner(i) = sim.owner_of_id(p.id[i]);
    snap.integers.emplace_back("cell", &owner);
    snap.units.emplace_back("cell", "1");
  }
  snap.attributes = {{"method", "sph"}, {"case", case_text}};
  membrane::Nodes outline, outline_velocity;
  if (const CellCoupling* cell = sim.cell()) {
    outline = cases::drawn_in_period(cell->positions(), sim.channel().length());
    outline_velocity.resize(2, outline.cols());
    for (Eigen::Index k = 0; k < outline.cols(); ++k) {
      const int i = cell->particle_index(static_cast<int>(k));
      outline_velocity(0, k) = p.vx[i];
      outline_velocity(1, k) = p.vy[i];
    }
    snap.outline = &outline;
    snap.outline_velocity = &outline_velocity;
  }
  std::vector<Eigen::Matrix2Xd> rings, ring_velocities;
  if (sim.cells().size() > 1) {
    for (const CellCoupling& c : sim.cells()) {
      rings.push_back(cases::drawn_in_period(c.positions(), sim.channel().length()));
      Eigen::Matrix2Xd v(2, c.node_count());
      for (int k = 0; k < c.node_count(); ++k) {
        v(0, k) = p.vx[c.particle_index(k)];
        v(1, k) = p.vy[c.particle_index(k)];
      }
      ring_velocities.push_back(std::move(v));
    }
    snap.rings = &rings;
    snap.ring_velocities = &ring_velocities;
  }
  write(snap);
}

class SphMethod final : public run::Method {
 public:
  explicit SphMethod(const cases::Scene& scene)
      : sim_(std::in_place, scene), setup_s_(seconds_since(t0_)), case_text_(cases::to_case_toml(scene)) {}

  std::string_view name() const override { return "sph"; }
  std::string_view checkpoint_format() const override { return "rbcflow-sph-checkpoint"; }
  double checkpoint_version() const override {
    return 1.2;
  }  // 1.1: implicit integration's history; 1.2: its displacement
  double setup_seconds() const override { return setup_s_; }
  const cases::ChannelGeometry& channel() const override { return sim_->channel(); }

  double time() const override { return sim_->time(); }
  long steps() const override { return sim_->steps(); }
  std::optional<cases::Failure> advance(double target) override {
    sim_->advance_to(target);
    return sim_->check();
  }
  void keep_last_good() override { good_.emplace(*sim_); }
  void revert_to_last_good() override {
    if (good_) sim_.emplace(*good_);
  }

  std::vector<std::string> extra_columns() const override { return {"density_error_max"}; }
  run::FlowSample sample() const override {
    const FlowDiagnostics d = sim_->diagnostics();
    return {sim_->last_step().dt, d.u_max, d.u_mean, d.kinetic_energy, {d.max_density_error}};
  }
  const membrane::Nodes* cell() const override { return sim_->cell() ? &sim_->cell()->positions() : nullptr; }
  double cell_velocity() const override { return sim_->cell()->mean_velocity_x(sim_->particles()); }
  std::vector<const membrane::Nodes*> cells() const override {
    std::vector<const membrane::Nodes*> out;
    for (const CellCoupling& c : sim_->cells()) out.push_back(&c.positions());
    return out;
  }
  std::vector<double> cell_velocities() const override {
    std::vector<double> out;
    for (const CellCoupling& c : sim_->cells()) out.push_back(c.mean_velocity_x(sim_->particles()));
    return out;
  }
  Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const override { return sim_->probe_velocity(q); }

  void open_fields(const std::filesystem::path& dir, const io::Record* resumed) override {
    fields_.emplace(dir, "fields", resumed != nullptr);
    if (resumed) fields_->resume(sim_->time() * (1 + 1e-12));
  }
  void write_fields() override {
    write_particles(*sim_, case_text_, [&](const io::ParticleSnapshot& s) { fields_->write(s); });
  }
  void write_fields_once(const std::filesystem::path& dir, const std::string& name) override {
    write_particles(*sim_, case_text_,
                    [&](const io::ParticleSnapshot& s) { io::ParticleFieldWriter::write_single(dir, name, s); });
  }

  void save(io::Record& r) const override { sim_->state().save(r); }
  void restore(const io::Record& r) override {
    sim_->restore(SimulationState::load(r));
    steps_at_start_ = sim_->steps();
  }

  double resolution() const override { return sim_->numbers().spacing; }
  std::string resolution_key() const override { return "sph.spacing"; }
  double film_span() const override { return 2.0; }
  long long unknowns() const override { return sim_->moving_count(); }
  double unknown_steps() const override {
    return sim_->moving_count() * static_cast<double>(sim_->steps() - steps_at_start_);
  }
  std::string progress_detail(double loop_s, long steps_done) const override {
    char buf[160];
    const double rate = loop_s > 0 ? static_cast<double>(steps_done) / loop_s : 0.0;  // steps per second
    std::snprintf(buf, sizeof buf, "step %ld  dt %.3g s (%s)  %.2f M particle-steps/s", sim_->steps(),
                  sim_->last_step().dt, std::string(to_string(sim_->last_step().limit)).c_str(),
                  sim_->moving_count() * rate * 1e-6);
    return buf;
  }
  void summarise(nlohmann::json& j, const run::FlowSample& last, const run::LoopStats& loop) const override {
    namespace key = run::contract::key;
    const SphNumbers& num = sim_->numbers();
    int threads = 1;
#ifdef _OPENMP
    threads = omp_get_max_threads();
#endif
    j[key::particles] = sim_->moving_count();
    j["wall_particles"] = sim_->wall_count();
    j[key::particle_steps_per_s] = loop.unknown_steps_per_s;
    j["max_density_error"] = last.extra.at(0);
    j["threads"] = threads;
    j["neighbour_rebuilds"] = sim_->neighbour_rebuilds();
    j["numerics"] = {{"spacing_m", num.spacing},
                     {"smoothing_length_m", num.h},
                     {"sound_speed_mps", num.c0},
                     {"particle_mass_kg_per_m", num.mass},
                     {"dt_viscous_s", num.dt_viscous},
                     {"dt_acoustic_s", sim_->last_step().acoustic},
                     {"dt_force_s", sim_->last_step().force},
                     {"dt_limit", to_string(sim_->last_step().limit)},
                     {"dt_membrane_s", sim_->last_step().membrane},
                     {"membrane_substeps", sim_->last_step().substeps},
                     {"time_integration", sim_->implicit() ? "implicit" : "explicit"},
                     {"membrane_coupling", sim_->immersed() ? "immersed" : "particles"}};
    if (sim_->implicit()) {
      const ImplicitStats& st = sim_->implicit_stats();
      const double per = st.steps > 0 ? 1.0 / static_cast<double>(st.steps) : 0.0;
      j["numerics"]["implicit"] = {{"steps", st.steps},
                                   {"dt_advective_s", sim_->last_step().advective},
                                   {"velocity_iterations_mean", static_cast<double>(st.velocity_iterations) * per},
                                   {"velocity_iterations_max", st.velocity_max_iterations},
                                   {"pressure_iterations_mean", static_cast<double>(st.pressure_iterations) * per},
                                   {"pressure_iterations_max", st.pressure_max_iterations},
                                   {"assemble_s", st.assemble_s},
                                   {"velocity_solve_s", st.velocity_s},
                                   {"pressure_solve_s", st.pressure_s},
                                   {"step_s", st.total_s}};
    }
  }

 private:
  static double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

  Clock::time_point t0_ = Clock::now();  // before the simulation is set up
  std::optional<Simulation> sim_;        // optional: a simulation is copied, not assigned (its parameters are const)
  double setup_s_;
  long steps_at_start_ = 0;
  std::optional<Simulation> good_;  // the state at the last sample that passed every check
  std::optional<io::ParticleFieldWriter> fields_;
  std::string case_text_;  // the parameters used, as case.used.toml has them: a root attribute of every field file
};

}  // namespace

run::RunResult run(const cases::Scene& scene, const run::RunOptions& opt) {
  SphMethod method(scene);
  return run::drive(method, scene, opt);
}

}  // namespace rbc::sph
