// Several cells: the [[cells]] and [cell_layout] input, their placement, and
// the membrane–membrane contact law of shared_membrane (issue #13).
#include <rbc/cases/cell.hpp>
#include <rbc/cases/channel.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/contact.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/membrane/rest_shape.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

namespace rbc {
namespace {

using cases::CaseError;
using membrane::Nodes;

const std::string kStudyA = std::string(RBC_SOURCE_DIR) + "/cases/stenosis_45um.toml";

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Study A's case without its single cell's position, plus `extra`.
std::string study_a_with(const std::string& extra) {
  std::string text = read_file(kStudyA);
  for (const char* line : {"x0 = \"4.9 um\"         # centroid at t = 0\n", "y0 = \"0 um\"\n"}) {
    const auto at = text.find(line);
    EXPECT_NE(at, std::string::npos) << line;
    if (at != std::string::npos) text.erase(at, std::string(line).size());
  }
  return text + extra;
}

CaseError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)cases::read_case_text(text, "cells.toml", overrides);
  } catch (const CaseError& e) {
    return e;
  }
  ADD_FAILURE() << "no error";
  return CaseError("", 0, "", "");
}

CaseError placement_error_of(const std::string& text) {
  const cases::Scene s = cases::read_case_text(text, "cells.toml");
  try {
    (void)cases::place_cells(s, cases::ChannelGeometry(s.channel), 0.2e-6);
  } catch (const CaseError& e) {
    return e;
  }
  ADD_FAILURE() << "no placement error";
  return CaseError("", 0, "", "");
}

// ---- the contact law ----------------------------------------------------------

// Two rings of 40 nodes, radius 1 um, `gap` apart along x, b turned a little.
std::pair<Nodes, Nodes> two_rings(double gap) {
  Nodes a = membrane::circle(40, 1e-6, {0.0, 0.0});
  Nodes b = membrane::circle(40, 1e-6, {2e-6 + gap, 0.13e-6}, 0.05);
  return {a, b};
}

double contact_energy(const Nodes& a, const Nodes& b, const membrane::ContactLaw& law, double period = 0.0) {
  return membrane::add_contact_forces({&a, &b}, period, law, {}).energy;
}

TEST(Contact, ForceIsMinusTheGradientOfTheEnergyAndConservesMomentum) {
  const membrane::ContactLaw law{0.2e-6, 5e-4};
  auto [a, b] = two_rings(0.08e-6);
  Nodes fa = Nodes::Zero(2, a.cols()), fb = Nodes::Zero(2, b.cols());
  const membrane::ContactStats s = membrane::add_contact_forces({&a, &b}, 0.0, law, {&fa, &fb});
  ASSERT_GT(s.contacts, 2);
  EXPECT_NEAR(s.min_distance, 0.08e-6, 0.01e-6);
  // Central differences of the energy, node by node, both rings.
  const double eps = 1e-5 * law.range;
  double worst = 0.0, largest = 0.0;
  for (int ring = 0; ring < 2; ++ring) {
    Nodes& x = ring == 0 ? a : b;
    const Nodes& f = ring == 0 ? fa : fb;
    for (int i = 0; i < x.cols(); ++i) {
      for (int c = 0; c < 2; ++c) {
        const double keep = x(c, i);
        x(c, i) = keep + eps;
        const double ep = contact_energy(a, b, law);
        x(c, i) = keep - eps;
        const double em = contact_energy(a, b, law);
        x(c, i) = keep;
        worst = std::max(worst, std::abs(-(ep - em) / (2 * eps) - f(c, i)));
        largest = std::max(largest, std::abs(f(c, i)));
      }
    }
  }
  EXPECT_GT(largest, 0.0);
  EXPECT_LT(worst / largest, 1e-5);
  // Equal and opposite: no net force; the pair's torque vanishes too.
  const Eigen::Vector2d net = fa.rowwise().sum() + fb.rowwise().sum();
  EXPECT_LT(net.norm(), 1e-12 * largest);
  double torque = 0.0;
  for (int i = 0; i < a.cols(); ++i) torque += a(0, i) * fa(1, i) - a(1, i) * fa(0, i);
  for (int i = 0; i < b.cols(); ++i) torque += b(0, i) * fb(1, i) - b(1, i) * fb(0, i);
  EXPECT_LT(std::abs(torque), 1e-9 * largest * 1e-6);
  // Pushes apart: a to −x, b to +x.
  EXPECT_LT(fa.row(0).sum(), 0.0);
  EXPECT_GT(fb.row(0).sum(), 0.0);
}

// A ring against study A's entry arc, its nearest node `gap` from the wall.
Nodes ring_at_the_wall(const cases::ChannelGeometry& g, double gap) {
  Nodes a = membrane::circle(40, 1e-6, {27e-6, 0.0}, 0.05);
  double top = 1e300;
  for (int k = 0; k < a.cols(); ++k) top = std::min(top, g.signed_distance(a.col(k)));
  for (int it = 0; it < 60 && std::abs(top - gap) > 1e-13; ++it) {  // slide up the normal until the gap is met
    a.row(1).array() += top - gap;
    top = 1e300;
    for (int k = 0; k < a.cols(); ++k) top = std::min(top, g.signed_distance(a.col(k)));
  }
  return a;
}

TEST(Contact, AWallPushesNodesOffAsTheOtherRingWouldByTheEnergysGradient) {
  const cases::ChannelGeometry g(cases::ChannelParams{});
  const membrane::ContactLaw law{0.2e-6, 5e-4};
  const auto wall = [&g](const Eigen::Vector2d& p) {
    const cases::ChannelGeometry::WallFoot w = g.nearest_wall(p);
    return membrane::WallDistance{w.distance, w.normal};
  };
  Nodes x = ring_at_the_wall(g, 0.05e-6);
  Nodes f = Nodes::Zero(2, x.cols());
  const membrane::ContactStats s = membrane::add_wall_contact_forces(x, wall, law, f);
  ASSERT_GE(s.contacts, 3);
  EXPECT_EQ(s.ring_pairs, 0);
  EXPECT_NEAR(s.min_distance, 0.05e-6, 1e-12);
  const auto energy = [&](const Nodes& y) {
    Nodes unused = Nodes::Zero(2, y.cols());
    return membrane::add_wall_contact_forces(y, wall, law, unused).energy;
  };
  const double eps = 1e-5 * law.range;
  double worst = 0.0, largest = 0.0;
  int pushed = 0;
  for (int i = 0; i < x.cols(); ++i) {
    const cases::ChannelGeometry::WallFoot w = g.nearest_wall(x.col(i));
    if (w.distance >= law.range) {
      EXPECT_EQ(f.col(i).norm(), 0.0) << "node " << i << " is beyond the range";
    } else {
      EXPECT_GT(f.col(i).dot(w.normal), 0.0) << "node " << i << " is pushed into the fluid";
      EXPECT_NEAR(f.col(i).norm(), law.strength * std::pow(1.0 - w.distance / law.range, 2), 1e-12 * law.strength);
      ++pushed;
    }
    for (int c = 0; c < 2; ++c) {
      const double keep = x(c, i);
      x(c, i) = keep + eps;
      const double ep = energy(x);
      x(c, i) = keep - eps;
      const double em = energy(x);
      x(c, i) = keep;
      worst = std::max(worst, std::abs(-(ep - em) / (2 * eps) - f(c, i)));
    }
    largest = std::max(largest, f.col(i).norm());
  }
  EXPECT_EQ(pushed, s.contacts);
  EXPECT_GT(largest, 0.5 * law.strength);
  EXPECT_LT(worst / largest, 1e-5);
  // The force's energy: strength range/3 (1 - d/range)^3 summed, the same as the stats.
  Nodes far = ring_at_the_wall(g, 0.25e-6);
  Nodes ff = Nodes::Zero(2, far.cols());
  const membrane::ContactStats sf = membrane::add_wall_contact_forces(far, wall, law, ff);
  EXPECT_EQ(sf.contacts, 0);
  EXPECT_EQ(ff.norm(), 0.0);
  EXPECT_NEAR(sf.min_distance, 0.25e-6, 1e-12);
}

TEST(Contact, NothingBeyondTheRangeAndFarRingsAreNeverComparedNodeByNode) {
  const membrane::ContactLaw law{0.2e-6, 5e-4};
  auto [a, b] = two_rings(0.25e-6);  // beyond the range, boxes within it
  Nodes fa = Nodes::Zero(2, a.cols()), fb = Nodes::Zero(2, b.cols());
  membrane::ContactStats s = membrane::add_contact_forces({&a, &b}, 0.0, law, {&fa, &fb});
  EXPECT_EQ(s.contacts, 0);
  EXPECT_EQ(fa.norm() + fb.norm(), 0.0);
  auto [c, d] = two_rings(3e-6);  // far apart: the cell-level test rejects the pair
  s = membrane::add_contact_forces({&c, &d}, 0.0, law, {});
  EXPECT_EQ(s.ring_pairs, 0);
  EXPECT_LT(s.min_distance, 0.0);
}

TEST(Contact, ThePeriodicImageAcrossTheChannelEndIsFelt) {
  const membrane::ContactLaw law{0.2e-6, 5e-4};
  const double period = 10e-6;
  // b sits just past a's left side through the period: a at x = 1 um, b at 9 um + gap − 10 um.
  Nodes a = membrane::circle(40, 1e-6, {1e-6, 0.0});
  Nodes b = membrane::circle(40, 1e-6, {1e-6 - 2e-6 - 0.1e-6 + period, 0.0});
  const membrane::ContactStats s = membrane::add_contact_forces({&a, &b}, period, law, {});
  EXPECT_GT(s.contacts, 0);
  EXPECT_NEAR(s.min_distance, 0.1e-6, 0.01e-6);
  // And b many periods away (unwrapped coordinates) is the same.
  b.row(0).array() += 7 * period;
  EXPECT_NEAR(membrane::add_contact_forces({&a, &b}, period, law, {}).energy, s.energy, 1e-12 * s.energy);
}

// Two model cells pushed at each other (every node of one by +F along x,
// the other's by −F), with their own membrane forces, the contact and a
// drag, by velocity Verlet: they come to rest against each other, closer
// than the range but never crossing, and their momentum stays zero.
TEST(Contact, TwoCellsPushedTogetherStopShortOfCrossingAndConserveMomentum) {
  const membrane::ContactLaw law{0.2e-6, 5e-4};
  const membrane::Membrane mem({88, 5e-8, 5e-10, 1e-5, 0.2e-6, 0.55 * 3.14159265358979323846 * 2.8e-6 * 2.8e-6});
  const membrane::Nodes rest = membrane::relax_rest_shape(mem, 2.8e-6).nodes;
  Nodes xa = rest, xb = rest;
  xb.row(0).array() += 2.6e-6;                                      // the rest shape is 2.14 um long: 0.46 um apart
  const double mass = 1000.0 * 0.04e-12, drag = 2e-4, push = 2e-5;  // kg/m, N s/m^2, N/m per node
  Nodes va = Nodes::Zero(2, 88), vb = Nodes::Zero(2, 88);
  auto forces = [&](Nodes& fa, Nodes& fb) {
    (void)mem.forces(xa, fa);
    (void)mem.forces(xb, fb);
    fa.row(0).array() += push;
    fb.row(0).array() -= push;
    fa -= drag * va;
    fb -= drag * vb;
    return membrane::add_contact_forces({&xa, &xb}, 0.0, law, {&fa, &fb});
  };
  Nodes fa(2, 88), fb(2, 88);
  forces(fa, fb);
  const double dt = 2e-10;
  double closest = 1.0, momentum = 0.0;
  int touching = 0;
  for (int step = 0; step < 40000; ++step) {
    va += 0.5 * dt / mass * fa;
    vb += 0.5 * dt / mass * fb;
    xa += dt * va;
    xb += dt * vb;
    const membrane::ContactStats s = forces(fa, fb);
    va += 0.5 * dt / mass * fa;
    vb += 0.5 * dt / mass * fb;
    if (s.contacts > 0) ++touching;
    if (s.min_distance >= 0.0) closest = std::min(closest, s.min_distance);
    ASSERT_FALSE(membrane::ring_crossing(xa, xb).has_value()) << "step " << step;
    momentum = std::max(momentum, (va.rowwise().sum() + vb.rowwise().sum()).norm() * mass);
  }
  EXPECT_GT(touching, 1000);                           // they met
  EXPECT_GT(closest, 0.02e-6);                         // and stopped well short of touching
  EXPECT_LT(closest, law.range);                       // inside the range, held there by the contact
  EXPECT_LT(momentum, 1e-9 * push * 88 * dt * 40000);  // nothing but round-off against the total impulse
}

TEST(Contact, CrossingRingsAreFound) {
  Nodes a = membrane::circle(40, 1e-6, {0.0, 0.0});
  Nodes b = membrane::circle(40, 1e-6, {1.5e-6, 0.0});
  EXPECT_TRUE(membrane::ring_crossing(a, b).has_value());
  EXPECT_FALSE(membrane::ring_crossing(a, b, 3e-6).has_value());
  EXPECT_TRUE(membrane::ring_contains(a, 0.2e-6, 0.1e-6));
  EXPECT_FALSE(membrane::ring_contains(a, 1.2e-6, 0.0));
}

TEST(Contact, PeriodicImagesAreMeasuredAcrossTheChannelEnd) {
  // Two unit circles near the two ends of a 10 um period: 0.5 um apart through the end, 7.5 um inside it.
  const double period = 10e-6;
  Nodes a = membrane::circle(40, 1e-6, {1.0e-6, 0.0});
  Nodes b = membrane::circle(40, 1e-6, {8.5e-6, 0.0});
  const double through_end = membrane::ring_distance(a, b, -period);
  EXPECT_NEAR(through_end, 0.5e-6, 0.01e-6);
  EXPECT_EQ(membrane::periodic_ring_distance(a, b, period), through_end);
  EXPECT_EQ(membrane::periodic_ring_distance(a, b, 0.0), membrane::ring_distance(a, b));  // not periodic
  // An image further than `within` is not looked at: +inf.
  EXPECT_TRUE(std::isinf(membrane::periodic_ring_distance(a, b, period, 0.4e-6)));
  EXPECT_EQ(membrane::periodic_ring_distance(a, b, period, 0.6e-6), through_end);
  EXPECT_FALSE(membrane::periodic_ring_crossing(a, b, period).has_value());
  EXPECT_FALSE(membrane::periodic_rings_overlap(a, b, period));
  // Moved 1 um further right, b's image crosses a through the end; a small ring inside a overlaps without crossing.
  b.row(0).array() += 1e-6;
  EXPECT_TRUE(membrane::periodic_ring_crossing(a, b, period).has_value());
  EXPECT_TRUE(membrane::periodic_rings_overlap(a, b, period));
  EXPECT_FALSE(membrane::periodic_ring_crossing(a, b, 0.0).has_value());
  const Nodes inner = membrane::circle(20, 0.3e-6, {1.0e-6 + period, 0.1e-6});
  EXPECT_FALSE(membrane::periodic_ring_crossing(a, inner, period).has_value());
  EXPECT_TRUE(membrane::periodic_rings_overlap(a, inner, period));
  EXPECT_TRUE(membrane::periodic_rings_overlap(inner, a, period));
}

// ---- [[cells]] in the case file -------------------------------------------------

TEST(Cells, EachCellTakesTheMembraneValuesAndItsOwnKeys) {
  const cases::Scene s = cases::read_case_text(
      study_a_with("[[cells]]\nx0 = \"4.9 um\"\nkb = \"5e-9 J/m\"\n[[cells]]\nx0 = \"14 um\"\ny0 = \"0.2 um\"\n"),
      "two.toml");
  ASSERT_EQ(s.cells.size(), 2U);
  EXPECT_DOUBLE_EQ(s.cells[0].kb, 5e-9);
  EXPECT_DOUBLE_EQ(s.cells[1].kb, 5e-10);  // [membrane]'s
  EXPECT_DOUBLE_EQ(s.cells[0].x0, 4.9e-6);
  EXPECT_DOUBLE_EQ(s.cells[1].x0, 14e-6);
  EXPECT_DOUBLE_EQ(s.cells[0].y0, 0.0);
  EXPECT_DOUBLE_EQ(s.cells[1].y0, 0.2e-6);
  EXPECT_EQ(s.cells[1].nodes, 88);
  EXPECT_EQ(cases::cell_count(s), 2);
  // --set reaches one cell's key, and a study may vary it.
  const cases::Scene o = cases::read_case_text(study_a_with("[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\nx0 = \"14 um\"\n"),
                                               "two.toml", {"cells[1].kb=5e-9"});
  EXPECT_DOUBLE_EQ(o.cells[0].kb, 5e-10);
  EXPECT_DOUBLE_EQ(o.cells[1].kb, 5e-9);
  const cases::Scene st = cases::read_case_text(
      study_a_with("[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\nx0 = \"14 um\"\n[study]\nparameter = \"cells[0].kb\"\n"
                   "values = [\"5e-10\", \"5e-9\"]\n"),
      "two.toml");
  EXPECT_EQ(st.study->parameter, "cells[0].kb");
}

TEST(Cells, BadCellInputNamesTheCellAndTheKey) {
  const std::string two = "[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\nx0 = \"14 um\"\n";
  CaseError e = error_of(study_a_with("[[cells]]\nx0 = \"4.9 um\"\nkbb = 5e-9\n"));
  EXPECT_EQ(e.key(), "cells[0].kbb");
  EXPECT_NE(std::string(e.what()).find("did you mean 'membrane.kb'"), std::string::npos) << e.what();
  e = error_of(study_a_with("[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\ny0 = \"1 um\"\n"));
  EXPECT_NE(std::string(e.what()).find("cell 1 has no x0"), std::string::npos) << e.what();
  e = error_of(study_a_with("[[cells]]\nx0 = \"4.9 um\"\nkb = \"3 s\"\n"));
  EXPECT_EQ(e.key(), "cells[0].kb");
  e = error_of(study_a_with(two), {"cells[2].kb=5e-9"});
  EXPECT_EQ(e.key(), "cells[2].kb");
  EXPECT_NE(std::string(e.what()).find("has 2 [[cells]]"), std::string::npos) << e.what();
  e = error_of(study_a_with("[[cells]]\nx0 = \"50 um\"\n"));
  EXPECT_EQ(e.key(), "cells[0].x0");
  e = error_of(study_a_with("[[cells]]\nx0 = \"29.9 um\"\n"));  // in the 5.72 um throat
  EXPECT_EQ(e.key(), "cells[0].x0");
  EXPECT_NE(std::string(e.what()).find("does not fit"), std::string::npos) << e.what();
  e = error_of(study_a_with(two + "[cell_layout]\ncount = 2\n"));
  EXPECT_NE(std::string(e.what()).find("either [[cells]] or [cell_layout]"), std::string::npos) << e.what();
  e = error_of(study_a_with("[cells]\nx0 = 1\n"));
  EXPECT_EQ(e.key(), "cells");
}

TEST(Cells, TheUsedCaseListsEveryCellAndReadsBackTheSame) {
  const cases::Scene s = cases::read_case_text(
      study_a_with("[[cells]]\nx0 = \"4.9 um\"\nkb = \"5e-9 J/m\"\n[[cells]]\nx0 = \"14 um\"\n"), "two.toml");
  const std::string used = cases::to_case_toml(s);
  const cases::Scene back = cases::read_case_text(used, "used.toml");
  ASSERT_EQ(back.cells.size(), 2U);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.cells[i].kb, s.cells[i].kb);
    EXPECT_EQ(back.cells[i].x0, s.cells[i].x0);
    EXPECT_EQ(back.cells[i].nodes, s.cells[i].nodes);
  }
  EXPECT_EQ(cases::to_case_toml(back), used);
}

// A run's case.used.toml is what --resume reads: every arrangement reads back to itself.
TEST(Cells, TheUsedCaseOfEachLayoutReadsBackTheSame) {
  for (const std::string& layout :
       {std::string("[cell_layout]\ncount = 3\nspacing = \"7 um\"\nx0 = \"3.5 um\"\n"),
        std::string("[cell_layout]\narrangement = \"random\"\ncount = 2\nseed = 7\n"),
        std::string("[cell_layout]\narrangement = \"random\"\narea_fraction = 0.05\nseed = 3\n")}) {
    const cases::Scene s = cases::read_case_text(study_a_with(layout), "layout.toml");
    const std::string used = cases::to_case_toml(s);
    cases::Scene back;
    ASSERT_NO_THROW(back = cases::read_case_text(used, "used.toml")) << used;
    EXPECT_EQ(cases::to_case_toml(back), used) << layout;
    EXPECT_EQ(back.cell_layout->seed, s.cell_layout->seed);
    EXPECT_EQ(back.cell_layout->count, s.cell_layout->count);
    EXPECT_EQ(back.cell_layout->area_fraction, s.cell_layout->area_fraction);
  }
}

// ---- placement -----------------------------------------------------------------

TEST(Cells, ATrainIsPlacedAtItsSpacingAndOverlapsAreRefused) {
  const cases::Scene s = cases::read_case_text(
      study_a_with("[cell_layout]\ncount = 3\nspacing = \"7 um\"\nx0 = \"3.5 um\"\n"), "train.toml");
  const cases::ChannelGeometry g(s.channel);
  const auto cells = cases::place_cells(s, g, 0.2e-6);
  ASSERT_EQ(cells.size(), 3U);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(cells[i].spec.x0, 3.5e-6 + 7e-6 * i, 1e-15);
    const Eigen::Vector2d c = membrane::centroid(cells[i].nodes);
    EXPECT_NEAR(c.x(), cells[i].spec.x0, 1e-9);
    EXPECT_NEAR(c.y(), 0.0, 1e-9);
  }
  // The rest shape is 2.14 um long: 2.2 um centroid spacing leaves under contact.range.
  CaseError e = placement_error_of(study_a_with("[cell_layout]\ncount = 2\nspacing = \"2.2 um\"\n"));
  EXPECT_EQ(e.key(), "cell_layout.spacing");
  EXPECT_NE(std::string(e.what()).find("of cell 0"), std::string::npos) << e.what();
  e = placement_error_of(study_a_with("[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\nx0 = \"6 um\"\n"));
  EXPECT_EQ(e.key(), "cells[1].x0");
  EXPECT_NE(std::string(e.what()).find("overlaps cell 0"), std::string::npos) << e.what();
  // Through the periodic end: a cell at 44 um touches one at 1 um.
  e = placement_error_of(study_a_with("[[cells]]\nx0 = \"1 um\"\n[[cells]]\nx0 = \"44 um\"\n"));
  EXPECT_EQ(e.key(), "cells[1].x0");
  // Off the axis into a wall.
  e = placement_error_of(study_a_with("[[cells]]\nx0 = \"4.9 um\"\ny0 = \"1.3 um\"\n"));
  EXPECT_EQ(e.key(), "cells[0].x0");
  EXPECT_NE(std::string(e.what()).find("of a wall"), std::string::npos) << e.what();
  // Train spacing times count over the period.
  e = error_of(study_a_with("[cell_layout]\ncount = 7\nspacing = \"7 um\"\n"));
  EXPECT_EQ(e.key(), "cell_layout.spacing");
}

// `check` places the cells once, without any method's clearance, then asks
// require_wall_clearance for each method's: it must throw what place_cells
// throws with that clearance (the same key and words), and nothing where
// place_cells places them.
TEST(Cells, WallClearanceOfPlacedCellsIsRefusedAsThePlacementRefusesIt) {
  const std::string layouts[] = {
      "[[cells]]\nx0 = \"4.9 um\"\n[[cells]]\nx0 = \"20 um\"\ny0 = \"0.6 um\"\n",  // cell 1 0.5 um from a wall
      "[cell_layout]\narrangement = \"random\"\ncount = 2\nseed = 7\n",            // keeps 1 um
  };
  for (const std::string& layout : layouts) {
    const cases::Scene s = cases::read_case_text(study_a_with(layout), "clearance.toml");
    const cases::ChannelGeometry g(s.channel);
    const auto cells = cases::place_cells(s, g, 0.0);
    for (const double need : {0.2e-6, 0.45e-6, 0.6e-6, 1.2e-6}) {
      std::string placed_says, required_says, placed_key, required_key;
      try {
        (void)cases::place_cells(s, g, need);
      } catch (const CaseError& e) {
        placed_says = e.what();
        placed_key = e.key();
      }
      try {
        cases::require_wall_clearance(s, g, cells, need);
      } catch (const CaseError& e) {
        required_says = e.what();
        required_key = e.key();
      }
      EXPECT_EQ(required_says, placed_says) << layout << " at " << need;
      EXPECT_EQ(required_key, placed_key) << layout << " at " << need;
    }
  }
  // The [[cells]] pair: refused from 0.6 um on, by cell 1's key; the random
  // layout from 1.2 um on (above cell_layout.wall_clearance).
  const cases::Scene s = cases::read_case_text(study_a_with(layouts[0]), "clearance.toml");
  const cases::ChannelGeometry g(s.channel);
  const auto cells = cases::place_cells(s, g, 0.0);
  EXPECT_NO_THROW(cases::require_wall_clearance(s, g, cells, 0.45e-6));
  try {
    cases::require_wall_clearance(s, g, cells, 0.6e-6);
    ADD_FAILURE() << "a cell nearer the wall than the clearance was accepted";
  } catch (const CaseError& e) {
    EXPECT_EQ(e.key(), "cells[1].x0");
    EXPECT_NE(std::string(e.what()).find("cell 1 "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("y0 = 0.6 um"), std::string::npos) << e.what();
  }
}

TEST(Cells, RandomPlacementIsReproducibleFromItsSeedAndNeverOverlaps) {
  const std::string base = study_a_with("[cell_layout]\narrangement = \"random\"\ncount = 4\nseed = 7\n");
  const cases::Scene s = cases::read_case_text(base, "random.toml");
  const cases::ChannelGeometry g(s.channel);
  const auto a = cases::place_cells(s, g, 0.2e-6);
  // A method needing more clearance from the walls (IB: half a cell of its
  // mesh) places the same cells: the placement keeps cell_layout.wall_clearance
  // (1 um by default), not the method's own need.
  const auto b = cases::place_cells(s, g, 0.9e-6);
  ASSERT_EQ(a.size(), 4U);
  ASSERT_EQ(b.size(), 4U);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].spec.x0, b[i].spec.x0);
    EXPECT_EQ(a[i].spec.y0, b[i].spec.y0);
    EXPECT_GE(membrane::min_wall_distance(a[i].nodes, [&](const Eigen::Vector2d& p) { return g.signed_distance(p); }),
              s.cell_layout->wall_clearance);
    for (std::size_t j = 0; j < i; ++j) {
      const double shift = membrane::nearest_image_shift(a[i].nodes, a[j].nodes, g.length());
      for (double sh : {shift - g.length(), shift, shift + g.length()})
        EXPECT_GE(membrane::ring_distance(a[i].nodes, a[j].nodes, sh), s.contact.range);
    }
  }
  const cases::Scene other = cases::read_case_text(base, "random.toml", {"cell_layout.seed=8"});
  EXPECT_NE(cases::place_cells(other, g, 0.2e-6)[0].spec.x0, a[0].spec.x0);
  // A method needing more than the key gives is refused, naming the key.
  try {
    (void)cases::place_cells(s, g, 1.2e-6);
    ADD_FAILURE() << "a wall clearance below the method's need was accepted";
  } catch (const CaseError& err) {
    EXPECT_EQ(err.key(), "cell_layout.wall_clearance");
    EXPECT_NE(std::string(err.what()).find("give at least 1.2 um"), std::string::npos) << err.what();
  }
  // More than fit: refused with the count's key.
  const CaseError e = placement_error_of(study_a_with("[cell_layout]\narrangement = \"random\"\ncount = 40\n"));
  EXPECT_EQ(e.key(), "cell_layout.count");
  EXPECT_NE(std::string(e.what()).find("of the 40 cells fit"), std::string::npos) << e.what();
}

TEST(Cells, AnAreaFractionGivesTheCount) {
  // A straight 20 um x 45 um channel: 0.1 of 900 um^2 over s_e = 0.55 pi 2.8^2 = 13.55 um^2 -> 6.6 -> 7 cells.
  const cases::Scene s = cases::read_case_text(
      "[geometry]\nshape = \"straight\"\nlength = \"45 um\"\nheight_inlet = \"20 um\"\nheight_outlet = \"20 um\"\n"
      "l1 = \"5 um\"\n[time]\nend = \"0.1 ms\"\n[membrane]\n[cell_layout]\narrangement = \"random\"\n"
      "area_fraction = 0.1\n",
      "suspension.toml");
  EXPECT_EQ(cases::cell_count(s), 7);
  const auto cells = cases::place_cells(s, cases::ChannelGeometry(s.channel), 0.2e-6);
  EXPECT_EQ(cells.size(), 7U);
  const CaseError e = error_of(
      "[time]\nend = \"0.1 ms\"\n[membrane]\n[cell_layout]\narrangement = \"random\"\ncount = 2\n"
      "area_fraction = 0.1\n");
  EXPECT_NE(std::string(e.what()).find("give one of cell_layout.count"), std::string::npos) << e.what();
}

}  // namespace
}  // namespace rbc
