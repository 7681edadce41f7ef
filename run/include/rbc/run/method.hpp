#pragma once
/// \file
/// \brief What a numerical method supplies to the run driver (driver.hpp):
/// advance in time and say when it failed, measure itself, write its fields,
/// save and restore its state, and name its own summary entries. The driver
/// owns everything else: the output schedule, checkpoints, signals, the last
/// good state, progress and the common summary keys (as Mirheo's plugins and
/// SPHinXsys's owned loop: the method advances, the driver schedules and writes).
///
/// Distributed methods (the IB reference on MPI) call the members marked
/// collective on every rank, in the same order; `writes()` is true on the one
/// rank that writes files.

#include <rbc/cases/channel.hpp>
#include <rbc/cases/failure.hpp>
#include <rbc/io/record.hpp>
#include <rbc/membrane/terms.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rbc::run {

/// \brief How a run ended.
enum class Status { completed, unstable, interrupted };
/// \brief "completed", "unstable", "interrupted" (summary.json's `status`).
[[nodiscard]] std::string_view to_string(Status s);

/// \brief The bulk flow numbers of one sample (the timeseries.csv columns
/// after t_s), and the method's own extra columns.
struct FlowSample {
  double dt = 0.0, u_max = 0.0, u_mean = 0.0, kinetic_energy = 0.0;
  std::vector<double> extra;  ///< in Method::extra_columns() order
};

/// \brief What the driver measured of the time loop, for the method's summary entries.
struct LoopStats {
  double loop_seconds = 0.0;
  long steps_at_start = 0;
  double unknown_steps_per_s = 0.0;
};

class Method {
 public:
  virtual ~Method() = default;

  // ---- identity, ranks
  [[nodiscard]] virtual std::string_view name() const = 0;               ///< "sph", "ib"
  [[nodiscard]] virtual std::string_view checkpoint_format() const = 0;  ///< e.g. "rbcflow-sph-checkpoint"
  [[nodiscard]] virtual double checkpoint_version() const = 0;
  [[nodiscard]] virtual bool writes() const { return true; }  ///< this rank writes the files
  virtual void synchronise() const {}                         ///< collective barrier
  /// \brief The stop signal any rank received (0: none). Collective.
  [[nodiscard]] virtual int agree_on_signal(int signal) const { return signal; }
  /// \brief Wall time the method took to set itself up (s).
  [[nodiscard]] virtual double setup_seconds() const = 0;
  [[nodiscard]] virtual const cases::ChannelGeometry& channel() const = 0;

  // ---- time
  [[nodiscard]] virtual double time() const = 0;
  [[nodiscard]] virtual long steps() const = 0;
  /// \brief Advances towards `target`: at least one step, never past it by
  /// more than the method's own step. Returns the failure, if the new state
  /// fails the method's checks. Collective.
  [[nodiscard]] virtual std::optional<cases::Failure> advance(double target) = 0;
  /// \brief The current state passed every check: remember it (a method
  /// whose failed step leaves the state before it needs nothing here).
  virtual void keep_last_good() {}
  /// \brief After a failure: go back to the remembered state.
  virtual void revert_to_last_good() {}

  // ---- what is measured
  [[nodiscard]] virtual std::vector<std::string> extra_columns() const = 0;
  [[nodiscard]] virtual FlowSample sample() const = 0;  ///< collective
  /// \brief The membrane nodes (x unwrapped), or nullptr without a cell.
  [[nodiscard]] virtual const membrane::Nodes* cell() const = 0;
  [[nodiscard]] virtual double cell_velocity() const = 0;  ///< mean x-velocity of the nodes
  /// \brief Every cell's nodes (x unwrapped), in the scene's order; cell() is the first.
  [[nodiscard]] virtual std::vector<const membrane::Nodes*> cells() const {
    if (const membrane::Nodes* c = cell()) return {c};
    return {};
  }
  /// \brief Every cell's mean node x-velocity, in cells() order.
  [[nodiscard]] virtual std::vector<double> cell_velocities() const {
    if (cell() != nullptr) return {cell_velocity()};
    return {};
  }
  [[nodiscard]] virtual Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const = 0;  ///< collective

  // ---- fields
  /// \brief Opens the series of field snapshots "fields" in `dir`; a resumed
  /// run passes its checkpoint and continues the series. Collective.
  virtual void open_fields(const std::filesystem::path& dir, const io::Record* resumed) = 0;
  /// \brief One snapshot of the current state in the open series. Collective.
  virtual void write_fields() = 0;
  /// \brief The current state as a series `name` of its own (the last good state). Collective.
  virtual void write_fields_once(const std::filesystem::path& dir, const std::string& name) = 0;

  // ---- state
  /// \brief Adds the state to a checkpoint record (complete on the writing rank). Collective.
  virtual void save(io::Record& r) const = 0;
  /// \brief Continues from a record this method saved for the same scene;
  /// throws std::runtime_error saying why it does not fit. Collective.
  virtual void restore(const io::Record& r) = 0;
  /// \brief Said after "resume with: rbcflow run --resume DIR" (e.g. the rank count).
  [[nodiscard]] virtual std::string resume_note() const { return {}; }
  /// The smallest length the method resolves in the fluid (SPH: the particle
  /// spacing; IB: the smallest cell), for the driver's film warning; 0: none.
  [[nodiscard]] virtual double resolution() const { return 0.0; }
  /// The case key that sets resolution(), for the same warning.
  [[nodiscard]] virtual std::string resolution_key() const { return {}; }
  /// How many resolution() lengths a film must span to hold two of the
  /// method's points across it: the film warning's threshold (SPH: 2, fluid
  /// particles at dx/2, 3dx/2 from the membrane; IB: 1, the Q2 nodes h/2 apart).
  [[nodiscard]] virtual double film_span() const { return 1.0; }

  // ---- cost and summary
  [[nodiscard]] virtual long long unknowns() const = 0;  ///< SPH: moving particles; IB: unknowns
  /// \brief Unknowns × steps taken since the method was set up or restored.
  [[nodiscard]] virtual double unknown_steps() const = 0;
  /// \brief The progress line's detail (after the time and percentage).
  [[nodiscard]] virtual std::string progress_detail(double loop_seconds, long steps_done) const = 0;
  /// \brief The method's own summary.json entries. Collective.
  virtual void summarise(nlohmann::json& j, const FlowSample& last, const LoopStats& loop) const = 0;
};

}  // namespace rbc::run
