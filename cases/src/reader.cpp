#include <rbc/cases/channel.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/cases/units.hpp>

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <variant>

namespace rbc::cases {

CaseError::CaseError(std::string file, int line, std::string key, const std::string& message)
    : std::runtime_error([&] {
        std::string where = file;
        if (line > 0) where += ":" + std::to_string(line);
        return where + ": " + (key.empty() ? std::string() : "key '" + key + "': ") + message;
      }()),
      file_(std::move(file)),
      line_(line),
      key_(std::move(key)) {}

double MembraneSpec::area_target() const { return area_ratio * std::numbers::pi * radius * radius; }

namespace {

// The [cell_layout] keys that have no meaning for an arrangement: the reader
// refuses them when given, and case.used.toml leaves them out.
const std::vector<std::string>& layout_keys_without_meaning(CellArrangement a) {
  static const std::vector<std::string> train{"cell_layout.seed", "cell_layout.wall_clearance"};
  static const std::vector<std::string> random{"cell_layout.spacing", "cell_layout.x0", "cell_layout.y0"};
  return a == CellArrangement::random ? random : train;
}

// ============================================================================
// The key table: one row per case-file key. The reader checks against it, the
// writer of case.used.toml and the docs generator iterate it; nothing else
// knows the key names.
// ============================================================================

enum class ValueType { quantity, number, integer, boolean, text, choice, quantity_list, value_list };

using Value = std::variant<double, long long, bool, std::string, std::vector<double>, std::vector<std::string>>;

struct KeySpec {
  std::string key;
  ValueType type;
  Dimension dim{};
  std::string unit;  // display unit for docs and case.used.toml (quantities)
  bool required = false;
  std::string meaning;
  std::vector<std::string> choices{};
  std::optional<double> min{};
  bool min_exclusive = false;
  std::optional<double> max{};
  std::function<void(Scene&, const Value&)> set{};
  std::function<std::optional<Value>(const Scene&)> get{};
};

// Helpers to write rows compactly: a member reached through a section accessor.
template <class Section>
using SectionOf = std::function<Section&(Scene&)>;

MembraneSpec& mem(Scene& s) {
  if (!s.membrane) s.membrane.emplace();
  return *s.membrane;
}
CellLayout& layout(Scene& s) {
  if (!s.cell_layout) s.cell_layout.emplace();
  return *s.cell_layout;
}
StudyParams& study(Scene& s) {
  if (!s.study) s.study.emplace();
  return *s.study;
}

template <class T>
std::optional<Value> some(const T& v) {
  return Value(v);
}

std::string channel_shape_name(ChannelShape s) { return s == ChannelShape::straight ? "straight" : "stenosis"; }
std::string integration_name(SphIntegration i) { return i == SphIntegration::implicit ? "implicit" : "explicit"; }
std::string sph_driving_name(SphDriving d) {
  switch (d) {
    case SphDriving::particle_pressure:
      return "particle_pressure";
    case SphDriving::particle_pressure_fluid:
      return "particle_pressure_fluid";
    case SphDriving::body_force:
      break;
  }
  return "body_force";
}
std::string arrangement_name(CellArrangement a) { return a == CellArrangement::random ? "random" : "train"; }
std::string coupling_name(IbCoupling c) { return c == IbCoupling::explicit_ ? "explicit" : "semi-implicit"; }
std::string driving_name(IbDriving d) { return d == IbDriving::periodic_body_force ? "periodic" : "pressure"; }

// Shorthands for the common row kinds.
KeySpec quantity(std::string key, Dimension d, std::string unit, std::string meaning,
                 std::function<double&(Scene&)> ref, std::function<double(const Scene&)> cref,
                 std::optional<double> min = 0.0, bool min_exclusive = true) {
  KeySpec k{std::move(key), ValueType::quantity, d, std::move(unit), false, std::move(meaning)};
  k.min = min;
  k.min_exclusive = min_exclusive;
  k.set = [ref](Scene& s, const Value& v) { ref(s) = std::get<double>(v); };
  k.get = [cref](const Scene& s) { return some(cref(s)); };
  return k;
}

// A positive quantity a case may leave out (unset: derived, or another key's
// value), written back only when given.
KeySpec optional_quantity(std::string key, Dimension d, std::string unit, std::string meaning,
                          std::function<std::optional<double>&(Scene&)> ref,
                          std::function<const std::optional<double>&(const Scene&)> cref) {
  KeySpec k{std::move(key), ValueType::quantity, d, std::move(unit), false, std::move(meaning)};
  k.min = 0.0;
  k.min_exclusive = true;
  k.set = [ref](Scene& s, const Value& v) { ref(s) = std::get<double>(v); };
  k.get = [cref](const Scene& s) -> std::optional<Value> {
    if (const std::optional<double>& x = cref(s)) return Value(*x);
    return std::nullopt;
  };
  return k;
}

// A choice on a member of SphParams: the i-th name sets the i-th value (the
// reader has checked the name against the list before set is called).
template <class E>
KeySpec sph_choice(std::string key, std::string meaning, std::vector<std::string> names, std::vector<E> values,
                   E SphParams::*field) {
  KeySpec k{std::move(key), ValueType::choice, {}, "", false, std::move(meaning), names};
  k.set = [names, values, field](Scene& s, const Value& v) {
    const auto at = std::find(names.begin(), names.end(), std::get<std::string>(v));
    s.sph.*field = values[static_cast<std::size_t>(at - names.begin())];
  };
  k.get = [names, values, field](const Scene& s) {
    const auto at = std::find(values.begin(), values.end(), s.sph.*field);
    return some(names[static_cast<std::size_t>(at - values.begin())]);
  };
  return k;
}

#define RBC_OQ(KEY, DIM, UNIT, MEANING, EXPR)                                             \
  optional_quantity(                                                                      \
      KEY, DIM, UNIT, MEANING, [](Scene& s) -> std::optional<double>& { return s.EXPR; }, \
      [](const Scene& s) -> const std::optional<double>& { return s.EXPR; })
#define RBC_Q(KEY, DIM, UNIT, MEANING, EXPR, ...)                          \
  quantity(                                                                \
      KEY, DIM, UNIT, MEANING, [](Scene& s) -> double& { return s.EXPR; }, \
      [](const Scene& s) { return s.EXPR; } __VA_OPT__(, ) __VA_ARGS__)
#define RBC_LQ(KEY, DIM, UNIT, MEANING, FIELD, ...)                                                           \
  quantity(                                                                                                   \
      KEY, DIM, UNIT, MEANING, [](Scene& s) -> double& { return layout(s).FIELD; },                           \
      [](const Scene& s) { return s.cell_layout ? s.cell_layout->FIELD : CellLayout{}.FIELD; } __VA_OPT__(, ) \
          __VA_ARGS__)
#define RBC_MQ(KEY, DIM, UNIT, MEANING, FIELD, ...)                              \
  quantity(                                                                      \
      KEY, DIM, UNIT, MEANING, [](Scene& s) -> double& { return mem(s).FIELD; }, \
      [](const Scene& s) { return s.membrane ? s.membrane->FIELD : MembraneSpec{}.FIELD; } __VA_OPT__(, ) __VA_ARGS__)

KeySpec flag(std::string key, std::string meaning, std::function<bool&(Scene&)> ref,
             std::function<bool(const Scene&)> cref) {
  KeySpec k{std::move(key), ValueType::boolean, {}, "", false, std::move(meaning)};
  k.set = [ref](Scene& s, const Value& v) { ref(s) = std::get<bool>(v); };
  k.get = [cref](const Scene& s) { return some(cref(s)); };
  return k;
}

KeySpec integer(std::string key, std::string meaning, std::function<int&(Scene&)> ref,
                std::function<int(const Scene&)> cref, double min, double max) {
  KeySpec k{std::move(key), ValueType::integer, {}, "", false, std::move(meaning)};
  k.min = min;
  k.max = max;
  k.set = [ref](Scene& s, const Value& v) { ref(s) = static_cast<int>(std::get<long long>(v)); };
  k.get = [cref](const Scene& s) { return some(static_cast<long long>(cref(s))); };
  return k;
}

const std::vector<KeySpec>& key_table() {
  using namespace dim;
  static const std::vector<KeySpec> table = [] {
    std::vector<KeySpec> t;
    // ---- [case]
    {
      KeySpec k{"case.name", ValueType::text, {}, "", false, "short name of the case, used in plots and summaries"};
      k.set = [](Scene& s, const Value& v) { s.name = std::get<std::string>(v); };
      k.get = [](const Scene& s) { return some(s.name); };
      t.push_back(k);
      KeySpec d{"case.description", ValueType::text, {}, "", false, "one line saying what the case is for"};
      d.set = [](Scene& s, const Value& v) { s.description = std::get<std::string>(v); };
      d.get = [](const Scene& s) { return some(s.description); };
      t.push_back(d);
    }
    // ---- [geometry]
    {
      KeySpec k{"geometry.shape",
                ValueType::choice,
                {},
                "",
                false,
                "\"stenosis\" (MODEL.md §4) or \"straight\" (a plain channel of height height_inlet)",
                {"stenosis", "straight"}};
      k.set = [](Scene& s, const Value& v) {
        s.channel.shape = std::get<std::string>(v) == "straight" ? ChannelShape::straight : ChannelShape::stenosis;
      };
      k.get = [](const Scene& s) { return some(channel_shape_name(s.channel.shape)); };
      t.push_back(k);
    }
    t.push_back(RBC_Q("geometry.length", length, "um", "total channel length L (periodic in x)", channel.length));
    t.push_back(RBC_Q("geometry.height_inlet", length, "um", "inlet height h1 (full height, wall to wall)",
                      channel.height_inlet));
    t.push_back(RBC_Q("geometry.height_outlet", length, "um", "outlet height h2; must equal h1 (periodic in x)",
                      channel.height_outlet));
    t.push_back(
        RBC_Q("geometry.l1", length, "um", "first straight inlet part; the cell starts at x0 = l1", channel.l1));
    t.push_back(
        RBC_Q("geometry.l2", length, "um", "second straight inlet part, up to the stenosis", channel.l2, 0.0, false));
    t.push_back(RBC_Q("geometry.l3", length, "um", "throat length", channel.l3, 0.0, false));
    t.push_back(RBC_Q("geometry.l4", length, "um", "straight outlet part", channel.l4, 0.0, false));
    t.push_back(RBC_Q("geometry.r1", length, "um", "entry arc 1 radius (centre on the fluid side)", channel.r1));
    t.push_back(RBC_Q("geometry.r2", length, "um", "entry arc 2 radius (centre outside the fluid)", channel.r2));
    t.push_back(RBC_Q("geometry.r3", length, "um", "exit arc 1 radius (centre outside the fluid)", channel.r3));
    t.push_back(RBC_Q("geometry.r4", length, "um", "exit arc 2 radius (centre on the fluid side)", channel.r4));
    t.push_back(RBC_OQ("geometry.throat_height", length, "um",
                       "throat height h3; when given, the arc radii are derived from it (then give no r1..r4). "
                       "Default: derived from the radii",
                       channel.throat_height));
    // ---- [fluid]
    t.push_back(RBC_Q("fluid.density", density, "kg/m^3", "density rho of plasma and cytoplasm", fluid.density));
    t.push_back(RBC_Q("fluid.viscosity", viscosity, "Pa s", "dynamic viscosity mu of the plasma", fluid.viscosity));
    t.push_back(RBC_Q("fluid.cytoplasm_viscosity", viscosity, "Pa s",
                      "dynamic viscosity of the cytoplasm; default: equal to fluid.viscosity",
                      fluid.cytoplasm_viscosity));
    // ---- [driving]
    t.push_back(RBC_Q("driving.pressure_gradient", pressure_gradient, "Pa/m",
                      "G, applied as the body force G/rho along +x", driving.pressure_gradient, std::nullopt));
    t.push_back(RBC_Q("driving.top_wall_velocity", velocity, "m/s",
                      "x-velocity of the upper wall (plane Couette); 0 for fixed walls", driving.top_wall_velocity,
                      std::nullopt));
    // ---- [membrane]
    t.push_back(integer(
        "membrane.nodes", "number of membrane nodes N", [](Scene& s) -> int& { return mem(s).nodes; },
        [](const Scene& s) { return s.membrane ? s.membrane->nodes : MembraneSpec{}.nodes; }, 8, 100000));
    t.push_back(RBC_MQ("membrane.radius", length, "um", "radius R0 of the initial circle", radius));
    t.push_back(RBC_MQ("membrane.kl", energy_per_depth, "J/m", "stretching stiffness K_l", kl));
    t.push_back(RBC_MQ("membrane.kb", energy_per_depth, "J/m", "bending stiffness K_b", kb, 0.0, false));
    t.push_back(RBC_MQ("membrane.ks", energy_per_depth, "J/m", "area stiffness K_s", ks, 0.0, false));
    t.push_back(RBC_MQ("membrane.l0", length, "um", "spring rest length l0", l0));
    {
      KeySpec k = RBC_MQ("membrane.area_ratio", none, "", "s_e / (pi R0^2), the target area ratio", area_ratio);
      k.type = ValueType::number;
      k.max = 1.0;
      t.push_back(k);
    }
    t.push_back(RBC_MQ("membrane.x0", length, "um", "x of the cell's centroid at t = 0; default: geometry.l1", x0,
                       std::nullopt));
    t.push_back(RBC_MQ("membrane.y0", length, "um", "y of the cell's centroid at t = 0", y0, std::nullopt));
    {
      KeySpec k = RBC_MQ("membrane.rest_force_tolerance", none, "",
                         "rest shape converged when max|F| < tolerance * K_l/l0", rest_force_tolerance);
      k.type = ValueType::number;
      k.max = 1e-2;
      t.push_back(k);
    }
    // ---- [cell_layout]
    {
      KeySpec k{"cell_layout.arrangement",
                ValueType::choice,
                {},
                "",
                false,
                "how the cells are placed: \"train\" (on a line along x, `spacing` apart) or \"random\" (anywhere "
                "they fit without touching, reproducible from `seed`)",
                {"train", "random"}};
      k.set = [](Scene& s, const Value& v) {
        layout(s).arrangement = std::get<std::string>(v) == "random" ? CellArrangement::random : CellArrangement::train;
      };
      k.get = [](const Scene& s) -> std::optional<Value> {
        return some(arrangement_name(s.cell_layout ? s.cell_layout->arrangement : CellArrangement::train));
      };
      t.push_back(k);
    }
    t.push_back(integer(
        "cell_layout.count", "number of cells (0: from area_fraction)",
        [](Scene& s) -> int& { return layout(s).count; },
        [](const Scene& s) { return s.cell_layout ? s.cell_layout->count : 0; }, 0, 1000));
    {
      KeySpec k = RBC_LQ("cell_layout.area_fraction", none, "",
                         "2D haematocrit: the cells' area (count x s_e) over the channel's area; gives the count "
                         "when count = 0",
                         area_fraction, 0.0, false);
      k.type = ValueType::number;
      k.max = 0.7;
      t.push_back(k);
    }
    t.push_back(RBC_LQ("cell_layout.spacing", length, "um",
                       "train: distance between neighbouring centroids along x; 0: the period L over the count",
                       spacing, 0.0, false));
    t.push_back(RBC_LQ("cell_layout.x0", length, "um", "train: centroid x of the first cell; default: geometry.l1", x0,
                       std::nullopt));
    t.push_back(RBC_LQ("cell_layout.y0", length, "um", "train: centroid y of every cell", y0, std::nullopt));
    {
      KeySpec k{"cell_layout.seed",
                ValueType::integer,
                {},
                "",
                false,
                "random: seed of the placement (the same seed places the same cells on every machine)"};
      k.min = 0.0;
      k.max = 9.0e15;
      k.set = [](Scene& s, const Value& v) { layout(s).seed = std::get<long long>(v); };
      k.get = [](const Scene& s) { return some(s.cell_layout ? s.cell_layout->seed : CellLayout{}.seed); };
      t.push_back(k);
    }
    t.push_back(RBC_LQ("cell_layout.wall_clearance", length, "um",
                       "random: the least distance the placement keeps between a cell and a wall, the same for "
                       "both methods (so that both place the same cells); each method refuses a value below its "
                       "own need: SPH one spacing, IB half a cell of its mesh",
                       wall_clearance, 0.0, false));
    // ---- [contact]
    t.push_back(RBC_Q("contact.range", length, "um",
                      "membrane-membrane contact between cells: a node nearer than this to another cell's segment "
                      "is pushed off it",
                      contact.range));
    t.push_back(RBC_Q("contact.strength", force_per_depth, "N/m",
                      "the contact force at touching, falling as (1 - d/range)^2 to 0 at the range", contact.strength,
                      0.0, false));
    // ---- [time]
    {
      KeySpec k =
          RBC_Q("time.end", dim::time, "ms", "end time of the run (at most 1 s: a cell transit takes ms)", time.end);
      k.required = true;
      k.max = 1.0;
      t.push_back(k);
    }
    t.push_back(RBC_Q("time.sample_interval", dim::time, "ms", "time-series sampling interval", time.sample_interval));
    t.push_back(RBC_Q("time.field_interval", dim::time, "ms", "interval between field snapshots (fields_NNNNN.h5)",
                      time.field_interval));
    // ---- [output]
    t.push_back(flag(
        "output.fields", "write particle/mesh fields (HDF5 + XDMF)", [](Scene& s) -> bool& { return s.output.fields; },
        [](const Scene& s) { return s.output.fields; }));
    t.push_back(flag(
        "output.plots", "draw PNG plots at the end (needs python3-matplotlib)",
        [](Scene& s) -> bool& { return s.output.plots; }, [](const Scene& s) { return s.output.plots; }));
    {
      KeySpec k{"output.shape_times",
                ValueType::quantity_list,
                dim::time,
                "ms",
                false,
                "times at which the cell outline is kept and drawn; default: 0, 0.1 ms, ... and time.end"};
      k.min = 0.0;
      k.set = [](Scene& s, const Value& v) { s.output.shape_times = std::get<std::vector<double>>(v); };
      k.get = [](const Scene& s) { return some(s.output.shape_times); };
      t.push_back(k);
    }
    t.push_back(RBC_Q("output.profile_time", dim::time, "ms", "time of the velocity profile u(y); 0: the end time",
                      output.profile_time, 0.0, false));
    t.push_back(
        RBC_Q("output.checkpoint_interval", dim::time, "ms",
              "time between checkpoints (checkpoint.h5, for --resume); 0: only at the end and on SIGINT/SIGTERM",
              output.checkpoint_interval, 0.0, false));
    // ---- [sph]
    t.push_back(RBC_Q("sph.spacing", length, "um", "initial particle spacing dx", sph.spacing));
    {
      KeySpec k = RBC_Q("sph.smoothing_ratio", none, "", "smoothing length over spacing, h/dx (kernel support 2h)",
                        sph.smoothing_ratio);
      k.type = ValueType::number;
      k.min = 0.5;
      k.max = 3.0;
      t.push_back(k);
    }
    t.push_back(RBC_OQ("sph.sound_speed", velocity, "m/s",
                       "artificial sound speed c0; default: the smallest that keeps density variations to 1 % (flow "
                       "speed, viscous stress, obstructed body force; see sph/src/simulation.cpp)",
                       sph.sound_speed));
    {
      KeySpec k = RBC_Q("sph.background_pressure", pressure, "Pa",
                        "background pressure p_b added to the equation of state (positive pressure everywhere); "
                        "0 by default: with the wall repulsion on it is not needed, and it makes the fluid press "
                        "into the wall margin",
                        sph.background_pressure, 0.0, false);
      t.push_back(k);
    }
    for (auto [key, member, meaning] :
         {std::tuple{"sph.cfl_acoustic", &SphParams::cfl_acoustic, "time-step factor on h/(c0 + |u|max)"},
          std::tuple{"sph.cfl_viscous", &SphParams::cfl_viscous, "time-step factor on rho h^2 / mu"},
          std::tuple{"sph.cfl_force", &SphParams::cfl_force, "time-step factor on sqrt(h/|a|max)"}}) {
      KeySpec k{key, ValueType::number, none, "", false, meaning};
      k.min = 0.0;
      k.min_exclusive = true;
      k.max = 1.0;
      double SphParams::*field =
          member;  // a plain variable: structured bindings cannot be captured before C++20 in clang 14
      k.set = [field](Scene& s, const Value& v) { s.sph.*field = std::get<double>(v); };
      k.get = [field](const Scene& s) { return some(s.sph.*field); };
      t.push_back(k);
    }
    {
      KeySpec k =
          RBC_Q("sph.shifting", none, "",
                "particle-shifting coefficient A in dr = -A h U dt grad C (U: sph.shifting_speed); 0 turns it off",
                sph.shifting, 0.0, false);
      k.type = ValueType::number;
      k.max = 10.0;
      t.push_back(k);
      t.push_back(sph_choice(
          "sph.shifting_speed",
          "the speed U in particle shifting's dr = -A h U dt grad C: \"local\" (each particle's own |v|; "
          "next to a wall it is small, and in a stenosis the near-wall fluid opens gaps from the wall that "
          "raise the flux by 1-2 % after 0.15 ms) or \"reference\" (the expected peak speed u_ref for every "
          "particle, the global scale of delta+-SPH; the fluid particles' mean volume is then held at m/rho0: "
          "the continuity equation does not see the shift, and shifting near the walls alone lets the "
          "volume drift). Not given, it is \"reference\" for the implicit scheme and \"local\" for the "
          "explicit one; docs/BENCHMARKS.md section 17, parts 9 and 10",
          {"local", "reference"}, std::vector{SphShiftSpeed::local, SphShiftSpeed::reference},
          &SphParams::shifting_speed));
      KeySpec tie = RBC_Q("sph.membrane_tie", none, "",
                          "implicit only, a diagnostic: each membrane node tied to the Shepard mean of the fluid "
                          "velocity around it by a friction this many times the node's own viscous coupling "
                          "(momentum-conserving; large values approach no-slip of the nodes, at more solver "
                          "iterations); 0 leaves the nodes free (docs/BENCHMARKS.md section 17, part 5)",
                          sph.membrane_tie, 0.0, false);
      tie.type = ValueType::number;
      tie.max = 1000.0;
      t.push_back(tie);
      KeySpec d = RBC_Q("sph.density_diffusion", none, "",
                        "delta of the delta-SPH density diffusion (between particles of one kind, never across the "
                        "membrane; in both time integrations, implicit in the pressure solve of \"implicit\"); 0 "
                        "turns it off",
                        sph.density_diffusion, 0.0, false);
      d.type = ValueType::number;
      d.max = 1.0;
      t.push_back(d);
      t.push_back(
          sph_choice("sph.viscous_correction",
                     "implicit only: \"none\" (the viscous term as the source has it) or \"moment\" (each pair's "
                     "coefficient weighted by w_ij = (e.A_i e + e.A_j e)/2, A_i the symmetric 2 x 2 that makes the "
                     "term exact on quadratic velocity fields for particle i's own neighbours; at h = 1.5 dx the "
                     "uncorrected term is 0.1 % too strong on sliding particle rows, a floor that refining dx does "
                     "not remove; docs/BENCHMARKS.md, the flow rows of the targets' table)",
                     {"none", "moment"}, std::vector{SphViscousCorrection::none, SphViscousCorrection::moment},
                     &SphParams::viscous_correction));
    }
    {
      KeySpec k = RBC_Q("sph.cfl_membrane", none, "",
                        "membrane substep as a fraction of 1/omega_max of the spring network (stable below 2)",
                        sph.cfl_membrane);
      k.type = ValueType::number;
      k.max = 4.0;
      t.push_back(k);
    }
    t.push_back(flag(
        "sph.wall_repulsion",
        "the source's pairwise repulsive force between a wall particle and a fluid particle, a membrane particle or "
        "an immersed marker closer than dx (penetration control; zero at the lattice spacing, so it leaves "
        "straight-wall flows unchanged; a marker's force is spread to the fluid as its membrane force is)",
        [](Scene& s) -> bool& { return s.sph.wall_repulsion; }, [](const Scene& s) { return s.sph.wall_repulsion; }));
    {
      KeySpec k{"sph.time_integration",
                ValueType::choice,
                {},
                "",
                false,
                "\"explicit\": kick-drift-kick, the step bounded by sound and viscosity; \"implicit\": viscosity "
                "and pressure solved each step, the step bounded by the flow (sph.cfl_advective)",
                {"explicit", "implicit"}};
      k.set = [](Scene& s, const Value& v) {
        s.sph.integration =
            std::get<std::string>(v) == "implicit" ? SphIntegration::implicit : SphIntegration::explicit_;
      };
      k.get = [](const Scene& s) { return some(integration_name(s.sph.integration)); };
      t.push_back(k);
      KeySpec d{"sph.driving",
                ValueType::choice,
                {},
                "",
                false,
                "how G drives the flow: \"body_force\" (G/rho on every fluid particle, MODEL.md); "
                "\"particle_pressure\" (the source's: every particle, walls included, carries the pressure G (L - x) "
                "from its x position, felt through the pressure term; explicit integration); "
                "\"particle_pressure_fluid\" (the same on fluid and membrane particles only, wall particles keep "
                "the fluid's equation-of-state pressure). docs/REPRODUCTION.md",
                {"body_force", "particle_pressure", "particle_pressure_fluid"}};
      d.set = [](Scene& s, const Value& v) {
        const std::string& n = std::get<std::string>(v);
        s.sph.driving = n == "particle_pressure"         ? SphDriving::particle_pressure
                        : n == "particle_pressure_fluid" ? SphDriving::particle_pressure_fluid
                                                         : SphDriving::body_force;
      };
      d.get = [](const Scene& s) { return some(sph_driving_name(s.sph.driving)); };
      t.push_back(d);
      t.push_back(sph_choice(
          "sph.membrane_coupling",
          "how the membrane meets the fluid: \"immersed\" (massless markers in an uncut fluid, moved "
          "with the fluid's kernel mean, their forces spread with the same kernel, as in IB; needs the "
          "implicit scheme, equal viscosities and no sph.membrane_tie) or \"particles\" (its nodes are SPH "
          "particles of the fluid, the source's model; they slip against the fluid: at dx 0.2 um study A's "
          "peak DI is 4.4 % below IB's, the markers' 1.1 % above). Not given, it is \"immersed\" where the "
          "scene allows it and \"particles\" elsewhere; docs/BENCHMARKS.md section 17, parts 6, 7 and 10",
          {"particles", "immersed"}, std::vector{SphCoupling::particles, SphCoupling::immersed}, &SphParams::coupling));
      KeySpec a{"sph.cfl_advective",
                ValueType::number,
                none,
                "",
                false,
                "implicit integration: time-step factor on h/|u|max (|u|max at least the expected peak speed)"};
      a.min = 0.0;
      a.min_exclusive = true;
      a.max = 2.0;
      a.set = [](Scene& s, const Value& v) { s.sph.cfl_advective = std::get<double>(v); };
      a.get = [](const Scene& s) { return some(s.sph.cfl_advective); };
      t.push_back(a);
      KeySpec r{"sph.solver_tolerance",
                ValueType::number,
                none,
                "",
                false,
                "implicit integration: relative residual at which the linear solves stop"};
      r.min = 1e-14;
      r.max = 1e-2;
      r.set = [](Scene& s, const Value& v) { s.sph.solver_tolerance = std::get<double>(v); };
      r.get = [](const Scene& s) { return some(s.sph.solver_tolerance); };
      t.push_back(r);
    }
    t.push_back(integer(
        "sph.threads", "threads; 0 uses every core", [](Scene& s) -> int& { return s.sph.threads; },
        [](const Scene& s) { return s.sph.threads; }, 0, 1024));
    // ---- [ib]
    t.push_back(integer(
        "ib.cells_across", "coarse mesh cells across the inlet height (square-ish along x)",
        [](Scene& s) -> int& { return s.ib.cells_across; }, [](const Scene& s) { return s.ib.cells_across; }, 1, 64));
    t.push_back(integer(
        "ib.refinement", "global refinements of the coarse channel mesh",
        [](Scene& s) -> int& { return s.ib.refinement; }, [](const Scene& s) { return s.ib.refinement; }, 0, 8));
    t.push_back(integer(
        "ib.membrane_refinement",
        "extra refinement levels near the membrane (the band follows the cell; 0: uniform mesh)",
        [](Scene& s) -> int& { return s.ib.membrane_refinement; },
        [](const Scene& s) { return s.ib.membrane_refinement; }, 0, 4));
    t.push_back(RBC_Q("ib.membrane_band", length, "um", "half-width of the refined band around the membrane",
                      ib.membrane_band));
    t.push_back(integer(
        "ib.degree", "velocity degree k of Taylor-Hood Q(k)/Q(k-1)", [](Scene& s) -> int& { return s.ib.degree; },
        [](const Scene& s) { return s.ib.degree; }, 2, 4));
    t.push_back(RBC_Q("ib.time_step", dim::time, "ms", "time step", ib.time_step));
    {
      KeySpec k{
          "ib.coupling", ValueType::choice, {}, "", false, "membrane-fluid coupling", {"semi-implicit", "explicit"}};
      k.set = [](Scene& s, const Value& v) {
        s.ib.coupling = std::get<std::string>(v) == "explicit" ? IbCoupling::explicit_ : IbCoupling::semi_implicit;
      };
      k.get = [](const Scene& s) { return some(coupling_name(s.ib.coupling)); };
      t.push_back(k);
      KeySpec d{"ib.driving",
                ValueType::choice,
                {},
                "",
                false,
                "\"periodic\" (body force G/rho) or \"pressure\" (inlet traction G L, outlet 0)",
                {"periodic", "pressure"}};
      d.set = [](Scene& s, const Value& v) {
        s.ib.driving =
            std::get<std::string>(v) == "pressure" ? IbDriving::pressure_inlet : IbDriving::periodic_body_force;
      };
      d.get = [](const Scene& s) { return some(driving_name(s.ib.driving)); };
      t.push_back(d);
    }
    t.push_back(flag(
        "ib.convection", "include the Navier-Stokes convective term", [](Scene& s) -> bool& { return s.ib.convection; },
        [](const Scene& s) { return s.ib.convection; }));
    t.push_back(flag(
        "ib.wall_contact",
        "push every membrane node nearer than contact.range to a wall off it by the cells' contact law "
        "(contact.range, contact.strength), the wall counting as another cell; the mesh does not resolve a "
        "thinner plasma film, and without it a stiff cell's film closed and the cell stuck to the wall "
        "(docs/STABILITY.md, the blockage trend). SPH keeps the source's wall repulsion, sph.wall_repulsion",
        [](Scene& s) -> bool& { return s.ib.wall_contact; }, [](const Scene& s) { return s.ib.wall_contact; }));
    t.push_back(RBC_OQ("ib.wall_contact_strength", force_per_depth, "N/m",
                       "the walls' contact force at touching (ib.wall_contact), when it should differ from the cells' "
                       "contact.strength (the default); the range stays contact.range. A plugging study can so hold "
                       "a stiff cell's film open without changing the cell-cell law (docs/STABILITY.md, how long a "
                       "plug holds)",
                       ib.wall_contact_strength));
    // ---- [resources]
    {
      KeySpec k = RBC_Q("resources.memory_gib", none, "",
                        "memory budget in GiB a run may plan for (0: half of this machine's physical memory); "
                        "a scene estimated beyond it is refused before anything is allocated",
                        resources.memory_gib, 0.0, false);
      k.type = ValueType::number;
      t.push_back(k);
    }
    // ---- [study]
    {
      KeySpec k{"study.parameter",
                ValueType::text,
                {},
                "",
                false,
                "a case key to vary, e.g. \"membrane.kb\"; one run per value"};
      k.set = [](Scene& s, const Value& v) { study(s).parameter = std::get<std::string>(v); };
      k.get = [](const Scene& s) -> std::optional<Value> {
        if (s.study) return Value(s.study->parameter);
        return std::nullopt;
      };
      t.push_back(k);
      KeySpec v{"study.values",
                ValueType::value_list,
                {},
                "",
                false,
                "the values, each as it would be written after --set KEY="};
      v.set = [](Scene& s, const Value& val) { study(s).values = std::get<std::vector<std::string>>(val); };
      v.get = [](const Scene& s) -> std::optional<Value> {
        if (s.study) return Value(s.study->values);
        return std::nullopt;
      };
      t.push_back(v);
    }
    return t;
  }();
  return table;
}

#undef RBC_Q
#undef RBC_OQ
#undef RBC_MQ
#undef RBC_LQ

const KeySpec* find_key(std::string_view key) {
  for (const auto& k : key_table()) {
    if (k.key == key) return &k;
  }
  return nullptr;
}

// "cells[2].kb" → (2, the row of membrane.kb); nullopt for any other key.
struct CellKey {
  int index;
  const KeySpec* spec;
};
std::optional<CellKey> cell_key(std::string_view key) {
  if (!key.starts_with("cells[")) return std::nullopt;
  const auto close = key.find("].");
  if (close == std::string_view::npos || close == 6) return std::nullopt;
  int index = 0;
  for (std::size_t i = 6; i < close; ++i) {
    if (key[i] < '0' || key[i] > '9' || index > 100000) return std::nullopt;
    index = 10 * index + (key[i] - '0');
  }
  const KeySpec* spec = find_key("membrane." + std::string(key.substr(close + 2)));
  if (spec == nullptr) return std::nullopt;
  return CellKey{index, spec};
}

// A key of the table, or a per-cell one.
bool is_case_key(std::string_view key) { return find_key(key) != nullptr || cell_key(key).has_value(); }

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string suggestion(std::string_view key) {
  const KeySpec* best = nullptr;
  std::size_t best_d = std::string::npos;
  for (const auto& k : key_table()) {
    std::size_t d = edit_distance(key, k.key);
    // Also compare the leaf alone, so "[fluid] viscosty" finds fluid.viscosity
    // and a key under the wrong section finds its right one.
    const auto leaf = key.substr(key.rfind('.') + 1);
    const auto kleaf = std::string_view(k.key).substr(k.key.rfind('.') + 1);
    d = std::min(
        d, edit_distance(leaf, kleaf) + (key.substr(0, key.rfind('.')) == k.key.substr(0, k.key.rfind('.')) ? 0 : 1));
    if (d < best_d) {
      best_d = d;
      best = &k;
    }
  }
  if (best != nullptr && best_d <= std::max<std::size_t>(2, key.size() / 4))
    return "; did you mean '" + best->key + "'?";
  return "; see docs/CASE_FILE.md for the known keys";
}

std::string dimension_name(const Dimension& d) {
  using namespace dim;
  static const std::vector<std::pair<Dimension, std::string>> names{
      {none, "a dimensionless number"},
      {length, "a length (e.g. \"2.8 um\")"},
      {area, "an area (e.g. \"13.5 um^2\")"},
      {dim::time, "a time (e.g. \"0.85 ms\")"},
      {velocity, "a velocity (e.g. \"0.1 m/s\")"},
      {density, "a density (e.g. \"1000 kg/m^3\")"},
      {viscosity, "a dynamic viscosity (e.g. \"1e-3 Pa s\")"},
      {pressure_gradient, "a pressure gradient (e.g. \"1e7 Pa/m\")"},
      {energy_per_depth, "an energy per unit depth (e.g. \"5e-10 J/m\")"},
      {force_per_depth, "a force per unit depth (e.g. \"0.1 N/m\")"},
      {pressure, "a pressure (e.g. \"450 Pa\")"}};
  for (const auto& [dd, n] : names) {
    if (dd == d) return n;
  }
  return "a quantity of dimension " + to_string(d);
}

// ---- where each value came from -----------------------------------------------

struct Source {
  std::string file;
  int line = 0;
};

// A double with 15 digits where they read back as the same value, else 17
// (case.used.toml must reproduce the run).
std::string number_text(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.15g", x);
  if (std::strtod(buf, nullptr) != x) std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::string node_text(const toml::node& n) {
  // Floats as number_text ("5e-11"), not toml++'s 17 digits.
  if (const auto* f = n.as_floating_point()) return number_text(f->get());
  std::ostringstream os;
  n.visit([&os](const auto& x) { os << x; });
  return os.str();
}

struct RawEntry {
  const toml::node* node = nullptr;
  Source where;
};

class Reader {
 public:
  Reader(std::string name) : name_(std::move(name)) {}

  void add_file_table(const toml::table& root) {
    for (const auto& [section_key, section_node] : root) {
      const std::string section(section_key.str());
      const Source sec_where{name_, static_cast<int>(section_node.source().begin.line)};
      if (section == "cells") {
        add_cells(section_node, sec_where);
        continue;
      }
      const auto* sec = section_node.as_table();
      if (sec == nullptr) {
        throw CaseError(
            name_, sec_where.line, section,
            "unknown top-level key (every key belongs to a section such as [geometry])" + suggestion(section));
      }
      sections_.insert(section);
      bool known_section = false;
      for (const auto& k : key_table()) known_section |= k.key.starts_with(section + ".");
      if (!known_section)
        throw CaseError(name_, sec_where.line, section,
                        "unknown section [" + section + "]" + suggestion(section + ".x"));
      for (const auto& [leaf, node] : *sec) {
        const std::string key = section + "." + std::string(leaf.str());
        const Source where{name_, static_cast<int>(node.source().begin.line)};
        if (find_key(key) == nullptr) throw CaseError(name_, where.line, key, "unknown key" + suggestion(key));
        entries_[key] = {&node, where};
      }
    }
  }

  // [[cells]]: an array of tables, each a cell's x0, y0 and any [membrane] key it overrides.
  void add_cells(const toml::node& node, const Source& where) {
    const auto* arr = node.as_array();
    if (arr == nullptr || !arr->is_array_of_tables() || arr->empty()) {
      throw CaseError(name_, where.line, "cells",
                      "expected an array of tables, one [[cells]] per cell (with x0 and y0, and any [membrane] key "
                      "the cell overrides)");
    }
    sections_.insert("cells");
    cell_tables_ = static_cast<int>(arr->size());
    for (std::size_t i = 0; i < arr->size(); ++i) {
      for (const auto& [leaf, value] : *arr->at(i).as_table()) {
        const std::string key = "cells[" + std::to_string(i) + "]." + std::string(leaf.str());
        const Source w{name_, static_cast<int>(value.source().begin.line)};
        if (!cell_key(key)) {
          throw CaseError(name_, w.line, key,
                          "unknown key of a cell (a cell takes x0, y0 and the [membrane] keys)" +
                              suggestion("membrane." + std::string(leaf.str())));
        }
        entries_[key] = {&value, w};
      }
    }
  }

  void add_override(const std::string& text) {
    const auto eq = text.find('=');
    const std::string where = "--set " + text;
    if (eq == std::string::npos || eq == 0) {
      throw CaseError("command line", 0, "", "'" + where + "': expected KEY=VALUE, e.g. --set membrane.kb=5e-9");
    }
    std::string key = text.substr(0, eq);
    std::string value = text.substr(eq + 1);
    auto trim = [](std::string& s) {
      s.erase(0, s.find_first_not_of(" \t"));
      s.erase(s.find_last_not_of(" \t") + 1);
    };
    trim(key);
    trim(value);
    if (!is_case_key(key)) throw CaseError("command line (" + where + ")", 0, key, "unknown key" + suggestion(key));
    if (const auto ck = cell_key(key); ck && ck->index >= cell_tables_) {
      throw CaseError("command line (" + where + ")", 0, key,
                      "the case has " + std::to_string(cell_tables_) + " [[cells]] (cells[0] to cells[" +
                          std::to_string(cell_tables_ - 1) + "]); --set changes a cell's keys, it adds no cell");
    }
    // The value is TOML when it parses as such (numbers, booleans, arrays,
    // quoted strings); otherwise it is taken as a string ("5e-9 J/m").
    toml::table parsed;
    try {
      parsed = toml::parse("v = " + value);
    } catch (const toml::parse_error&) {
      parsed = toml::table{};
      parsed.insert("v", value);
    }
    overrides_.push_back(std::make_unique<toml::table>(std::move(parsed)));
    entries_[key] = {overrides_.back()->get("v"), {"command line (" + where + ")", 0}};
    sections_.insert(key.substr(0, key.find('.')));
  }

  Scene build() {
    Scene s;
    if (sections_.contains("membrane") || sections_.contains("cells") || sections_.contains("cell_layout"))
      s.membrane.emplace();
    for (const auto& spec : key_table()) {
      const auto it = entries_.find(spec.key);
      if (it == entries_.end()) {
        if (spec.required) {
          throw CaseError(name_, 0, spec.key, "required key is missing (" + describe(spec) + ")");
        }
        continue;
      }
      spec.set(s, convert(spec, it->second));
    }
    s.source_file = name_;
    derive_defaults(s);
    build_cells(s);
    check(s);
    return s;
  }

  // Each [[cells]] table: the [membrane] values, then its own keys.
  void build_cells(Scene& s) const {
    for (int i = 0; i < cell_tables_; ++i) {
      const std::string prefix = "cells[" + std::to_string(i) + "].";
      if (!given(prefix + "x0"))
        fail_at("cells", "cell " + std::to_string(i) + " has no x0 (every [[cells]] needs one)");
      Scene one;
      one.membrane = *s.membrane;
      one.membrane->y0 = 0.0;
      for (const auto& [key, entry] : entries_) {
        if (!key.starts_with(prefix)) continue;
        KeySpec spec = *cell_key(key)->spec;
        spec.key = key;
        spec.set(one, convert(spec, entry));
      }
      s.cells.push_back(*one.membrane);
    }
  }

  [[nodiscard]] Value convert(const KeySpec& spec, const RawEntry& e) const {
    const toml::node& n = *e.node;
    auto fail = [&](const std::string& msg) -> CaseError {
      return CaseError(e.where.file, e.where.line, spec.key, msg);
    };
    Value v;
    switch (spec.type) {
      case ValueType::quantity:
      case ValueType::number:
        v = to_quantity(spec, n, fail);
        break;
      case ValueType::integer: {
        if (!n.is_integer()) throw fail("expected an integer, got " + show(n));
        const long long i = n.as_integer()->get();
        if (spec.min && static_cast<double>(i) < *spec.min) {
          throw fail("must be >= " + format_number(*spec.min) + " (got " + std::to_string(i) + ")");
        }
        if (spec.max && static_cast<double>(i) > *spec.max) {
          throw fail("must be <= " + format_number(*spec.max) + " (got " + std::to_string(i) + ")");
        }
        v = i;
        break;
      }
      case ValueType::boolean:
        if (!n.is_boolean()) throw fail("expected true or false, got " + show(n));
        v = n.as_boolean()->get();
        break;
      case ValueType::text:
        if (!n.is_string()) throw fail("expected a string, got " + show(n));
        v = n.as_string()->get();
        break;
      case ValueType::choice: {
        if (!n.is_string()) throw fail("expected one of " + choice_list(spec) + ", got " + show(n));
        const std::string c = n.as_string()->get();
        if (std::find(spec.choices.begin(), spec.choices.end(), c) == spec.choices.end()) {
          throw fail("expected one of " + choice_list(spec) + ", got \"" + c + "\"");
        }
        v = c;
        break;
      }
      case ValueType::quantity_list: {
        const auto* arr = n.as_array();
        if (arr == nullptr) throw fail("expected a list of " + dimension_name(spec.dim) + ", got " + show(n));
        std::vector<double> out;
        for (const auto& item : *arr) out.push_back(std::get<double>(to_quantity(spec, item, fail)));
        v = out;
        break;
      }
      case ValueType::value_list: {
        const auto* arr = n.as_array();
        if (arr == nullptr || arr->empty()) throw fail("expected a non-empty list of values, got " + show(n));
        std::vector<std::string> out;
        for (const auto& item : *arr) {
          if (item.is_string()) {
            out.push_back(item.as_string()->get());
          } else if (item.is_number() || item.is_boolean()) {
            out.push_back(node_text(item));
          } else {
            throw fail("list items must be numbers, booleans or strings, got " + show(item));
          }
        }
        v = out;
        break;
      }
    }
    return v;
  }

 private:
  template <class Fail>
  static Value to_quantity(const KeySpec& spec, const toml::node& n, Fail& fail) {
    double x = 0.0;
    if (n.is_number()) {
      x = n.is_integer() ? static_cast<double>(n.as_integer()->get()) : n.as_floating_point()->get();
    } else if (n.is_string()) {
      Quantity q;
      try {
        q = parse_quantity(n.as_string()->get());
      } catch (const UnitError& err) {
        throw fail(std::string(err.what()) + "; expected " + dimension_name(spec.dim));
      }
      if (!(q.dimension == spec.dim)) {
        throw fail("expected " + dimension_name(spec.dim) + ", got \"" + n.as_string()->get() + "\", which is " +
                   dimension_name(q.dimension));
      }
      x = q.value;
    } else {
      throw fail("expected " + dimension_name(spec.dim) + ", got " + show(n));
    }
    if (!std::isfinite(x)) throw fail("value is not finite");
    if (spec.min && (spec.min_exclusive ? !(x > *spec.min) : !(x >= *spec.min))) {
      throw fail("must be " + std::string(spec.min_exclusive ? "> " : ">= ") + format_number(*spec.min) + " (got " +
                 format_number(x) + " in SI)");
    }
    if (spec.max && !(x <= *spec.max)) {
      throw fail("must be <= " + format_number(*spec.max) + " (got " + format_number(x) + ")");
    }
    return x;
  }

 public:
  static std::string format_number(double x) { return number_text(x); }

 private:
  static std::string show(const toml::node& n) {
    std::ostringstream os;
    const char* type = n.is_string()           ? "string"
                       : n.is_integer()        ? "integer"
                       : n.is_floating_point() ? "float"
                       : n.is_boolean()        ? "boolean"
                       : n.is_array()          ? "array"
                       : n.is_table()          ? "table"
                                               : "value";
    os << type << ' ' << node_text(n);
    return os.str();
  }
  static std::string choice_list(const KeySpec& spec) {
    std::string s;
    for (const auto& c : spec.choices) s += (s.empty() ? "\"" : ", \"") + c + "\"";
    return s;
  }
  static std::string describe(const KeySpec& spec) {
    return spec.meaning + (spec.type == ValueType::quantity ? "; " + dimension_name(spec.dim) : "");
  }

  [[nodiscard]] Source where(const std::string& key) const {
    const auto it = entries_.find(key);
    if (it == entries_.end()) return {name_, 0};
    return it->second.where;
  }
  [[nodiscard]] bool given(const std::string& key) const { return entries_.contains(key); }
  [[noreturn]] void fail_at(const std::string& key, const std::string& msg) const {
    const Source w = where(key);
    throw CaseError(w.file, w.line, key, msg);
  }

  void derive_defaults(Scene& s) const {
    if (!given("fluid.cytoplasm_viscosity")) s.fluid.cytoplasm_viscosity = s.fluid.viscosity;
    // The implicit scheme's defaults: the immersed coupling where it can run
    // (elsewhere the membrane nodes are particles of the fluid, the only other
    // choice) and shifting at the reference speed (BENCHMARKS 17 part 10).
    // The explicit scheme keeps the source's model, with which its figures
    // (BENCHMARKS 1, 2, 14) were measured.
    const bool implicit = s.sph.integration == SphIntegration::implicit;
    if (!given("sph.membrane_coupling") &&
        (!implicit || s.sph.membrane_tie > 0.0 || s.fluid.cytoplasm_viscosity != s.fluid.viscosity)) {
      s.sph.coupling = SphCoupling::particles;
    }
    if (!given("sph.shifting_speed") && !implicit) s.sph.shifting_speed = SphShiftSpeed::local;
    if (s.membrane && !given("membrane.x0")) s.membrane->x0 = s.channel.l1;
    if (s.cell_layout && !given("cell_layout.x0")) s.cell_layout->x0 = s.channel.l1;
    if (s.output.shape_times.empty() && !given("output.shape_times")) {
      // 0, 0.1, ... ms up to the end, and the end itself (MODEL.md §6).
      for (int i = 0; 1e-4 * i < s.time.end * (1 - 1e-9); ++i) s.output.shape_times.push_back(1e-4 * i);
      s.output.shape_times.push_back(s.time.end);
    }
    if (s.output.profile_time == 0.0) s.output.profile_time = s.time.end;
  }

  // Cross-key checks: the physical sense of the scene as a whole.
  void check(const Scene& s) const {
    if (!s.ib.wall_contact && given("ib.wall_contact_strength"))
      fail_at("ib.wall_contact_strength", "has no meaning with ib.wall_contact = false (the walls' contact is off)");
    const auto& c = s.channel;
    if (c.shape == ChannelShape::straight) {
      for (const char* k : {"geometry.l2", "geometry.l3", "geometry.l4", "geometry.r1", "geometry.r2", "geometry.r3",
                            "geometry.r4", "geometry.throat_height"}) {
        if (given(k)) fail_at(k, "has no meaning for geometry.shape = \"straight\"");
      }
    } else {
      if (c.throat_height) {
        for (const char* k : {"geometry.r1", "geometry.r2", "geometry.r3", "geometry.r4"}) {
          if (given(k)) fail_at(k, "give either geometry.throat_height or the arc radii r1..r4, not both");
        }
        if (!(*c.throat_height < std::min(c.height_inlet, c.height_outlet))) {
          fail_at("geometry.throat_height",
                  "the throat (" + um(*c.throat_height) + ") must be narrower than the inlet and outlet heights");
        }
      }
      const double lt = 0.5 * (c.length - c.l1 - c.l2 - c.l3 - c.l4);
      if (!(lt > 0.0)) {
        fail_at("geometry.length", "l1+l2+l3+l4 = " + um(c.l1 + c.l2 + c.l3 + c.l4) +
                                       " leaves no room for the two "
                                       "transitions in length L = " +
                                       um(c.length));
      }
      if (!c.throat_height) {
        const char* bad = c.r1 + c.r2 < lt ? "geometry.r1" : c.r3 + c.r4 < lt ? "geometry.r3" : nullptr;
        if (bad != nullptr) {
          fail_at(bad, "two tangent arcs of radii summing to less than the transition length L_t = " + um(lt) +
                           " cannot join the inlet to the throat (need r_a + r_b >= L_t)");
        }
        // Each S of two tangent arcs falls by δ = (r_a + r_b)(1 − cos α), sin α = L_t/(r_a + r_b).
        auto drop = [lt](double ra, double rb) { return (ra + rb) * (1.0 - std::cos(std::asin(lt / (ra + rb)))); };
        const double d_in = drop(c.r1, c.r2);
        const double d_out = drop(c.r3, c.r4);
        if (!(c.height_inlet - 2.0 * d_in > 0.0)) {
          fail_at(given("geometry.r1") ? "geometry.r1" : "geometry.length",
                  "the throat closes: each wall falls by " + um(d_in) + ", more than half the inlet height " +
                      um(c.height_inlet));
        }
        const double h3_in = c.height_inlet - 2.0 * d_in;
        const double h3_out = c.height_outlet - 2.0 * d_out;
        if (std::abs(h3_in - h3_out) > 1e-9 * c.height_inlet) {
          fail_at(given("geometry.r3") ? "geometry.r3" : "geometry.r1",
                  "the entry arcs (r1, r2) reach a throat of " + um(h3_in) + " but the exit arcs (r3, r4) one of " +
                      um(h3_out) + "; they must meet at the same throat height");
        }
      }
    }
    if (std::abs(c.height_outlet - c.height_inlet) > 1e-12) {
      fail_at("geometry.height_outlet",
              "must equal geometry.height_inlet (" + um(c.height_inlet) + "): the channel is periodic in x");
    }
    std::optional<ChannelGeometry> g;
    try {
      g.emplace(c);
    } catch (const std::invalid_argument& e) {
      fail_at("geometry.shape", std::string("impossible channel: ") + e.what());
    }
    if (s.time.sample_interval > s.time.end) {
      fail_at("time.sample_interval", "is longer than time.end (" + format_number(s.time.end) + " s)");
    }
    for (double ts : s.output.shape_times) {
      if (ts > s.time.end * (1 + 1e-12)) fail_at("output.shape_times", "a time is after time.end");
    }
    if (s.output.profile_time > s.time.end * (1 + 1e-12)) fail_at("output.profile_time", "is after time.end");
    const double min_h = g->min_height();
    if (s.sph.spacing * 8.0 > min_h) {
      fail_at("sph.spacing", "gives fewer than 8 particles across the narrowest section (" + um(min_h) + ")");
    }
    if (s.sph.driving != SphDriving::body_force && s.sph.integration == SphIntegration::implicit) {
      fail_at("sph.driving", "\"" + sph_driving_name(s.sph.driving) +
                                 "\" needs sph.time_integration = \"explicit\" (the implicit scheme's pressure is "
                                 "its own unknown); use \"body_force\"");
    }
    if (s.sph.viscous_correction != SphViscousCorrection::none && s.sph.integration != SphIntegration::implicit)
      fail_at("sph.viscous_correction",
              "needs sph.time_integration = \"implicit\" (the corrected term is in the "
              "implicit velocity matrix only)");
    if (s.sph.membrane_tie > 0.0 && s.sph.integration != SphIntegration::implicit) {
      fail_at("sph.membrane_tie", "needs sph.time_integration = \"implicit\" (the tie is solved with the velocity)");
    }
    if (s.sph.coupling == SphCoupling::immersed) {
      if (s.sph.integration != SphIntegration::implicit)
        fail_at("sph.membrane_coupling",
                "\"immersed\" needs sph.time_integration = \"implicit\" (the markers are constrained to the "
                "fluid in the velocity solve)");
      if (s.sph.membrane_tie > 0.0)
        fail_at("sph.membrane_coupling",
                "\"immersed\" holds the markers to the fluid itself: give no sph.membrane_tie");
      if (s.fluid.cytoplasm_viscosity != s.fluid.viscosity)
        fail_at("sph.membrane_coupling",
                "\"immersed\" needs fluid.cytoplasm_viscosity = fluid.viscosity (fluid may pass the markers, "
                "so a particle's side does not decide its viscosity)");
    }
    if (!s.cells.empty()) {
      if (s.cell_layout) fail_at("cell_layout.arrangement", "give either [[cells]] or [cell_layout], not both");
      for (std::size_t i = 0; i < s.cells.size(); ++i) {
        const std::string prefix = "cells[" + std::to_string(i) + "]";
        check_cell(s, *g, s.cells[i], prefix, prefix + ".x0");
      }
    } else if (s.cell_layout) {
      check_layout(s, *g);
    } else if (s.membrane) {
      check_cell(s, *g, *s.membrane, "membrane", "membrane.x0");
    }
    if (s.study) {
      const auto& st = *s.study;
      if (st.parameter.empty()) fail_at("study.values", "study.parameter is missing");
      if (st.values.empty()) fail_at("study.parameter", "study.values is missing");
      if (!is_case_key(st.parameter) || st.parameter.starts_with("study.")) {
        fail_at("study.parameter",
                "\"" + st.parameter + "\" is not a case key that can be varied" + suggestion(st.parameter));
      }
    }
  }

  // One cell's own sense: inside the channel, its circle fitting there, its
  // springs able to enclose its area. Errors name prefix.key where the cell
  // gives the key itself ([[cells]]), else the [membrane] key it inherits;
  // `place` names the key of its position.
  void check_cell(const Scene& s, const ChannelGeometry& g, const MembraneSpec& m, const std::string& prefix,
                  const std::string& place) const {
    const auto& c = s.channel;
    auto key = [&](const std::string& leaf) {
      return given(prefix + "." + leaf) ? prefix + "." + leaf : "membrane." + leaf;
    };
    const std::string who =
        prefix == "membrane" ? std::string("the cell") : "cell " + prefix.substr(5, prefix.size() - 6);
    if (!(m.x0 >= 0.0 && m.x0 < c.length)) fail_at(place, "must lie inside the channel, 0 <= x0 < L");
    const double h_local = 2.0 * g.half_height(m.x0);
    // The initial circle must fit with at least a spacing to spare on each side.
    if (!(2.0 * m.radius + std::abs(m.y0) * 2.0 < h_local - 2.0 * s.sph.spacing)) {
      fail_at(given(prefix + ".radius") ? prefix + ".radius" : place,
              who + " (initial circle of diameter " + um(2 * m.radius) + ") at y0 = " + um(m.y0) +
                  " does not fit the channel of height " + um(h_local) + " at x0 = " + um(m.x0));
    }
    if (2.0 * m.radius > c.length) fail_at(key("radius"), "the cell is longer than the periodic channel");
    // The rest shape is relaxed from the initial circle: its springs must
    // start near their rest length, and the rest perimeter must be able to
    // enclose the target area (a circle encloses the most, P^2 / 4 pi).
    const double perimeter = m.nodes * m.l0, circle = 2.0 * std::numbers::pi * m.radius;
    // Blame the key the user set last: one from the command line first.
    std::string blame = key("l0");
    for (const char* k : {"radius", "nodes", "l0"}) {
      if (given(key(k)) && where(key(k)).file.starts_with("command line")) blame = key(k);
    }
    if (blame == key("l0") && !given(key("l0"))) {
      for (const char* k : {"radius", "nodes"}) {
        if (given(key(k))) blame = key(k);
      }
    }
    auto len = [](double x) {
      char b[32];
      std::snprintf(b, sizeof b, "%.4g um", x * 1e6);
      return std::string(b);
    };
    if (!(perimeter >= 0.5 * circle && perimeter <= 2.0 * circle)) {
      fail_at(blame, "the rest perimeter N l0 = " + std::to_string(m.nodes) + " x " + len(m.l0) + " = " +
                         len(perimeter) + " is far from the initial circle's 2 pi R0 = " + len(circle) +
                         " (membrane.radius = " + len(m.radius) +
                         "); the rest shape is relaxed from that circle, so N l0 must lie within a factor 2 of it "
                         "(l0 = 2 pi R0 / N = " +
                         len(circle / m.nodes) + " matches it)");
    }
    const double most = perimeter * perimeter / (4.0 * std::numbers::pi);
    if (m.area_target() > most) {
      fail_at(given(key("area_ratio")) ? key("area_ratio") : blame,
              "the target area s_e = area_ratio x pi R0^2 = " + format_number(m.area_target() * 1e12) +
                  " um^2 cannot be enclosed by the rest perimeter N l0 = " + len(perimeter) +
                  " (a circle of it holds " + format_number(most * 1e12) + " um^2 at most)");
    }
  }

  void check_layout(const Scene& s, const ChannelGeometry& g) const {
    const CellLayout& l = *s.cell_layout;
    if ((l.count > 0) == (l.area_fraction > 0.0)) {
      fail_at(given("cell_layout.count") ? "cell_layout.count" : "cell_layout.area_fraction",
              "give one of cell_layout.count (> 0) and cell_layout.area_fraction (> 0)");
    }
    MembraneSpec m = *s.membrane;
    if (l.arrangement == CellArrangement::train) {
      for (const std::string& k : layout_keys_without_meaning(l.arrangement)) {
        if (given(k)) fail_at(k, "has no meaning for the \"train\" arrangement");
      }
      m.x0 = l.x0;
      m.y0 = l.y0;
      if (l.count > 0 && l.spacing > 0.0 && l.count * l.spacing > s.channel.length * (1 + 1e-12)) {
        fail_at("cell_layout.spacing", std::to_string(l.count) + " cells " + um(l.spacing) +
                                           " apart do not fit the periodic length L = " + um(s.channel.length) +
                                           " (the train would overlap itself)");
      }
    } else {
      for (const std::string& k : layout_keys_without_meaning(l.arrangement)) {
        if (given(k)) fail_at(k, "has no meaning for the \"random\" arrangement (give cell_layout.seed)");
      }
      m.x0 = 0.5 * s.channel.length;
      m.y0 = 0.0;
    }
    check_cell(s, g, m, "membrane", l.arrangement == CellArrangement::train ? "cell_layout.x0" : "membrane.radius");
  }

  static std::string um(double x) { return format_number(x * 1e6) + " um"; }

  std::string name_;
  std::map<std::string, RawEntry> entries_;
  std::set<std::string> sections_;
  int cell_tables_ = 0;  ///< how many [[cells]] the file gives
  std::vector<std::unique_ptr<toml::table>> overrides_;
};

Scene read_parsed(const toml::table& root, const std::string& name, const std::vector<std::string>& overrides) {
  Reader r(name);
  r.add_file_table(root);
  for (const auto& o : overrides) r.add_override(o);
  Scene s = r.build();
  // A study's values must each make a valid scene: check them now, not at hour 3.
  if (s.study) {
    for (const auto& v : s.study->values) {
      Reader rv(name);
      rv.add_file_table(root);
      for (const auto& o : overrides) rv.add_override(o);
      try {
        rv.add_override(s.study->parameter + "=" + v);
        (void)rv.build();
      } catch (const CaseError& e) {
        throw CaseError(name, 0, "study.values",
                        "value \"" + v + "\" of " + s.study->parameter + " is invalid: " + e.what());
      }
    }
  }
  return s;
}

}  // namespace

Scene read_case_text(std::string_view toml_text, std::string_view name, const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(toml_text, std::string_view(name));
  } catch (const toml::parse_error& e) {
    throw CaseError(std::string(name), static_cast<int>(e.source().begin.line), "",
                    "syntax error: " + std::string(e.description()));
  }
  return read_parsed(root, std::string(name), overrides);
}

std::optional<std::size_t> study_value_index(const StudyParams& study, std::string_view text) {
  const auto& values = study.values;
  for (std::size_t i = 0; i < values.size(); ++i)
    if (values[i] == text) return i;
  std::size_t used = 0;
  long index = -1;
  try {
    index = std::stol(std::string(text), &used);
  } catch (const std::exception&) {
  }
  if (used == text.size() && index >= 0 && static_cast<std::size_t>(index) < values.size())
    return static_cast<std::size_t>(index);
  Quantity q;
  try {
    q = parse_quantity(text);
  } catch (const UnitError&) {
    return std::nullopt;
  }
  for (std::size_t i = 0; i < values.size(); ++i) {
    try {
      const Quantity v = parse_quantity(values[i]);
      if ((q.dimension == v.dimension || q.dimension == dim::none) &&
          std::abs(q.value - v.value) <= 1e-12 * std::max(std::abs(q.value), std::abs(v.value)))
        return i;
    } catch (const UnitError&) {  // a value that is no quantity (a scheme's name) matches by its text only
    }
  }
  return std::nullopt;
}

Scene read_case(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw CaseError(file.string(), 0, "", "cannot open the case file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return read_case_text(ss.str(), file.string(), overrides);
}

namespace {

std::string toml_quote(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

std::string format_value(const KeySpec& k, const Value& v) {
  auto with_unit = [&](double x) {
    if (k.unit.empty()) return Reader::format_number(x);
    return "\"" + format_quantity(x, k.unit) + "\"";
  };
  return std::visit(
      [&](const auto& x) -> std::string {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, double>) {
          return with_unit(x);
        } else if constexpr (std::is_same_v<T, long long>) {
          return std::to_string(x);
        } else if constexpr (std::is_same_v<T, bool>) {
          return x ? "true" : "false";
        } else if constexpr (std::is_same_v<T, std::string>) {
          return toml_quote(x);
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
          std::string s = "[";
          for (std::size_t i = 0; i < x.size(); ++i) s += (i ? ", " : "") + with_unit(x[i]);
          return s + "]";
        } else {
          std::string s = "[";
          for (std::size_t i = 0; i < x.size(); ++i) s += (i ? ", " : "") + toml_quote(x[i]);
          return s + "]";
        }
      },
      v);
}

}  // namespace

std::string to_case_toml(const Scene& scene) {
  std::string out = "# The parameters actually used (every key, defaults resolved).\n";
  std::string section;
  for (const auto& k : key_table()) {
    const std::string sec = k.key.substr(0, k.key.find('.'));
    if ((sec == "membrane" && !scene.membrane) || (sec == "study" && !scene.study) ||
        (sec == "cell_layout" && !scene.cell_layout) || (sec == "contact" && !scene.membrane))
      continue;
    if (sec != section) {
      out += "\n[" + sec + "]\n";
      section = sec;
    }
    // A given throat height replaces the radii (they are derived from it); a
    // straight channel has no stenosis keys.
    if (scene.channel.throat_height && k.key.starts_with("geometry.r")) continue;
    if (scene.channel.shape == ChannelShape::straight &&
        (k.key.starts_with("geometry.r") || k.key == "geometry.l2" || k.key == "geometry.l3" ||
         k.key == "geometry.l4" || k.key == "geometry.throat_height")) {
      continue;
    }
    // A layout's keys of the other arrangement have no meaning, and the reader refuses them.
    if (sec == "cell_layout") {
      const auto& skip = layout_keys_without_meaning(scene.cell_layout->arrangement);
      if (std::find(skip.begin(), skip.end(), k.key) != skip.end()) continue;
    }
    const auto v = k.get(scene);
    const std::string leaf = k.key.substr(k.key.find('.') + 1);
    if (!v) continue;  // optional and absent (derived)
    out += leaf + " = " + format_value(k, *v) + "\n";
  }
  // Every cell complete: reading it back needs nothing of [membrane].
  for (const MembraneSpec& cell : scene.cells) {
    out += "\n[[cells]]\n";
    Scene one;
    one.membrane = cell;
    for (const auto& k : key_table()) {
      if (!k.key.starts_with("membrane.")) continue;
      if (const auto v = k.get(one)) out += k.key.substr(9) + " = " + format_value(k, *v) + "\n";
    }
  }
  return out;
}

std::vector<NumericKey> numeric_keys() {
  std::vector<NumericKey> out;
  for (const auto& k : key_table()) {
    if (k.type != ValueType::quantity && k.type != ValueType::number && k.type != ValueType::integer) continue;
    out.push_back({k.key, k.type == ValueType::integer, k.min, k.max, k.min_exclusive});
  }
  return out;
}

std::string case_reference_markdown() {
  Scene defaults;
  defaults.membrane.emplace();
  std::string out =
      "# Case-file reference\n\n"
      "Generated by `rbcflow keys` from the table the case reader checks against\n"
      "(`cases/src/reader.cpp`); a test fails when this file and the table differ.\n\n"
      "A case file is TOML. Quantities are strings with a unit (`radius = \"2.8 um\"`,\n"
      "`end = \"0.85 ms\"`); a bare number is SI. Any key can be overridden on the\n"
      "command line with `--set section.key=value`. A `[membrane]` section (even an\n"
      "empty one) puts a cell in the scene; without it the scene is fluid only.\n";
  std::string section;
  for (const auto& k : key_table()) {
    const std::string sec = k.key.substr(0, k.key.find('.'));
    if (sec != section) {
      out += "\n## [" + sec + "]\n\n| key | type / unit | default | meaning |\n|---|---|---|---|\n";
      section = sec;
    }
    std::string type;
    switch (k.type) {
      case ValueType::quantity:
        type = "quantity, " + k.unit;
        break;
      case ValueType::number:
        type = "number";
        break;
      case ValueType::integer:
        type = "integer";
        break;
      case ValueType::boolean:
        type = "boolean";
        break;
      case ValueType::text:
        type = "string";
        break;
      case ValueType::choice:
        type = "one of";
        for (const auto& c : k.choices) type += " `" + c + "`";
        break;
      case ValueType::quantity_list:
        type = "list of quantities, " + k.unit;
        break;
      case ValueType::value_list:
        type = "list";
        break;
    }
    std::string def = "—";
    if (k.required) {
      def = "**required**";
    } else if (const auto v = k.get(defaults); v) {
      def = "`" + format_value(k, *v) + "`";
      if (def == "`[]`" || def == "`\"\"`") def = "—";
    }
    std::string range;
    if (k.min) range += std::string(k.min_exclusive ? " > " : " ≥ ") + Reader::format_number(*k.min);
    if (k.max) range += std::string(range.empty() ? " " : ",") + " ≤ " + Reader::format_number(*k.max);
    if (!range.empty()) range = " (SI value" + range + ")";
    out += "| `" + k.key.substr(k.key.find('.') + 1) + "` | " + type + " | " + def + " | " + k.meaning + range + " |\n";
  }
  out +=
      "\n## [[cells]]\n\n"
      "Several cells, one `[[cells]]` table each, in the order of their index (0, 1, ...; the `cell`\n"
      "column of `cells.csv`). A cell takes `x0` (required), `y0` (default 0) and any `[membrane]` key,\n"
      "which overrides the `[membrane]` value for that cell alone (a stiff cell: `kb = \"5e-9 J/m\"`).\n"
      "`--set cells[1].kb=5e-9` changes a cell's key from the command line, and `study.parameter`\n"
      "may name such a key. Give either `[[cells]]` or `[cell_layout]`, not both; without either, a\n"
      "`[membrane]` section is one cell. Cells that overlap, or come nearer than `contact.range` to\n"
      "each other or to a wall, are refused before the run (exit 2).\n";
  return out;
}

}  // namespace rbc::cases
