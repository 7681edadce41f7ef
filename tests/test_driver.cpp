// The run driver (rbc/run/driver.hpp) with a fake method: output schedule,
// checkpoints, resume, signals and failures, in milliseconds and without a
// solver. The fake's "cell" is a ring that moves along x at constant speed;
// its time advances by a fixed step, or lands on the target as SPH does.

#include <rbc/cases/reader.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/record.hpp>
#include <rbc/run/contract.hpp>
#include <rbc/run/driver.hpp>
#include <rbc/run/outputs.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <csignal>
#include <fstream>
#include <numbers>

namespace {

using namespace rbc;
namespace fs = std::filesystem;

constexpr const char* kCase = R"(
[case]
name = "fake"
[time]
end = "0.1 ms"
sample_interval = "0.01 ms"
field_interval = "0.025 ms"
[output]
shape_times = ["0 ms", "0.05 ms", "0.1 ms"]
profile_time = "0.06 ms"
checkpoint_interval = "0.03 ms"
plots = false
[membrane]
x0 = "20 um"
)";

cases::Scene scene() { return cases::read_case_text(kCase, "<driver test>"); }

class FakeMethod final : public run::Method {
 public:
  struct Options {
    double step = 1e-6;       // fixed step (s); 0: land on every target
    double fail_at = -1.0;    // fail at the first step at or after this time
    double signal_at = -1.0;  // raise SIGTERM at the first step at or after this time
    double resolution = 0.0;  // Method::resolution() (0: none)
    double film_span = 1.0;   // Method::film_span()
  };
  FakeMethod(const cases::Scene& s, Options o) : channel_(s.channel), o_(o) {
    ring_.resize(2, 16);
    for (int k = 0; k < 16; ++k) {
      const double a = 2 * std::numbers::pi * k / 16;
      ring_.col(k) << s.membrane->x0 + 2e-6 * std::cos(a), 2e-6 * std::sin(a);
    }
  }
  std::string_view name() const override { return "fake"; }
  std::string_view checkpoint_format() const override { return "rbcflow-fake-checkpoint"; }
  double checkpoint_version() const override { return 1.0; }
  double setup_seconds() const override { return 0.0; }
  const cases::ChannelGeometry& channel() const override { return channel_; }
  double time() const override { return t_; }
  long steps() const override { return steps_; }
  std::optional<cases::Failure> advance(double target) override {
    const double dt = o_.step > 0 ? o_.step : target - t_;
    t_ += dt;
    ++steps_;
    ring_.row(0).array() += kSpeed * dt;
    ++advances;
    if (o_.signal_at >= 0 && t_ >= o_.signal_at && !signalled_) {
      signalled_ = true;
      std::raise(SIGTERM);
    }
    if (o_.fail_at >= 0 && t_ >= o_.fail_at) return cases::Failure{"fake blow-up", t_, steps_, 7, {1e-6, 2e-6}};
    return std::nullopt;
  }
  void keep_last_good() override { good_ = {t_, steps_, ring_}; }
  void revert_to_last_good() override {
    ++reverts;
    if (good_) std::tie(t_, steps_, ring_) = *good_;
  }
  std::vector<std::string> extra_columns() const override { return {"fake_extra"}; }
  run::FlowSample sample() const override { return {o_.step, 0.1, 0.05, 1e-12, {static_cast<double>(steps_)}}; }
  const membrane::Nodes* cell() const override { return &ring_; }
  double cell_velocity() const override { return kSpeed; }
  Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const override { return {q.y(), 0.0}; }
  void open_fields(const fs::path&, const io::Record* resumed) override {
    fields = resumed ? static_cast<int>(resumed->scalar("fake_fields")) : 0;
  }
  void write_fields() override {
    ++fields;
    field_times.push_back(t_);
  }
  void write_fields_once(const fs::path& dir, const std::string& name) override {
    std::ofstream(dir / (name + ".fake")) << t_ << "\n";
  }
  void save(io::Record& r) const override {
    r.scalars["fake_time"] = t_;
    r.scalars["fake_steps"] = static_cast<double>(steps_);
    r.scalars["fake_fields"] = fields;
    r.reals["fake_ring"] = io::flatten(ring_);
  }
  void restore(const io::Record& r) override {
    t_ = r.scalar("fake_time");
    steps_ = static_cast<long>(r.scalar("fake_steps"));
    ring_ = io::unflatten(r.real("fake_ring"));
  }
  double resolution() const override { return o_.resolution; }
  std::string resolution_key() const override { return "fake.resolution"; }
  double film_span() const override { return o_.film_span; }
  long long unknowns() const override { return 16; }
  double unknown_steps() const override { return 16.0 * static_cast<double>(steps_); }
  std::string progress_detail(double, long) const override { return {}; }
  void summarise(nlohmann::json& j, const run::FlowSample&, const run::LoopStats&) const override { j["fake"] = true; }

  static constexpr double kSpeed = 0.05;  // m/s
  int advances = 0, reverts = 0, fields = 0;
  std::vector<double> field_times;

 private:
  cases::ChannelGeometry channel_;
  Options o_;
  double t_ = 0.0;
  long steps_ = 0;
  membrane::Nodes ring_;
  bool signalled_ = false;
  std::optional<std::tuple<double, long, membrane::Nodes>> good_;
};

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rbc_driver_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

nlohmann::json summary(const fs::path& d) { return nlohmann::json::parse(std::ifstream(d / run::contract::summary)); }

run::RunOptions options(const fs::path& d, bool resume = false) {
  run::RunOptions o;
  o.out = d;
  o.progress = false;
  o.resume = resume;
  return o;
}

TEST(Driver, WritesEveryOutputAtItsTimeWithAFixedStep) {
  const cases::Scene s = scene();
  FakeMethod m(s, {});
  const fs::path d = fresh_dir("schedule");
  const run::RunResult r = run::drive(m, s, options(d));
  EXPECT_EQ(r.status, run::Status::completed);
  EXPECT_EQ(r.steps, 100);
  const io::CsvTable ts = io::read_csv(d / run::contract::timeseries);
  ASSERT_EQ(ts.rows.size(), 11u);  // t = 0, 0.01, ..., 0.1 ms
  const auto t = ts.column("t_s");
  for (std::size_t k = 0; k < t.size(); ++k) EXPECT_NEAR(t[k], 1e-5 * static_cast<double>(k), 1e-15);
  // The method's extra column and the cell's columns follow the common ones.
  EXPECT_EQ(ts.columns[5], "fake_extra");
  EXPECT_NEAR(ts.column("fake_extra").back(), 100.0, 1e-12);
  EXPECT_NEAR(ts.column("u_cell_mps").back(), FakeMethod::kSpeed, 1e-15);
  const auto cx = ts.column("centroid_x_m");
  EXPECT_NEAR(cx.back() - cx.front(), FakeMethod::kSpeed * 1e-4, 1e-12);
  // Fields at 0, 0.025, 0.05, 0.075, 0.1 ms; shapes at the three shape times.
  EXPECT_EQ(m.fields, 5);
  ASSERT_EQ(m.field_times.size(), 5u);
  EXPECT_NEAR(m.field_times[2], 5e-5, 1e-15);
  const io::CsvTable shapes = io::read_csv(d / run::contract::shapes);
  EXPECT_EQ(shapes.rows.size(), 3u * 16u);
  // The profile at 0.06 ms, once: two lines of 101 points through the cell.
  EXPECT_EQ(io::read_csv(d / run::contract::profile).rows.size(), 202u);
  const nlohmann::json j = summary(d);
  EXPECT_EQ(j["status"], "completed");
  EXPECT_EQ(j["method"], "fake");
  EXPECT_EQ(j["fake"], true);
  EXPECT_NEAR(j["t_end_s"].get<double>(), 1e-4, 1e-15);
  EXPECT_TRUE(fs::exists(d / "checkpoint.h5"));
  EXPECT_TRUE(fs::exists(d / run::contract::case_used));
  fs::remove_all(d);
}

TEST(Driver, AMethodThatLandsOnTargetsIsAdvancedOncePerOutputTime) {
  const cases::Scene s = scene();
  FakeMethod m(s, {.step = 0.0});
  const fs::path d = fresh_dir("targets");
  ASSERT_EQ(run::drive(m, s, options(d)).status, run::Status::completed);
  // The distinct output times after 0: samples every 0.01 ms (10) and the
  // fields at 0.025 and 0.075 ms; the other fields, the shapes and the profile
  // (0.06 ms) fall on sample times.
  EXPECT_EQ(m.advances, 12);
  EXPECT_EQ(io::read_csv(d / run::contract::timeseries).rows.size(), 11u);
  fs::remove_all(d);
}

TEST(Driver, ASignalStopsAfterACheckpointAndTheResumedRunEqualsTheUninterruptedOne) {
  const cases::Scene s = scene();
  const fs::path whole = fresh_dir("whole"), split = fresh_dir("split");
  {
    FakeMethod m(s, {});
    ASSERT_EQ(run::drive(m, s, options(whole)).status, run::Status::completed);
  }
  {
    FakeMethod m(s, {.signal_at = 4.15e-5});
    const run::RunResult r = run::drive(m, s, options(split));
    EXPECT_EQ(r.status, run::Status::interrupted);
    EXPECT_EQ(r.signal, SIGTERM);
    EXPECT_NE(r.message.find("resume with: rbcflow run --resume"), std::string::npos) << r.message;
    EXPECT_EQ(summary(split)["status"], "interrupted");
    // Stopped at the step the signal came in, before the end.
    EXPECT_NEAR(summary(split)["t_end_s"].get<double>(), 4.2e-5, 1e-12);
  }
  {
    FakeMethod m(s, {});
    const run::RunResult r = run::drive(m, s, options(split, true));
    EXPECT_EQ(r.status, run::Status::completed);
    EXPECT_EQ(m.fields, 5);  // the count carried over by the checkpoint, then the rest
  }
  const io::CsvTable a = io::read_csv(whole / run::contract::timeseries);
  const io::CsvTable b = io::read_csv(split / run::contract::timeseries);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t k = 0; k < a.rows.size(); ++k) {
    for (std::size_t c = 0; c < a.columns.size(); ++c) {
      EXPECT_DOUBLE_EQ(a.rows[k][c], b.rows[k][c]) << a.columns[c] << " row " << k;
    }
  }
  EXPECT_EQ(io::read_csv(whole / run::contract::shapes).rows.size(),
            io::read_csv(split / run::contract::shapes).rows.size());
  EXPECT_TRUE(summary(split)["resumed"].get<bool>());
  fs::remove_all(whole);
  fs::remove_all(split);
}

TEST(Driver, AResumeRefusesACheckpointOfAnotherCase) {
  const cases::Scene s = scene();
  const fs::path d = fresh_dir("other");
  {
    FakeMethod m(s, {.signal_at = 2e-5});
    ASSERT_EQ(run::drive(m, s, options(d)).status, run::Status::interrupted);
  }
  const cases::Scene other = cases::read_case_text(kCase, "<other>", {"membrane.kb=1e-9"});
  FakeMethod m(other, {});
  EXPECT_THROW((void)run::drive(m, other, options(d, true)), std::runtime_error);
  fs::remove_all(d);
}

TEST(Driver, AFailureKeepsTheLastGoodStateAndSaysWhatWhereWhen) {
  const cases::Scene s = scene();
  FakeMethod m(s, {.fail_at = 3.35e-5});
  const fs::path d = fresh_dir("failure");
  const run::RunResult r = run::drive(m, s, options(d));
  EXPECT_EQ(r.status, run::Status::unstable);
  EXPECT_NE(r.message.find("fake blow-up at particle 7, position (1, 2) um"), std::string::npos) << r.message;
  EXPECT_EQ(m.reverts, 1);
  // The last good state is the last sample before the failure (0.03 ms), as
  // fields and as a checkpoint; the summary describes the failed state.
  std::ifstream last(d / "last_good.fake");
  double t_good = 0.0;
  last >> t_good;
  EXPECT_NEAR(t_good, 3e-5, 1e-15);
  const io::Record good = io::read_record(d / "last_good_checkpoint.h5");
  EXPECT_NEAR(good.scalar("fake_time"), 3e-5, 1e-15);
  const nlohmann::json j = summary(d);
  EXPECT_EQ(j["status"], "unstable");
  EXPECT_NEAR(j["t_end_s"].get<double>(), 3.4e-5, 1e-12);
  EXPECT_EQ(io::read_csv(d / run::contract::timeseries).rows.size(), 4u);  // 0 .. 0.03 ms
  EXPECT_FALSE(fs::exists(d / run::contract::profile));                    // due at 0.06 ms, never reached
  fs::remove_all(d);
}

// The film warning: the fake ring (radius 2 um on the axis of the 9.8 um
// channel) keeps a 2.9 um gap to the walls. At resolution 2 um with two
// lengths per film (SPH's rule) it holds fewer than two points across and is
// said to be unresolved, with the resolution that would resolve it; at 1 um it
// is resolved and nothing is said. A warning, not a stop.
TEST(Driver, AFilmWithFewerThanTwoPointsAcrossIsWarnedAbout) {
  const cases::Scene s = scene();
  for (const double resolution : {2e-6, 1e-6}) {
    const fs::path d = fresh_dir("film" + std::to_string(static_cast<int>(resolution * 1e6)));
    FakeMethod m(s, {.resolution = resolution, .film_span = 2.0});
    ASSERT_EQ(run::drive(m, s, options(d)).status, run::Status::completed);
    const nlohmann::json j = summary(d);
    if (resolution > 1.5e-6) {
      ASSERT_TRUE(j.contains("warnings"));
      ASSERT_EQ(j["warnings"].size(), 1u);
      const std::string w = j["warnings"][0];
      std::printf("%s\n", w.c_str());
      EXPECT_NE(w.find("thinner than the 4 um that hold two fake points across (fake.resolution = 2 um)"),
                std::string::npos);
      const double gap_um = std::stod(w.substr(w.find("thinned to ") + 11));
      EXPECT_GT(gap_um, 2.0);
      EXPECT_LT(gap_um, 4.0);
      char want[64];
      std::snprintf(want, sizeof want, "needs fake.resolution <= %.2g um", gap_um / 2);
      EXPECT_NE(w.find(want), std::string::npos) << want;
    } else {
      EXPECT_FALSE(j.contains("warnings")) << j["warnings"].dump();
    }
    fs::remove_all(d);
  }
}

}  // namespace

namespace rbc::run {
namespace {

// The cell-free layer (docs/CELLS.md): in every 0.5 um bin holding membrane,
// wall to outermost membrane point, averaged over those bins.
TEST(Ensemble, TheCellFreeLayerIsTheMeanWallDistanceOfTheOutermostMembrane) {
  const cases::Scene s = cases::read_case_text(
      "[geometry]\nshape = \"straight\"\nlength = \"20 um\"\nheight_inlet = \"10 um\"\nheight_outlet = \"10 um\"\n"
      "[time]\nend = \"0.1 ms\"\n",
      "cfl.toml");
  const cases::ChannelGeometry g(s.channel);
  // Two flat "cells": rectangles spanning whole bins, one near each wall.
  auto rect = [](double x0, double x1, double y0, double y1) {
    membrane::Nodes r(2, 4);
    r << x0, x1, x1, x0, y0, y0, y1, y1;
    return r;
  };
  const membrane::Nodes a = rect(2.0e-6, 3.0e-6, 1.0e-6, 3.5e-6);  // top at 3.5: 1.5 um from the upper wall
  const membrane::Nodes b = rect(10.1e-6, 10.4e-6, -4.0e-6, 0.0);  // bottom at -4: 1 um from the lower wall
  const auto [top, bottom] = cell_free_layer({&a, &b}, g);
  // a's nodes fill bins 4 and 6 (x = 2, 3 um), b's bin 20: tops 3.5, 3.5, 0; bottoms 1, 1, -4.
  EXPECT_NEAR(top, ((5 - 3.5) * 2 + 5.0) / 3 * 1e-6, 1e-15);
  EXPECT_NEAR(bottom, ((5 + 1.0) * 2 + 1.0) / 3 * 1e-6, 1e-15);
  // Through the periodic end: x = 20 um + 2 um is the same as 2 um.
  membrane::Nodes c = a;
  c.row(0).array() += 20e-6;
  const auto [top2, bottom2] = cell_free_layer({&c, &b}, g);
  EXPECT_NEAR(top2, top, 1e-15);
  EXPECT_NEAR(bottom2, bottom, 1e-15);
  EXPECT_TRUE(std::isnan(cell_free_layer({}, g).first));
}

}  // namespace
}  // namespace rbc::run
