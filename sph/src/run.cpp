#include <rbc/cases/analytic.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/io/atomic_file.hpp>
#include <rbc/io/checkpoint.hpp>
#include <rbc/io/contract.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/io/record.hpp>
#include <rbc/io/run_support.hpp>
#include <rbc/sph/run.hpp>
#include <rbc/sph/simulation.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <limits>
#include <cmath>
#include <cstdio>
#include <unistd.h>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rbc::sph {

namespace {

namespace c = io::contract;
using Clock = std::chrono::steady_clock;

std::string path_of(std::string_view name) { return std::string(name); }

// Writes the particle fields of the current state as one snapshot.
void write_fields(io::ParticleFieldWriter& writer, const ParticleArrays& p, double t) {
  const int n = p.size();
  Eigen::Matrix2Xd pos(2, n), vel(2, n);
  Eigen::VectorXd pressure(n), density(n), kind(n), id(n);
  for (int i = 0; i < n; ++i) {
    pos(0, i) = p.x[i];
    pos(1, i) = p.y[i];
    vel(0, i) = p.vx[i];
    vel(1, i) = p.vy[i];
    pressure(i) = p.p[i];
    density(i) = p.rho[i];
    kind(i) = static_cast<double>(p.kind[i]);
    id(i) = p.id[i];
  }
  writer.write({t, &pos, {{"pressure", &pressure}, {"density", &density}, {"kind", &kind}, {"id", &id}},
                {{"velocity", &vel}}});
}

void write_sph_profile(const Simulation& sim, const cases::Scene& scene, const std::filesystem::path& file) {
  std::optional<double> cx;
  if (const auto c = sim.cell_diagnostics()) cx = c->centroid.x();
  io::write_profile(file, scene, sim.channel(), cx, sim.time(),
                    [&](const Eigen::Vector2d& q) { return sim.probe_velocity(q); });
}

}  // namespace

namespace {

// ---- checkpoints ---------------------------------------------------------------

constexpr const char* kCheckpointFormat = "rbcflow-sph-checkpoint";
constexpr double kCheckpointVersion = 1.0;

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_stop_signal(int sig) { g_signal = sig; }

using DriverState = io::OutputCursor;

template <class T>
std::vector<long long> to_ll(const std::vector<T>& v) {
  return {v.begin(), v.end()};
}

io::Record to_record(const SimulationState& st, const DriverState& ds, const std::string& case_text) {
  io::Record r;
  io::stamp(r, kCheckpointFormat, kCheckpointVersion, case_text);
  io::put(r, ds);
  r.scalars["time"] = st.time;
  r.scalars["steps"] = static_cast<double>(st.steps);
  r.scalars["rebuilds"] = st.rebuilds;
  r.scalars["displacement_bound"] = st.displacement_bound;
  r.scalars["v2max"] = st.v2max;
  r.scalars["a2max"] = st.a2max;
  r.scalars["shift_max"] = st.shift_max;
  r.scalars["dt"] = st.dt.dt;
  r.scalars["dt_limit"] = static_cast<double>(st.dt.limit);
  r.scalars["dt_acoustic"] = st.dt.acoustic;
  r.scalars["dt_viscous"] = st.dt.viscous;
  r.scalars["dt_force"] = st.dt.force;
  r.scalars["dt_membrane"] = st.dt.membrane;
  r.scalars["substeps"] = st.dt.substeps;
  const ParticleArrays& p = st.particles;
  for (const auto& [name, v] : {std::pair{"x", &p.x}, {"y", &p.y}, {"vx", &p.vx}, {"vy", &p.vy}, {"ax", &p.ax},
                                {"ay", &p.ay}, {"rho", &p.rho}, {"p", &p.p}, {"drho", &p.drho}, {"sx", &p.sx},
                                {"sy", &p.sy}}) {
    r.reals[name] = *v;
  }
  std::vector<long long>& kinds = r.integers["kind"];
  for (const Kind k : p.kind) kinds.push_back(static_cast<long long>(k));
  r.integers["id"] = to_ll(p.id);
  r.integers["start"] = to_ll(st.start);
  r.integers["index"] = to_ll(st.index);
  r.integers["wall_start"] = to_ll(st.wall_start);
  r.integers["wall_index"] = to_ll(st.wall_index);
  r.reals["membrane"] = io::flatten(st.membrane);
  return r;
}

// Reads a checkpoint back, refusing one of another format, version or case.
std::pair<SimulationState, DriverState> from_record(const io::Record& r, const std::string& case_text,
                                                    const std::filesystem::path& file) {
  auto refuse = [&](const std::string& why) { return std::runtime_error(file.string() + ": " + why); };
  io::check_stamp(r, kCheckpointFormat, kCheckpointVersion, case_text, file);
  SimulationState st;
  const DriverState ds = io::get_cursor(r);
  st.time = r.scalar("time");
  st.steps = static_cast<long>(r.scalar("steps"));
  st.rebuilds = static_cast<int>(r.scalar("rebuilds"));
  st.displacement_bound = r.scalar("displacement_bound");
  st.v2max = r.scalar("v2max");
  st.a2max = r.scalar("a2max");
  st.shift_max = r.scalar("shift_max");
  st.dt.dt = r.scalar("dt");
  st.dt.limit = static_cast<StepLimit>(static_cast<int>(r.scalar("dt_limit")));
  st.dt.acoustic = r.scalar("dt_acoustic");
  st.dt.viscous = r.scalar("dt_viscous");
  st.dt.force = r.scalar("dt_force");
  st.dt.membrane = r.scalar("dt_membrane");
  st.dt.substeps = static_cast<int>(r.scalar("substeps"));
  ParticleArrays& p = st.particles;
  const std::size_t n = r.real("x").size();
  for (const auto& [name, v] : {std::pair{"x", &p.x}, {"y", &p.y}, {"vx", &p.vx}, {"vy", &p.vy}, {"ax", &p.ax},
                                {"ay", &p.ay}, {"rho", &p.rho}, {"p", &p.p}, {"drho", &p.drho}, {"sx", &p.sx},
                                {"sy", &p.sy}}) {
    *v = r.real(name);
    if (v->size() != n) throw refuse(std::string("array ") + name + " has the wrong length (corrupt?)");
  }
  for (const long long k : r.integer("kind")) p.kind.push_back(static_cast<Kind>(k));
  p.id.assign(r.integer("id").begin(), r.integer("id").end());
  if (p.kind.size() != n || p.id.size() != n) throw refuse("particle kinds or ids have the wrong length (corrupt?)");
  st.start.assign(r.integer("start").begin(), r.integer("start").end());
  st.index.assign(r.integer("index").begin(), r.integer("index").end());
  st.wall_start.assign(r.integer("wall_start").begin(), r.integer("wall_start").end());
  st.wall_index.assign(r.integer("wall_index").begin(), r.integer("wall_index").end());
  st.membrane = io::unflatten(r.real("membrane"));
  return {st, ds};
}

}  // namespace

RunResult run(const cases::Scene& scene, const RunOptions& opt) {
  std::filesystem::create_directories(opt.out);
  const std::string case_text = cases::to_case_toml(scene);
  const auto checkpoint_file = opt.out / "checkpoint.h5";

  const auto t_start = Clock::now();
  Simulation sim(scene);
  DriverState ds{scene.time.sample_interval, scene.time.field_interval, 0, false,
                 sim.cell() == nullptr || !sim.channel().is_stenosed()};
  if (opt.resume) {
    auto [st, dst] = from_record(io::read_record(checkpoint_file), case_text, checkpoint_file);
    sim.restore(st);
    ds = dst;
  } else {
    io::write_text_atomic(opt.out / c::case_used, case_text);
  }
  const double setup_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  const double t_end = scene.time.end;
  const int n_moving = sim.moving_count();
  const long steps_at_start = sim.steps();

  std::vector<std::string> cols{path_of(c::col::t), path_of(c::col::dt), path_of(c::col::u_max),
                                path_of(c::col::u_mean), path_of(c::col::kinetic_energy), "density_error_max"};
  const bool has_cell = sim.cell() != nullptr;
  if (has_cell) {
    for (auto& k : io::cell_columns()) cols.push_back(k);
  }
  // A resumed run drops what was written after its checkpoint, then appends.
  if (opt.resume) {
    io::truncate_csv_after(opt.out / c::timeseries, sim.time() * (1 + 1e-12));
    if (has_cell) io::truncate_csv_after(opt.out / c::shapes, sim.time() * (1 + 1e-12));
  }
  io::CsvWriter ts(opt.out / c::timeseries, cols, opt.resume);
  std::optional<io::ParticleFieldWriter> fields;
  if (scene.output.fields) {
    fields.emplace(opt.out, "fields", opt.resume);
    if (opt.resume) fields->resume(sim.time() * (1 + 1e-12));
  }

  auto sample = [&] {
    const FlowDiagnostics d = sim.diagnostics();
    std::vector<double> row{sim.time(), sim.last_step().dt, d.u_max, d.u_mean, d.kinetic_energy, d.max_density_error};
    if (const auto cd = sim.cell_diagnostics()) {
      const auto r = cd->row();
      row.insert(row.end(), r.begin(), r.end());
    }
    ts.row(row);
  };
  // Cell outlines at the requested times, and the channel outline to draw them in.
  std::optional<io::CellOutputs> cell_out;
  if (has_cell) {
    cell_out.emplace(opt.out, sim.channel().upper_outline(901), opt.resume);
    cell_out->throat_done = ds.throat_done;
  }
  // The outline as the centroid first passes the middle of the throat (study B's "shape in the throat").
  const double x_throat = 0.5 * (sim.channel().throat_start() + sim.channel().throat_end());
  auto keep_throat_shape = [&] {
    if (!cell_out) return;
    cell_out->keep_throat_shape(sim.time(), sim.cell()->positions(), sim.cell_diagnostics()->centroid.x(), x_throat,
                                sim.channel().length());
    ds.throat_done = cell_out->throat_done;
  };
  auto keep_shape = [&] { cell_out->keep_shape(sim.time(), sim.cell()->positions()); };
  auto checkpoint = [&](const Simulation& s, const std::filesystem::path& file) {
    io::write_record_atomic(file, to_record(s.state(), ds, case_text));
  };

  RunResult res;
  res.status = "completed";
  std::optional<Simulation> last_good;  // the state at the last sample that passed every check
  const std::vector<double>& shape_times = scene.output.shape_times;
  if (!opt.resume) {
    sample();
    if (fields) write_fields(*fields, sim.particles(), 0.0);
    while (has_cell && ds.next_shape < shape_times.size() && shape_times[ds.next_shape] <= 0.0) {
      keep_shape();
      ++ds.next_shape;
    }
  }
  const double checkpoint_interval = scene.output.checkpoint_interval;
  double next_checkpoint = checkpoint_interval > 0 ? (std::floor(sim.time() / checkpoint_interval) + 1) * checkpoint_interval
                                                   : std::numeric_limits<double>::infinity();
  g_signal = 0;
  auto old_int = std::signal(SIGINT, on_stop_signal);
  auto old_term = std::signal(SIGTERM, on_stop_signal);
  const bool tty = isatty(fileno(stderr)) != 0;
  auto last_print = Clock::now();
  int last_decile = static_cast<int>(sim.time() / t_end * 10);
  const auto t_loop = Clock::now();

  while (sim.time() < t_end * (1 - 1e-12)) {
    const double next_shape_t = has_cell && ds.next_shape < shape_times.size() ? shape_times[ds.next_shape] : t_end;
    const double target = std::min(
        {ds.next_sample, ds.next_field, t_end, next_shape_t, ds.profile_done ? t_end : scene.output.profile_time});
    sim.advance_to(target);
    const double t = sim.time();
    if (const auto bad = sim.check()) {
      res.status = "unstable";
      res.message = bad->message();
      // The last good state, as fields to look at and as a checkpoint.
      const Simulation& good = last_good ? *last_good : sim;
      io::ParticleFieldWriter lg(opt.out, "last_good");
      write_fields(lg, good.particles(), good.time());
      checkpoint(good, opt.out / "last_good_checkpoint.h5");
      break;
    }
    if (t >= ds.next_sample * (1 - 1e-9)) {
      sample();
      keep_throat_shape();
      last_good = sim;
      ds.next_sample += scene.time.sample_interval;
    }
    if (t >= ds.next_field * (1 - 1e-9)) {
      if (fields) write_fields(*fields, sim.particles(), t);
      ds.next_field += scene.time.field_interval;
    }
    while (has_cell && ds.next_shape < shape_times.size() && t >= shape_times[ds.next_shape] * (1 - 1e-9)) {
      keep_shape();
      ++ds.next_shape;
    }
    if (!ds.profile_done && t >= scene.output.profile_time * (1 - 1e-9)) {
      write_sph_profile(sim, scene, opt.out / c::profile);
      ds.profile_done = true;
    }
    if (t >= next_checkpoint * (1 - 1e-9)) {
      checkpoint(sim, checkpoint_file);
      next_checkpoint += checkpoint_interval;
    }
    if (g_signal != 0) {
      checkpoint(sim, checkpoint_file);
      res.status = "interrupted";
      res.message = std::string(g_signal == SIGINT ? "SIGINT" : "SIGTERM") + " at t = " + std::to_string(t * 1e3) +
                    " ms; resume with: rbcflow run --resume " + opt.out.string();
      res.signal = g_signal;
      break;
    }
    if (opt.progress) {
      const auto now = Clock::now();
      const double elapsed = std::chrono::duration<double>(now - t_loop).count();
      const double frac = t / t_end;
      const int decile = static_cast<int>(frac * 10);
      if ((tty && now - last_print > std::chrono::milliseconds(500)) || (!tty && decile > last_decile)) {
        const double done = static_cast<double>(sim.steps() - steps_at_start);
        const double rate = elapsed > 0 ? done / elapsed : 0.0;  // steps per second
        const double eta = rate > 0 ? (t_end - t) / sim.last_step().dt / rate : 0.0;
        std::fprintf(stderr, "%s[sph] t = %.4f / %.4f ms (%5.1f %%)  step %ld  dt %.3g s (%s)  %.2f M particle-steps/s  ETA %s%s",
                     tty ? "\r" : "", t * 1e3, t_end * 1e3, 100 * frac, sim.steps(), sim.last_step().dt,
                     std::string(to_string(sim.last_step().limit)).c_str(), n_moving * rate * 1e-6,
                     io::format_duration(eta).c_str(), tty ? "   " : "\n");
        last_print = now;
        last_decile = decile;
      }
    }
  }
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  if (opt.progress && tty) std::fputc('\n', stderr);
  if (res.status == "completed" && !ds.profile_done) write_sph_profile(sim, scene, opt.out / c::profile);
  if (res.status == "completed") checkpoint(sim, checkpoint_file);

  const double loop_s = std::chrono::duration<double>(Clock::now() - t_loop).count();
  res.wall_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  res.steps = sim.steps();
  res.unknowns = n_moving;
  res.unknown_steps_per_s = loop_s > 0 ? n_moving * static_cast<double>(sim.steps() - steps_at_start) / loop_s : 0.0;

  const FlowDiagnostics d = sim.diagnostics();
  const SphNumbers& num = sim.numbers();
  int threads = 1;
#ifdef _OPENMP
  threads = omp_get_max_threads();
#endif
  nlohmann::json j{{c::key::status, res.status},
                   {c::key::method, "sph"},
                   {"case", scene.name},
                   {c::key::wall_time, res.wall_time_s},
                   {"setup_time_s", setup_s},
                   {c::key::steps, res.steps},
                   {c::key::particles, n_moving},
                   {"wall_particles", sim.wall_count()},
                   {c::key::particle_steps_per_s, res.unknown_steps_per_s},
                   {c::key::u_max, d.u_max},
                   {"u_mean_mps", d.u_mean},
                   {"max_density_error", d.max_density_error},
                   {c::key::t_end, sim.time()},
                   {"threads", threads},
                   {"neighbour_rebuilds", sim.neighbour_rebuilds()},
                   {"resumed", opt.resume},
                   {"profile_time_s", scene.output.profile_time},
                   {"numerics",
                    {{"spacing_m", num.spacing},
                     {"smoothing_length_m", num.h},
                     {"sound_speed_mps", num.c0},
                     {"particle_mass_kg_per_m", num.mass},
                     {"dt_viscous_s", num.dt_viscous},
                     {"dt_acoustic_s", sim.last_step().acoustic},
                     {"dt_force_s", sim.last_step().force},
                     {"dt_limit", to_string(sim.last_step().limit)},
                     {"dt_membrane_s", sim.last_step().membrane},
                     {"membrane_substeps", sim.last_step().substeps}}}};
  if (const auto cd = sim.cell_diagnostics()) {
    j["cell"] = io::cell_json(*cd, scene.membrane->area_target(), scene.membrane->nodes * scene.membrane->l0);
  }
  if (!sim.channel().is_stenosed() && scene.driving.top_wall_velocity == 0.0) {
    j["u_max_poiseuille_mps"] = cases::poiseuille_u_max(scene.driving.pressure_gradient, sim.channel().inlet_height(),
                                                        scene.fluid.viscosity);
  }
  if (!res.message.empty()) j["message"] = res.message;
  io::write_json_atomic(opt.out / c::summary, j);
  if (res.status == "completed" && scene.output.plots && opt.plot) opt.plot(opt.out);
  return res;
}

}  // namespace rbc::sph
