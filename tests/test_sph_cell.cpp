// The red blood cell in SPH: conservation, rest, transport in a straight
// channel, and a passage into a stenosis on a reduced case.
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/kernel.hpp>
#include <rbc/sph/simulation.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <sstream>
#include <string>

namespace rbc::sph {
namespace {

constexpr double kSe = 0.55 * 3.14159265358979323846 * 2.8e-6 * 2.8e-6;  // s_e
constexpr double kPerimeter = 88 * 0.2e-6;                               // N l0

TEST(SphCell, ParticlesAreLaidOutAroundTheMembrane) {
  // The source's coupling: the nodes are particles of the fluid (the immersed
  // default leaves the lattice whole, SphCell.ImmersedMarkersMoveWithTheFluidAroundThem).
  const auto s = cases::read_case_text(
      "[time]\nend = \"0.01 ms\"\n[sph]\nmembrane_coupling = \"particles\"\n[membrane]\n", "cell");
  const Simulation sim(s);
  ASSERT_NE(sim.cell(), nullptr);
  const auto& p = sim.particles();
  int membrane = 0, cytoplasm = 0;
  double closest = 1.0;
  const auto& nodes = sim.cell()->positions();
  for (int i = 0; i < sim.moving_count(); ++i) {
    if (p.kind[i] == Kind::membrane) {
      ++membrane;
      continue;
    }
    if (p.kind[i] == Kind::cytoplasm) ++cytoplasm;
    for (Eigen::Index k = 0; k < nodes.cols(); ++k)
      closest = std::min(closest, std::hypot(p.x[i] - nodes(0, k), p.y[i] - nodes(1, k)));
  }
  EXPECT_EQ(membrane, 88);
  // Cytoplasm fills the cell: its particles' lattice volume is the cell area
  // less the half-spacing band along the membrane (perimeter × dx/2), to 10 %.
  const double dx = 0.2e-6;
  EXPECT_NEAR(cytoplasm * dx * dx, kSe - kPerimeter * 0.5 * dx * 0.5, 0.1 * kSe);
  EXPECT_GE(closest, 0.5 * dx * 0.999);  // no fluid particle overlaps a membrane node
  EXPECT_FALSE(sim.check().has_value());
}

// Two cells half a period apart in a channel of length 2L are one cell in a
// channel of length L, repeated: the same lattice, the same forces, so each
// of the two follows the single cell (to the round-off of summing in
// another order). The cells meet only through the fluid here.
TEST(SphCell, TwoCellsHalfAPeriodApartFollowTheSingleCellOfHalfThePeriod) {
  const std::string common =
      "[driving]\npressure_gradient = \"1e7 Pa/m\"\n[time]\nend = \"0.02 ms\"\n[sph]\nthreads = 1\nsound_speed = \"5 "
      "m/s\"\n";
  const auto one = cases::read_case_text(
      "[geometry]\nshape = \"straight\"\nlength = \"12 um\"\n" + common + "[membrane]\nx0 = \"5 um\"\n", "one");
  const auto two = cases::read_case_text("[geometry]\nshape = \"straight\"\nlength = \"24 um\"\n" + common +
                                             "[[cells]]\nx0 = \"5 um\"\n[[cells]]\nx0 = \"17 um\"\n",
                                         "two");
  Simulation a(one), b(two);
  ASSERT_EQ(b.cells().size(), 2u);
  EXPECT_EQ(b.moving_count(), 2 * a.moving_count());
  a.advance_to(0.02e-3);
  b.advance_to(0.02e-3);
  EXPECT_FALSE(b.check().has_value());
  const CellDiagnostics d1 = a.cells()[0].diagnostics(a.particles(), a.channel());
  for (int c = 0; c < 2; ++c) {
    const CellDiagnostics d = b.cells()[c].diagnostics(b.particles(), b.channel());
    EXPECT_GT(d.di, 1.05 * 0.2817);  // it did deform
    EXPECT_NEAR(d.di, d1.di, 1e-9 * d1.di) << "cell " << c;
    EXPECT_NEAR(d.u_cell, d1.u_cell, 1e-9 * d1.u_cell) << "cell " << c;
    EXPECT_NEAR(d.centroid.x(), d1.centroid.x() + 12e-6 * c, 1e-6 * 0.2e-6) << "cell " << c;
    EXPECT_NEAR(d.area, d1.area, 1e-9 * d1.area) << "cell " << c;
  }
}

// One cell on the axis of a straight 20 um channel, run to `end`.
std::string straight_cell_case(const std::string& end) {
  return "[geometry]\nshape = \"straight\"\nlength = \"20 um\"\n[time]\nend = \"" + end +
         "\"\n[membrane]\nx0 = \"10 um\"\n";
}

// The cell's dynamics for both time integrations (sph.time_integration).
class CellScheme : public ::testing::TestWithParam<const char*> {
 protected:
  [[nodiscard]] std::string sph() const { return std::string("[sph]\ntime_integration = \"") + GetParam() + "\"\n"; }
};
INSTANTIATE_TEST_SUITE_P(Sph, CellScheme, ::testing::Values("explicit", "implicit"));

TEST_P(CellScheme, CellAtRestInFluidAtRestKeepsItsShape) {
  const auto s = cases::read_case_text(
      "[time]\nend = \"0.02 ms\"\n[driving]\npressure_gradient = 0\n[membrane]\n" + sph(), "rest");
  Simulation sim(s);
  const membrane::Nodes x0 = sim.cell()->positions();
  sim.advance_to(0.02e-3);
  const membrane::Nodes& x1 = sim.cell()->positions();
  // The rest shape is converged to max|F| < 1e-9 K_l/l0 and the fluid starts
  // exactly at ρ0, so nothing should move: bound 1 nm (0.5 % of l0).
  EXPECT_LT((x1 - x0).colwise().norm().maxCoeff(), 1e-9);
  EXPECT_LT((membrane::centroid(x1) - membrane::centroid(x0)).norm(), 1e-10);
  EXPECT_FALSE(sim.check().has_value());
}

TEST_P(CellScheme, InAStraightChannelTheCellMovesBetweenMeanAndPeakSpeedOnTheAxis) {
  const auto s = cases::read_case_text(straight_cell_case("0.06 ms") + sph(), "straight");
  Simulation sim(s);
  sim.advance_to(0.06e-3);
  const auto c = sim.cell_diagnostics().value();
  const auto f = sim.diagnostics();
  std::printf(
      "%s: %ld steps, u_cell %.5g, u_mean %.5g, u_max %.5g m/s, centroid y %.3g um, area %.5f, perimeter %.5f\n",
      GetParam(), sim.steps(), c.u_cell, f.u_mean, f.u_max, c.centroid.y() * 1e6, c.area / kSe,
      c.perimeter / kPerimeter);
  EXPECT_GT(c.u_cell, f.u_mean);
  EXPECT_LT(c.u_cell, f.u_max);
  // Symmetric flow keeps a symmetric cell on the axis: 1 % of a spacing.
  EXPECT_LT(std::abs(c.centroid.y()), 0.002e-6);
  EXPECT_NEAR(c.area / kSe, 1.0, 0.02);
  EXPECT_NEAR(c.perimeter / kPerimeter, 1.0, 0.01);
  EXPECT_FALSE(sim.check().has_value());
}

// The two time integrations are two discretisations in time of one SPH
// model, so as the step shrinks they must approach one answer. The explicit
// scheme converges at first order in its step: Richardson's extrapolation of
// its default step (the viscous bound) and half of it (2 667 and 5 334 steps
// to 0.03 ms) estimates its Δt → 0 limit; the implicit scheme at
// cfl_advective 0.0625 (~200 steps) is within 0.06 % of it in u_cell and
// 0.03 % in DI. Without δ-SPH in the implicit pressure equation (before
// 2026-12-17) it was 0.16 % below that limit in u_cell and 0.33 % in DI (by
// 0.06 ms 0.35 % in u_cell): the schemes had different limits
// (docs/BENCHMARKS.md 14).
TEST(CellSchemes, BothTimeIntegrationsApproachOneLimitAsTheStepShrinks) {
  auto run = [](const std::string& sph) {
    Simulation sim(cases::read_case_text(straight_cell_case("0.03 ms") + "[sph]\n" + sph, "straight"));
    sim.advance_to(0.03e-3);
    EXPECT_FALSE(sim.check().has_value());
    return sim.cell_diagnostics().value();
  };
  const CellDiagnostics e1 = run("time_integration = \"explicit\"\n");
  const CellDiagnostics e2 = run("time_integration = \"explicit\"\ncfl_viscous = 0.0625\n");
  // One model in both: the explicit scheme's coupling and shifting (the
  // implicit scheme's own defaults are the immersed markers and shifting at u_ref).
  const CellDiagnostics im = run(
      "time_integration = \"implicit\"\ncfl_advective = 0.0625\nmembrane_coupling = \"particles\"\nshifting_speed = "
      "\"local\"\n");
  const double u_limit = 2.0 * e2.u_cell - e1.u_cell, di_limit = 2.0 * e2.di - e1.di;
  std::printf("explicit dt, dt/2: u_cell %.6f %.6f DI %.6f %.6f; limit %.6f %.6f; implicit %.6f %.6f\n", e1.u_cell,
              e2.u_cell, e1.di, e2.di, u_limit, di_limit, im.u_cell, im.di);
  // The explicit scheme's own step error: u_cell moves by 0.5 % from dt to
  // dt/2; the bound below is under half the gap the schemes had.
  EXPECT_GT(e2.u_cell, e1.u_cell);
  EXPECT_NEAR(im.u_cell / u_limit, 1.0, 1e-3);
  EXPECT_NEAR(im.di / di_limit, 1.0, 1e-3);
}

TEST_P(CellScheme, IntoTheStenosisAreaAndPerimeterAreConservedAndNothingCrosses) {
  // Reduced study B geometry (35 um), the cell starting 4.5 um before the
  // stenosis, 0.2 ms: it enters the converging part and deforms.
  const auto s = cases::read_case(std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um.toml",
                                  {"membrane.x0=10 um", "time.end=0.2 ms", "output.shape_times=[]",
                                   std::string("sph.time_integration=") + GetParam()});
  Simulation sim(s);
  double worst_area = 0.0, worst_perimeter = 0.0, di_max = 0.0;
  for (int k = 1; k <= 40; ++k) {
    sim.advance_to(k * 5e-6);
    const auto bad = sim.check();
    ASSERT_FALSE(bad.has_value()) << bad->message();
    const auto c = sim.cell_diagnostics().value();
    worst_area = std::max(worst_area, std::abs(c.area / kSe - 1.0));
    worst_perimeter = std::max(worst_perimeter, std::abs(c.perimeter / kPerimeter - 1.0));
    di_max = std::max(di_max, c.di);
    EXPECT_GT(c.gap, 0.0);
  }
  // The bounds: area within 2 % of s_e, perimeter within 1 %.
  EXPECT_LT(worst_area, 0.02);
  EXPECT_LT(worst_perimeter, 0.01);
  const auto c = sim.cell_diagnostics().value();
  std::printf("%s: %ld steps, area error %.3g, perimeter error %.3g, DI max %.4f, centroid x %.4g um\n", GetParam(),
              sim.steps(), worst_area, worst_perimeter, di_max, c.centroid.x() * 1e6);
  EXPECT_GT(c.centroid.x(), 14.5e-6) << "the cell should have reached the stenosis";
  EXPECT_GT(di_max, 0.5) << "the cell should have deformed from its rest DI of 0.28";
}

// sph.membrane_coupling = "immersed" (docs/BENCHMARKS.md 17 parts 6, 7): the
// nodes are massless markers in an uncut fluid, moving with the Shepard mean
// of the fluid around them (a constraint the velocity solve eliminates). In
// the straight channel's cell at 0.02 ms, the markers' slip against that mean
// is what remains of the weights taken at the step's start (measured RMS
// 4.2e-5 of the fluid mean's RMS speed, against the free nodes' 5.3 %; bounds
// 1e-4 and a factor 100; with the earlier tie of strength 100 it was 0.77 %),
// the lattice is the channel's without the cell, and the cell keeps its area
// (measured -3.5e-5).
TEST(SphCell, ImmersedMarkersMoveWithTheFluidAroundThem) {
  const std::string base = straight_cell_case("0.02 ms") + "[sph]\nthreads = 1\n";
  auto slip = [](const Simulation& sim) {  // RMS |v_k − ū_k| over RMS |ū_k|
    const ParticleArrays& p = sim.particles();
    const double support = sim.numbers().support, length = 20e-6;
    const CubicSpline2D kernel(sim.numbers().h);
    double s2 = 0.0, u2 = 0.0;
    for (int k = 0; k < sim.moving_count(); ++k) {
      if (p.kind[k] != Kind::membrane) continue;
      double sw = 0.0, ux = 0.0, uy = 0.0;
      for (int j = 0; j < sim.moving_count(); ++j) {
        if (p.kind[j] == Kind::membrane) continue;
        double rx = std::remainder(p.x[k] - p.x[j], length);
        const double r = std::hypot(rx, p.y[k] - p.y[j]);
        if (r >= support) continue;
        const double w = kernel.w(r) / p.rho[j];
        sw += w;
        ux += w * p.vx[j];
        uy += w * p.vy[j];
      }
      ux /= sw;
      uy /= sw;
      s2 += (p.vx[k] - ux) * (p.vx[k] - ux) + (p.vy[k] - uy) * (p.vy[k] - uy);
      u2 += ux * ux + uy * uy;
    }
    return std::sqrt(s2 / u2);
  };
  Simulation immersed(cases::read_case_text(base + "membrane_coupling = \"immersed\"\n", "immersed"));
  Simulation free_nodes(cases::read_case_text(base + "membrane_coupling = \"particles\"\n", "free"));
  immersed.advance_to(0.02e-3);
  free_nodes.advance_to(0.02e-3);
  ASSERT_FALSE(immersed.check().has_value()) << immersed.check()->message();
  const double s_imm = slip(immersed), s_free = slip(free_nodes);
  const CellDiagnostics d = immersed.cell_diagnostics().value();
  std::printf("slip RMS / fluid mean RMS: immersed %.3g, free nodes %.3g; area error %.2g; DI %.4f (free %.4f)\n",
              s_imm, s_free, d.area / kSe - 1.0, d.di, free_nodes.cell_diagnostics()->di);
  EXPECT_LT(s_imm, 1e-4);
  EXPECT_GT(s_free, 100.0 * s_imm);
  EXPECT_LT(std::abs(d.area / kSe - 1.0), 1e-3);
  // The fluid is the whole lattice: the channel's particles without the cell, and the 88 markers.
  const Simulation empty(cases::read_case_text(
      "[geometry]\nshape = \"straight\"\nlength = \"20 um\"\n[time]\nend = \"0.02 ms\"\n", "empty"));
  EXPECT_EQ(immersed.moving_count(), empty.moving_count() + 88);
  EXPECT_LT(free_nodes.moving_count(), empty.moving_count() + 88) << "free nodes take lattice points' places";
}

// The combined stress grid's coarse cell (docs/STABILITY.md), by the explicit
// scheme: at dx = 0.4 um, twice the membrane's node spacing, a healthy cell at G = 2e6 Pa/m (the
// default c0 then 2.65 m/s) sees its cytoplasm density grow from 0.1 % to 5 %
// in 0.03 ms while still at its rest shape. The stop says that refining the
// spacing is a cure, and refining to what it names does complete.
std::optional<cases::Failure> coarse_cell(double spacing_um, double* t_stop, const char* scheme = "explicit") {
  std::ostringstream t;
  t << "[geometry]\nshape = \"stenosis\"\nlength = \"35 um\"\nheight_inlet = \"9.8 um\"\n"
    << "height_outlet = \"9.8 um\"\nl1 = \"4.9 um\"\nl2 = \"9.6 um\"\nl3 = \"0.6 um\"\nl4 = \"9.7 um\"\n"
    << "throat_height = \"9 um\"\n[driving]\npressure_gradient = \"2e6 Pa/m\"\n[membrane]\nx0 = \"9.5 um\"\n"
    << "[time]\nend = \"0.05 ms\"\n[sph]\nthreads = 1\nspacing = \"" << spacing_um << " um\"\n"
    << "time_integration = \"" << scheme << "\"\n";
  Simulation sim(cases::read_case_text(t.str(), "coarse"));
  for (int k = 1; k <= 50; ++k) {
    sim.advance_to(k * 1e-6);
    if (auto f = sim.check()) {
      *t_stop = sim.time();
      return f;
    }
  }
  *t_stop = sim.time();
  return std::nullopt;
}

TEST(SphCell, ACoarseCytoplasmWhoseDensityGrowsIsToldToRefine) {
  double t = 0.0;
  const auto stop = coarse_cell(0.4, &t);
  ASSERT_TRUE(stop.has_value()) << "the coarse cell ran to " << t;
  std::printf("dx 0.4 um: stopped at %.4g ms: %s\n", t * 1e3, stop->message().c_str());
  EXPECT_NE(stop->what.find("weakly compressible"), std::string::npos);
  EXPECT_NE(stop->what.find("refine sph.spacing to 0.25 um or less"), std::string::npos);
  const auto refined = coarse_cell(0.25, &t);
  EXPECT_FALSE(refined.has_value()) << refined->message();
  std::printf("dx 0.25 um: ran to %.4g ms\n", t * 1e3);
  // The implicit scheme (the default) holds the same coarse cell: its
  // pressure is solved with the velocity, so the cytoplasm is not compressed.
  const auto implicit = coarse_cell(0.4, &t, "implicit");
  EXPECT_FALSE(implicit.has_value()) << implicit->message();
  EXPECT_NEAR(t, 0.05e-3, 1e-12);
}

// The stress suite's stiff cell (K_b = 5e-8 J/m, docs/STABILITY.md "Markers
// next to a wall") jams in study B's throat and squeezes the plasma film
// towards nothing. Two things keep its immersed markers out of the wall:
// their mean takes the walls' no-slip ghost velocities, as the fluid's
// operators do (without them, at dx 0.3 um: stopped at 0.14 ms, step 293,
// "membrane particle inside the wall"), and a marker closer than dx to a wall
// particle feels the wall repulsion a membrane particle feels (without it the
// plugged cell still crept into the wall: stopped at 0.19 ms, step 391).
// Measured with both: the cell stops at x = 17.76 um, film 0.122 um from
// 0.2 ms on, 811 steps to 0.4 ms. Run to 0.3 ms, past the old stop.
TEST(SphCell, AJammedStiffCellsMarkersStayOffTheWall) {
  const auto s = cases::read_case(
      std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um.toml",
      {"membrane.x0=14 um", "membrane.kb=5e-8", "time.end=0.3 ms", "output.shape_times=[]", "sph.spacing=0.3 um",
       "sph.threads=1", "sph.time_integration=implicit", "sph.membrane_coupling=immersed"});
  Simulation sim(s);
  double gap = 1.0, late_gap = 1.0, worst_area = 0.0, x_200 = 0.0, x_end = 0.0;
  for (int k = 1; k <= 120; ++k) {
    sim.advance_to(k * 2.5e-6);
    const auto bad = sim.check();
    ASSERT_FALSE(bad.has_value()) << bad->message();
    const auto c = sim.cell_diagnostics().value();
    gap = std::min(gap, c.gap);
    if (k > 80) late_gap = std::min(late_gap, c.gap);
    worst_area = std::max(worst_area, std::abs(c.area / kSe - 1.0));
    if (k == 80) x_200 = c.centroid.x();
    x_end = c.centroid.x();
  }
  std::printf(
      "jammed stiff cell, dx 0.3 um: %ld steps, smallest film %.4g um (%.4g um after 0.2 ms), area error %.3g, "
      "centroid x %.4g um at 0.2 ms, %.4g um at 0.3 ms\n",
      sim.steps(), gap * 1e6, late_gap * 1e6, worst_area, x_200 * 1e6, x_end * 1e6);
  EXPECT_LT(gap, 0.15e-6) << "the case should squeeze the film into the repulsion's range (the jam it tests)";
  EXPECT_GT(late_gap, 0.1e-6) << "the wall repulsion holds the markers off the wall (0.122 um measured)";
  EXPECT_LT(std::abs(x_end - x_200), 0.02e-6) << "the plugged cell stays where it stopped";
  EXPECT_LT(worst_area, 0.01);
}

}  // namespace
}  // namespace rbc::sph
