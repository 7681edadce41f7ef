// The IB reference: steady Poiseuille (exact for Taylor–Hood), convergence
// order on a manufactured Stokes solution, and a deformed cell relaxing in
// fluid at rest (rest shape recovered, area drift measured).
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/ib/estimate.hpp>
#include <rbc/ib/mesh.hpp>
#include <rbc/ib/solver.hpp>
#include <rbc/membrane/metrics.hpp>

#include <deal.II/base/mpi.h>
#include <deal.II/fe/mapping_q.h>
#include <deal.II/grid/grid_tools.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>

namespace rbc::ib {
namespace {

cases::Scene straight(double length_um, double height_um, const std::string& extra) {
  char buf[512];
  std::snprintf(
      buf, sizeof buf,
      "[geometry]\nshape = \"straight\"\nlength = \"%g um\"\nheight_inlet = \"%g um\"\nheight_outlet = \"%g um\"\n"
      "[time]\nend = \"1 ms\"\n",
      length_um, height_um, height_um);
  return cases::read_case_text(std::string(buf) + extra, "test.toml");
}

TEST(IbStokes, SteadyPoiseuilleIsExact) {
  // A step of 10 s is the steady Stokes problem (ρ/Δt is 1e-12 of μ/h²).
  const cases::Scene s = straight(2.45, 9.8, "[ib]\ntime_step = \"1e4 ms\"\ncells_across = 4\nrefinement = 1\n");
  Solver solver(s, MPI_COMM_WORLD);
  ASSERT_FALSE(solver.step().has_value());
  ASSERT_FALSE(solver.step().has_value());
  const double g = s.driving.pressure_gradient, mu = s.fluid.viscosity, half = 4.9e-6;
  EXPECT_NEAR(solver.probe_velocity({1.0e-6, 0.0}).x(), 0.12005, 1e-9 * 0.12005);
  double worst = 0.0;
  for (int k = 0; k <= 20; ++k) {
    const double y = -half + 2 * half * k / 20.0;
    const double exact = g / (2 * mu) * (half * half - y * y);
    const Eigen::Vector2d u = solver.probe_velocity({0.7e-6, y});
    worst = std::max({worst, std::abs(u.x() - exact), std::abs(u.y())});
  }
  EXPECT_LT(worst, 1e-9 * 0.12005) << "Q2 holds the parabola exactly";
  EXPECT_LT(solver.velocity_error_l2([&](const Eigen::Vector2d& q) {
    return Eigen::Vector2d(g / (2 * mu) * (half * half - q.y() * q.y()), 0.0);
  }),
            1e-9 * 0.12005 * std::sqrt(2.45e-6 * 9.8e-6));
}

TEST(IbStokes, PressureInletAndOutletGiveThePoiseuilleOfTheSameGradient) {
  // Not periodic: traction P_I = G L on the inlet, 0 on the outlet.
  const cases::Scene s =
      straight(9.8, 9.8, "[ib]\ndriving = \"pressure\"\ntime_step = \"1e4 ms\"\ncells_across = 4\nrefinement = 1\n");
  Solver solver(s, MPI_COMM_WORLD);
  ASSERT_FALSE(solver.step().has_value());
  ASSERT_FALSE(solver.step().has_value());
  const double g = s.driving.pressure_gradient, mu = s.fluid.viscosity, half = 4.9e-6;
  double worst = 0.0;
  for (const double x : {0.0, 2.0e-6, 4.9e-6, 9.8e-6}) {
    for (int k = 0; k <= 10; ++k) {
      const double y = -half + 2 * half * k / 10.0;
      const Eigen::Vector2d u = solver.probe_velocity({std::min(x, 9.8e-6 * (1 - 1e-12)), y});
      worst = std::max({worst, std::abs(u.x() - g / (2 * mu) * (half * half - y * y)), std::abs(u.y())});
    }
  }
  EXPECT_LT(worst, 1e-8 * 0.12005) << "inlet to outlet, the parabola of G = P_I / L";
}

// u = A sin(kx) 4y(y² − a²), v = −A k cos(kx)(y² − a²)² (divergence-free, zero on
// the walls y = ±a, periodic in x), p = B cos(kx) y; f = −μΔu + ∇p.
TEST(IbStokes, ManufacturedSolutionConvergesAtOrderThree) {
  const double a = 4.9e-6, len = 9.8e-6, k = 2 * std::numbers::pi / len, amp = 1e15, mu = 1e-3, b = amp * mu * 1e-12;
  auto exact = [&](const Eigen::Vector2d& q) {
    const double x = q.x(), y = q.y(), h = y * y - a * a;
    return Eigen::Vector2d(amp * std::sin(k * x) * 4 * y * h, -amp * k * std::cos(k * x) * h * h);
  };
  auto force = [&](const Eigen::Vector2d& q) {
    const double x = q.x(), y = q.y();
    const double gy = 4 * y * y * y - 4 * a * a * y, gyy = 24 * y;
    const double hy = std::pow(y * y - a * a, 2), hyy = 12 * y * y - 4 * a * a;
    const double fx = -mu * amp * std::sin(k * x) * (-k * k * gy + gyy) - b * k * std::sin(k * x) * y;
    const double fy = mu * amp * k * std::cos(k * x) * (-k * k * hy + hyy) + b * std::cos(k * x);
    return Eigen::Vector2d(fx, fy);
  };
  std::vector<double> err;
  for (int r = 0; r <= 2; ++r) {
    const cases::Scene s = straight(
        9.8, 9.8,
        "[ib]\ntime_step = \"1e4 ms\"\nconvection = false\ncells_across = 2\nrefinement = " + std::to_string(r) + "\n");
    Solver solver(s, MPI_COMM_WORLD);
    solver.set_body_force(force);
    ASSERT_FALSE(solver.step().has_value());
    ASSERT_FALSE(solver.step().has_value());
    err.push_back(solver.velocity_error_l2(exact));
  }
  for (std::size_t i = 1; i < err.size(); ++i) {
    const double rate = std::log2(err[i - 1] / err[i]);
    std::printf("refinement %zu: L2 velocity error %.4g, rate %.3f\n", i, err[i], rate);
    EXPECT_GT(rate, 2.8) << "Q2 velocity converges at order 3 in L2";
  }
}

TEST(IbCell, DeformedCellRelaxesToTheRestShapeInFluidAtRest) {
  // A 20 × 20 um periodic box with the fluid at rest; K_b = 5e-9 relaxes in ~0.1 ms.
  const cases::Scene s =
      straight(20, 20,
               "[driving]\npressure_gradient = \"0 Pa/m\"\n[membrane]\nkb = \"5e-9 J/m\"\nx0 = \"10 um\"\n"
               "[ib]\ntime_step = \"2e-3 ms\"\ncells_across = 16\nrefinement = 1\n");
  Solver solver(s, MPI_COMM_WORLD);
  const membrane::Nodes rest = *solver.cell();
  const double di_rest = membrane::deformation_index(rest);
  // Stretch along x and squeeze along y by the same factor (area kept).
  const Eigen::Vector2d c = membrane::centroid(rest);
  membrane::Nodes x = rest;
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    x(0, i) = c.x() + 1.1 * (rest(0, i) - c.x());
    x(1, i) = c.y() + (rest(1, i) - c.y()) / 1.1;
  }
  solver.set_cell(x);
  const double a0 = membrane::area(rest);
  const double di0 = membrane::deformation_index(x);
  double drift = 0.0;
  for (int n = 0; n < 150; ++n) {
    const auto bad = solver.step();
    ASSERT_FALSE(bad.has_value()) << bad->message();
    drift = std::max(drift, std::abs(membrane::area(*solver.cell()) / a0 - 1.0));
  }
  const double di = membrane::deformation_index(*solver.cell());
  std::printf("DI rest %.4f, deformed %.4f, after 0.3 ms %.4f; largest area drift %.3g %%\n", di_rest, di0, di,
              100 * drift);
  EXPECT_LT(std::abs(di - di_rest), 0.05 * std::abs(di0 - di_rest)) << "95 % of the deformation relaxed";
  // Finite-element IB leaks: the pressure jump across a tense membrane is
  // smeared over a cell by the continuous Q1 pressure, so fluid crosses it.
  // Measured here: 0.70 % at the largest (the stretched start is the worst
  // case; study A, near rest tension, drifts 0.009 %). Bound: 1 %.
  EXPECT_LT(drift, 1e-2) << "area drift (IB leakage)";
}

// No membrane node in the wall (MODEL.md 3): the exact wall decides, not the
// mesh, whose boundary only approximates the stenosis's arcs. A plugged stiff
// cell with the refined band had a node 17 pm beyond the wall and ran on
// (docs/STABILITY.md, "The plugged cell's tilt"); now every step checks the
// nodes it would move and the nodes it starts from. Here study B's cell, in a
// shallow stenosis where it fits (throat 9 um), is moved onto the entry's
// second arc and up until one node is 20 pm beyond the wall. (On this coarse
// mesh the node is also outside the mesh, which the old solver reported as
// "left the fluid domain"; the band's run is the case the mesh missed.)
TEST(IbCell, AMembraneNodeInTheWallIsCaughtAndTheStateKept) {
  const cases::Scene s = cases::read_case(std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um_throat.toml",
                                          {"geometry.throat_height=9 um"});
  Solver solver(s, MPI_COMM_WORLD);
  const cases::ChannelGeometry& channel = solver.channel();
  membrane::Nodes x = *solver.cell();
  const Eigen::Vector2d c = membrane::centroid(x);
  x.row(0).array() += 18.3e-6 - c.x();  // the entry transition runs from 14.5 to 19.6 um, its second arc from 17.05
  Eigen::Index top = 0;
  double over = -1.0;
  for (Eigen::Index k = 0; k < x.cols(); ++k) {
    const double o = x(1, k) - channel.half_height(x(0, k));
    if (o > over) {
      over = o;
      top = k;
    }
  }
  x.row(1).array() += 2e-11 - over;
  solver.set_cell(x);
  const auto bad = solver.step();
  ASSERT_TRUE(bad.has_value()) << "a node 20 pm beyond the wall was not caught";
  std::printf("%s\n", bad->message().c_str());
  EXPECT_NE(bad->what.find("membrane node " + std::to_string(top) + " is "), std::string::npos) << bad->what;
  EXPECT_NE(bad->what.find(" um inside the wall"), std::string::npos) << bad->what;
  EXPECT_EQ(solver.steps(), 0);
  EXPECT_DOUBLE_EQ((*solver.cell())(1, top), x(1, top)) << "the state before the step is kept";
}

TEST(IbCell, TheWallContactKeepsAStiffCellsFilmOpenAndItPassesTheThroat) {
  // K_b = 1.5e-8 J/m at the nominal throat, the blockage trend's cell at the
  // threshold (docs/STABILITY.md): without a wall force its film closes to
  // ~0.02 um and it sticks in the throat; the contact holds the film open.
  auto run = [](bool contact, const std::string& strength = "") {
    std::vector<std::string> o{"membrane.kb=1.5e-8 J/m", "geometry.throat_height=5.72 um", "time.end=0.3 ms",
                               std::string("ib.wall_contact=") + (contact ? "true" : "false")};
    if (!strength.empty()) o.push_back("ib.wall_contact_strength=" + strength);
    const cases::Scene s = cases::read_case(std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um_throat.toml", o);
    Solver solver(s, MPI_COMM_WORLD);
    double gap = 1.0;
    while (solver.time() < 0.3e-3 - 1e-12) {
      const auto bad = solver.step();
      EXPECT_FALSE(bad.has_value()) << bad->message();
      if (bad) break;
      const membrane::Nodes& x = *solver.cell();
      for (Eigen::Index k = 0; k < x.cols(); ++k) gap = std::min(gap, solver.channel().signed_distance(x.col(k)));
    }
    return std::pair{membrane::centroid(*solver.cell()).x(), gap};
  };
  const auto [x_on, gap_on] = run(true);
  const auto [x_off, gap_off] = run(false);
  const auto [x_strong, gap_strong] = run(true, "2e-3 N/m");  // the walls' own strength, 4x the cells'
  std::printf(
      "with the contact: x %.3f um, smallest film %.4f um; without: x %.3f um, film %.4f um; "
      "the walls at 2e-3 N/m: x %.3f um, film %.4f um\n",
      x_on * 1e6, gap_on * 1e6, x_off * 1e6, gap_off * 1e6, x_strong * 1e6, gap_strong * 1e6);
  EXPECT_GT(gap_on, 0.05e-6) << "the contact holds the film open";
  EXPECT_LT(gap_off, 0.025e-6) << "without it the film closes";
  EXPECT_GT(x_on, 23.0e-6) << "and the cell gets through the throat (its middle at 19.9 um)";
  EXPECT_LT(x_off, 22.0e-6) << "where it sticks without";
  EXPECT_GT(gap_strong, 1.3 * gap_on) << "ib.wall_contact_strength is the walls' force: 4x it opens the film wider";
  EXPECT_GT(x_strong, x_on) << "and the cell, held further off the walls, moves faster";
}

TEST(IbCell, RefinedBandFollowsTheCellAndMatchesTheUniformMesh) {
  // Study A's cell in the reduced stenosed channel, 40 us: uniform refinement 2
  // against refinement 1 plus one level in a band around the membrane.
  auto scene = [](const std::vector<std::string>& ib) {
    std::vector<std::string> o{"time.end=0.04 ms", "output.shape_times=[0]", "output.profile_time=0.04 ms"};
    o.insert(o.end(), ib.begin(), ib.end());
    return cases::read_case(std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml", o);
  };
  Solver uniform(scene({"ib.refinement=2", "ib.membrane_refinement=0"}), MPI_COMM_WORLD);
  Solver band(scene({"ib.refinement=1", "ib.membrane_refinement=1"}), MPI_COMM_WORLD);
  for (int n = 0; n < 40; ++n) {
    ASSERT_FALSE(uniform.step().has_value());
    ASSERT_FALSE(band.step().has_value());
  }
  const double di_u = membrane::deformation_index(*uniform.cell());
  const double di_b = membrane::deformation_index(*band.cell());
  std::printf("DI after 40 us: uniform %.5f (%llu unknowns), band %.5f (%llu unknowns, %d refits)\n", di_u,
              uniform.numbers().dofs, di_b, band.numbers().dofs, band.adaptations());
  EXPECT_GT(di_u, 0.35) << "the cell deforms";
  EXPECT_LT(std::abs(di_u - di_b), 2e-3 * di_u);
  EXPECT_LT(static_cast<double>(band.numbers().dofs), 0.6 * static_cast<double>(uniform.numbers().dofs))
      << "the band saves unknowns (more so in the 45 um channel: 4 176 against 10 811)";
  EXPECT_GE(band.adaptations(), 1) << "the band was re-fitted as the cell moved";
}

// Two cells half a 24 um period apart are the single cell of a 12 um period
// repeated: the same elements side by side (with the refined band around
// both), so each follows it to the round-off of another factorisation's order.
// The cells meet only through the fluid; each area term is its own rank-one
// update (Woodbury), the single cell's Sherman–Morrison.
TEST(IbCell, TwoCellsHalfAPeriodApartFollowTheSingleCellOfHalfThePeriod) {
  const std::string ib =
      "[driving]\npressure_gradient = \"1e7 Pa/m\"\n[ib]\ncells_across = 4\nrefinement = 1\n"
      "membrane_refinement = 1\ntime_step = \"1e-3 ms\"\n";
  const cases::Scene one = straight(12, 9.8, ib + "[membrane]\nx0 = \"5 um\"\n");
  const cases::Scene two = straight(24, 9.8, ib + "[[cells]]\nx0 = \"5 um\"\n[[cells]]\nx0 = \"17 um\"\n");
  Solver a(one, MPI_COMM_WORLD), b(two, MPI_COMM_WORLD);
  ASSERT_EQ(b.cells().size(), 2u);
  EXPECT_EQ(b.numbers().cells, 2 * a.numbers().cells);
  for (int n = 0; n < 20; ++n) {
    ASSERT_FALSE(a.step().has_value());
    ASSERT_FALSE(b.step().has_value());
  }
  const double di = membrane::deformation_index(*a.cell());
  const Eigen::Vector2d c1 = membrane::centroid(*a.cell());
  EXPECT_GT(di, 1.05 * 0.2817) << "the cell deforms";
  for (int c = 0; c < 2; ++c) {
    const membrane::Nodes& x = *b.cells()[static_cast<std::size_t>(c)];
    EXPECT_NEAR(membrane::deformation_index(x), di, 1e-9 * di) << "cell " << c;
    EXPECT_NEAR(membrane::centroid(x).x(), c1.x() + 12e-6 * c, 1e-15) << "cell " << c;
    EXPECT_NEAR(membrane::area(x), membrane::area(*a.cell()), 1e-9 * membrane::area(x)) << "cell " << c;
    EXPECT_NEAR(b.cell_velocities()[static_cast<std::size_t>(c)], a.cell_velocities()[0],
                1e-9 * a.cell_velocities()[0]);
  }
}

TEST(IbEstimate, FormulaCountsBoundTheBuiltMesh) {
  // ib::estimate counts without building; here against the meshes built. With
  // no band the count is that of the uniform mesh; with a band the estimate is
  // the band's peak in the throat (cells shrunk by h3/h1), so it lies above
  // the start's count, by less than the squeeze h1/h3 = 1.71 of study A.
  for (const char* ib : {"ib.refinement=1", "ib.refinement=2", "ib.refinement=3"}) {
    for (const char* band : {"ib.membrane_refinement=0", "ib.membrane_refinement=1", "ib.membrane_refinement=2"}) {
      const cases::Scene s = cases::read_case(std::string(RBC_SOURCE_DIR) + "/cases/stenosis_45um.toml", {ib, band});
      const cases::Estimate e = estimate(s);
      const Solver solver(s, MPI_COMM_WORLD);
      const double built = static_cast<double>(solver.numbers().dofs);
      std::printf("%s %s: %.0f unknowns built at the start, %.0f estimated\n", ib, band, built, e.unknowns);
      if (s.ib.membrane_refinement == 0) {
        EXPECT_NEAR(e.unknowns / built, 1.0, 0.05) << ib << " " << band;
      } else {
        EXPECT_GT(e.unknowns, built) << ib << " " << band;
        EXPECT_LT(e.unknowns, 1.71 * built) << ib << " " << band;
      }
    }
  }
}

TEST(IbEstimate, WallClearanceIsHalfTheBuiltMeshsSmallestCell) {
  // `rbcflow check` and the run place cells with ib::wall_clearance, half of
  // smallest_cell_diameter, counted from the mesh's map: here against deal.II's
  // minimal_cell_diameter of the meshes built, for every case file's channel,
  // an even and an odd number of cells across, and three refinements.
  int compared = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(RBC_SOURCE_DIR) + "/cases")) {
    if (entry.path().extension() != ".toml") continue;
    for (const char* across : {"ib.cells_across=3", "ib.cells_across=4"}) {
      for (const char* refine : {"ib.refinement=0", "ib.refinement=1", "ib.refinement=2"}) {
        const cases::Scene s = cases::read_case(entry.path().string(), {across, refine});
        const cases::ChannelGeometry g(s.channel);
        dealii::parallel::distributed::Triangulation<2> tria(MPI_COMM_WORLD);
        make_channel_mesh(tria, g, s.ib.cells_across, s.ib.refinement, false);
        const dealii::MappingQ<2> mapping(static_cast<unsigned>(s.ib.degree));
        const double built = dealii::GridTools::minimal_cell_diameter(tria, mapping);
        EXPECT_NEAR(smallest_cell_diameter(s) / built, 1.0, 1e-12) << entry.path() << " " << across << " " << refine;
        EXPECT_DOUBLE_EQ(wall_clearance(s), 0.5 * smallest_cell_diameter(s));
        ++compared;
      }
    }
  }
  std::printf("%d meshes compared\n", compared);
  EXPECT_GE(compared, 6 * 10);  // the cases folder holds a dozen channels
}

}  // namespace
}  // namespace rbc::ib

int main(int argc, char** argv) {
  dealii::Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
