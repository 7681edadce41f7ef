// What a scene needs, estimated before anything is built: the counts against
// what the solver builds, and every numeric key of the case file at its
// extremes answering at once (no allocation, no hang, no NaN).
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/cases/resources.hpp>
#include <rbc/sph/numbers.hpp>
#include <rbc/sph/setup.hpp>
#ifdef RBC_HAVE_IB
#include <rbc/ib/estimate.hpp>
#endif

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace rbc {
namespace {

std::string source_text(const std::string& rel) {
  std::ifstream in(std::string(RBC_SOURCE_DIR) + "/" + rel);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Estimate, ParticleCountsMatchTheBuiltLattice) {
  for (const char* name :
       {"cases/stenosis_45um.toml", "cases/stenosis_35um.toml", "cases/compare_ci.toml", "cases/poiseuille.toml"}) {
    const cases::Scene s = cases::read_case(std::string(RBC_SOURCE_DIR) + "/" + name);
    const cases::ChannelGeometry g(s.channel);
    const sph::SphNumbers n = sph::sph_numbers(s);
    const sph::ChannelLattice lat = sph::fill_channel(g, s.sph.spacing, n.support);
    const sph::LatticeCount c = sph::count_channel(g, s.sph.spacing, n.support);
    std::printf("%-28s fluid %zu built, %.0f counted; wall %zu built, %.0f counted\n", name, lat.fluid.size(), c.fluid,
                lat.wall.size(), c.wall);
    if (!g.is_stenosed()) {
      EXPECT_EQ(c.fluid, static_cast<double>(lat.fluid.size())) << name << ": exact in a straight channel";
      EXPECT_EQ(c.wall, static_cast<double>(lat.wall.size())) << name;
    } else {
      EXPECT_NEAR(c.fluid / static_cast<double>(lat.fluid.size()), 1.0, 0.01) << name;
      EXPECT_NEAR(c.wall / static_cast<double>(lat.wall.size()), 1.0, 0.02) << name;
    }
  }
}

TEST(Estimate, SphNeedsScaleWithTheSpacingAndTheScheme) {
  const std::string text = source_text("cases/stenosis_45um.toml");
  const cases::Estimate coarse =
      sph::estimate(cases::read_case_text(text, "a.toml", {"sph.time_integration=explicit"}));
  const cases::Estimate fine =
      sph::estimate(cases::read_case_text(text, "a.toml", {"sph.time_integration=explicit", "sph.spacing=0.1 um"}));
  const cases::Estimate implicit = sph::estimate(cases::read_case_text(text, "a.toml"));  // the default
  EXPECT_NEAR(fine.unknowns / coarse.unknowns, 4.0, 0.1) << "four times the particles at half the spacing";
  EXPECT_NEAR(fine.steps / coarse.steps, 4.0, 0.1) << "the viscous bound goes as h^2";
  EXPECT_GT(fine.bytes, coarse.bytes);
  EXPECT_GT(implicit.bytes, coarse.bytes) << "the implicit matrices";
  EXPECT_LT(implicit.steps, coarse.steps / 10) << "the flow-limited step";
  // Study A explicit was measured at 179 MB resident and 304.9 s, implicit in
  // 2 392 steps and 46-49 s (BENCHMARKS 14).
  EXPECT_NEAR(coarse.bytes / 0x1p20, 179.0, 30.0);
  EXPECT_NEAR(coarse.step_seconds, 304.9, 0.3 * 304.9);
  EXPECT_NEAR(implicit.steps, 2392.0, 0.1 * 2392.0);
  EXPECT_NEAR(implicit.step_seconds, 48.0, 0.3 * 48.0);
}

// Every numeric key at the ends of its range (or at 1e-30 / 1e30 in SI where
// it has none): the reader refuses it, or the estimate answers in a fraction
// of a second with numbers that are not NaN. The slowest answer is printed.
TEST(Estimate, EveryNumericKeyAtItsExtremesAnswersAtOnce) {
  const std::string text = source_text("cases/stenosis_45um.toml");
  const cases::Budget budget{12.0 * 0x1p30, "12 GiB (the test's)"};
  int accepted = 0, refused = 0, over_budget = 0;
  double slowest = 0.0;
  std::string slowest_what;
  for (const cases::NumericKey& k : cases::numeric_keys()) {
    std::vector<double> values;
    if (k.min) {
      values.push_back(k.min_exclusive ? (*k.min == 0.0 ? 1e-30 : *k.min * (1 + 1e-12)) : *k.min);
    } else {
      values.push_back(k.integer ? -2147483648.0 : -1e30);
    }
    values.push_back(k.max ? *k.max : (k.integer ? 2147483647.0 : 1e30));
    for (const double v : values) {
      char setting[160];
      std::snprintf(setting, sizeof setting, k.integer ? "%s=%.0f" : "%s=%.17g", k.key.c_str(), v);
      const auto t0 = std::chrono::steady_clock::now();
      try {
        const cases::Scene s = cases::read_case_text(text, "extreme.toml", {setting});
        cases::require_relaxable(s);
        ++accepted;
        std::vector<cases::Estimate> estimates{sph::estimate(s)};
#ifdef RBC_HAVE_IB
        try {
          estimates.push_back(ib::estimate(s));
        } catch (const cases::CaseError&) {
          // a scene the IB reference does not model
        }
#endif
        for (const cases::Estimate& e : estimates) {
          EXPECT_FALSE(std::isnan(e.bytes) || std::isnan(e.steps) || std::isnan(e.unknowns) ||
                       std::isnan(e.step_seconds))
              << setting << " (" << e.method << ")";
          EXPECT_GE(e.bytes, 0.0) << setting;
          try {
            cases::require_within_budget(s, e, budget);
          } catch (const cases::CaseError& err) {
            ++over_budget;
            EXPECT_NE(std::string(err.what()).find("beyond the memory budget"), std::string::npos) << err.what();
          }
        }
      } catch (const cases::CaseError&) {
        ++refused;
      }
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (dt > slowest) {
        slowest = dt;
        slowest_what = setting;
      }
      EXPECT_LT(dt, 0.5) << setting << " took " << dt << " s to read and estimate";
    }
  }
  std::printf("extremes: %d refused by the reader, %d accepted (%d estimates beyond 12 GiB); slowest %.3f s (%s)\n",
              refused, accepted, over_budget, slowest, slowest_what.c_str());
  EXPECT_GT(refused, 10);
  EXPECT_GT(accepted, 10);
}

}  // namespace
}  // namespace rbc
