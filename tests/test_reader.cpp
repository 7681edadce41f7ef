// Case reader: good cases, overrides, and every kind of bad input.
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>

#include <gtest/gtest.h>

#include <filesystem>

#include <fstream>
#include <sstream>

namespace rbc::cases {
namespace {

const std::string kMinimal = "[time]\nend = \"0.1 ms\"\n";

// Reads `text` and returns the error; fails the test if there is none.
CaseError error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    (void)read_case_text(text, "bad.toml", overrides);
  } catch (const CaseError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return CaseError("", 0, "", "");
}

void expect_message_has(const CaseError& e, const std::string& part) {
  EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << "message: " << e.what();
}

TEST(Reader, DefaultsAreTheModel) {
  const Scene s = read_case_text(kMinimal + "[membrane]\n", "min.toml");
  EXPECT_DOUBLE_EQ(s.time.end, 1e-4);
  EXPECT_DOUBLE_EQ(s.fluid.viscosity, 1e-3);
  EXPECT_DOUBLE_EQ(s.fluid.cytoplasm_viscosity, 1e-3);
  ASSERT_TRUE(s.membrane.has_value());
  EXPECT_DOUBLE_EQ(s.membrane->kb, 5e-10);
  EXPECT_DOUBLE_EQ(s.membrane->x0, 4.9e-6);  // x0 = l1
  EXPECT_FALSE(s.study.has_value());
  EXPECT_FALSE(read_case_text(kMinimal, "min.toml").membrane.has_value());
}

// SPH's coupling and shifting defaults follow the scheme (BENCHMARKS 17
// part 10): the implicit scheme's are the immersed markers and shifting at
// u_ref; where the markers cannot run (the explicit scheme, a viscosity
// contrast, a tie) the nodes are particles; the explicit scheme shifts at
// each particle's own speed. A key the case gives is kept.
TEST(Reader, SphCouplingAndShiftingDefaultsFollowTheScheme) {
  const std::string cell = kMinimal + "[membrane]\n";
  auto scene = [&](const std::vector<std::string>& set) { return read_case_text(cell, "d.toml", set); };
  const Scene im = scene({});
  EXPECT_EQ(im.sph.coupling, SphCoupling::immersed);
  EXPECT_EQ(im.sph.shifting_speed, SphShiftSpeed::reference);
  const Scene ex = scene({"sph.time_integration=explicit"});
  EXPECT_EQ(ex.sph.coupling, SphCoupling::particles);
  EXPECT_EQ(ex.sph.shifting_speed, SphShiftSpeed::local);
  const Scene contrast = scene({"fluid.cytoplasm_viscosity=5e-3 Pa s"});
  EXPECT_EQ(contrast.sph.coupling, SphCoupling::particles);
  EXPECT_EQ(contrast.sph.shifting_speed, SphShiftSpeed::reference);
  EXPECT_EQ(scene({"sph.membrane_tie=10"}).sph.coupling, SphCoupling::particles);
  const Scene given = scene({"sph.membrane_coupling=particles", "sph.shifting_speed=local"});
  EXPECT_EQ(given.sph.coupling, SphCoupling::particles);
  EXPECT_EQ(given.sph.shifting_speed, SphShiftSpeed::local);
  EXPECT_EQ(scene({"sph.time_integration=explicit", "sph.shifting_speed=reference"}).sph.shifting_speed,
            SphShiftSpeed::reference);
  // Named, the markers with the explicit scheme are refused, naming the key.
  const CaseError e = error_of(cell, {"sph.membrane_coupling=immersed", "sph.time_integration=explicit"});
  EXPECT_EQ(e.key(), "sph.membrane_coupling");
  // What was resolved is what case.used.toml holds: it reads back the same.
  EXPECT_EQ(to_case_toml(read_case_text(to_case_toml(ex), "used.toml")), to_case_toml(ex));
  EXPECT_NE(to_case_toml(ex).find("membrane_coupling = \"particles\""), std::string::npos);
}

TEST(Reader, UnitsAreConvertedAndBareNumbersAreSI) {
  const Scene s = read_case_text(
      kMinimal + "[membrane]\nradius = \"2.5 um\"\nkb = 5e-9\n[fluid]\nviscosity = \"1.2 mPa s\"\n", "u.toml");
  EXPECT_DOUBLE_EQ(s.membrane->radius, 2.5e-6);
  EXPECT_DOUBLE_EQ(s.membrane->kb, 5e-9);
  EXPECT_DOUBLE_EQ(s.fluid.viscosity, 1.2e-3);
  EXPECT_DOUBLE_EQ(s.fluid.cytoplasm_viscosity, 1.2e-3);  // follows the plasma by default
}

TEST(Reader, CommandLineOverridesAreCheckedTheSameWay) {
  const Scene s =
      read_case_text(kMinimal, "o.toml", {"membrane.kb=5e-9", "fluid.viscosity=2e-3 Pa s", "output.plots=false"});
  ASSERT_TRUE(s.membrane.has_value());
  EXPECT_DOUBLE_EQ(s.membrane->kb, 5e-9);
  EXPECT_DOUBLE_EQ(s.fluid.viscosity, 2e-3);
  EXPECT_FALSE(s.output.plots);
  const CaseError e = error_of(kMinimal, {"membrane.kb=2.8 s"});
  EXPECT_EQ(e.key(), "membrane.kb");
  expect_message_has(e, "--set membrane.kb=2.8 s");
  expect_message_has(error_of(kMinimal, {"membrane.kbb=1"}), "did you mean 'membrane.kb'");
  expect_message_has(error_of(kMinimal, {"nokey"}), "expected KEY=VALUE");
}

TEST(Reader, MissingRequiredKey) {
  const CaseError e = error_of("[fluid]\nviscosity = \"1e-3 Pa s\"\n");
  EXPECT_EQ(e.key(), "time.end");
  expect_message_has(e, "required key is missing");
}

TEST(Reader, UnknownKeySuggestsTheClosest) {
  const CaseError e = error_of(kMinimal + "[fluid]\nviscosty = 1e-3\n");
  EXPECT_EQ(e.key(), "fluid.viscosty");
  EXPECT_EQ(e.line(), 4);
  expect_message_has(e, "did you mean 'fluid.viscosity'");
  expect_message_has(error_of(kMinimal + "[membrane]\nviscosity = 1\n"), "did you mean 'fluid.viscosity'");
  expect_message_has(error_of(kMinimal + "[fuild]\nviscosity = 1e-3\n"), "unknown section [fuild]");
  expect_message_has(error_of("name = 3\n" + kMinimal), "unknown top-level key");
}

TEST(Reader, WrongTypeAndWrongDimension) {
  CaseError e = error_of(kMinimal + "[membrane]\nnodes = \"many\"\n");
  EXPECT_EQ(e.key(), "membrane.nodes");
  expect_message_has(e, "expected an integer");
  e = error_of(kMinimal + "[membrane]\nradius = \"2.8 s\"\n");
  EXPECT_EQ(e.key(), "membrane.radius");
  EXPECT_EQ(e.line(), 4);
  expect_message_has(e, "expected a length");
  expect_message_has(e, "which is a time");
  expect_message_has(error_of(kMinimal + "[output]\nplots = 1\n"), "expected true or false");
  expect_message_has(error_of(kMinimal + "[geometry]\nshape = \"round\"\n"),
                     "expected one of \"stenosis\", \"straight\"");
  expect_message_has(error_of(kMinimal + "[membrane]\nradius = \"2.8 parsecs\"\n"), "unknown unit");
}

TEST(Reader, NonPhysicalValues) {
  CaseError e = error_of(kMinimal + "[fluid]\nviscosity = \"-1e-3 Pa s\"\n");
  EXPECT_EQ(e.key(), "fluid.viscosity");
  expect_message_has(e, "must be > 0");
  // A throat that closes: tight arcs in a long transition.
  e = error_of(kMinimal + "[geometry]\nthroat_height = \"0 um\"\n");
  EXPECT_EQ(e.key(), "geometry.throat_height");
  e = error_of(kMinimal + "[geometry]\nr1 = \"2.551 um\"\nr2 = \"2.551 um\"\nr3 = \"2.551 um\"\nr4 = \"2.551 um\"\n");
  EXPECT_EQ(e.key(), "geometry.r1");
  expect_message_has(e, "throat closes");
  e = error_of(kMinimal + "[geometry]\nr1 = \"2.6 um\"\nr2 = \"2.6 um\"\n");
  EXPECT_EQ(e.key(), "geometry.r1");
  expect_message_has(e, "same throat height");
  e = error_of(kMinimal + "[geometry]\nthroat_height = \"4 um\"\nr1 = \"3 um\"\n");
  expect_message_has(e, "not both");
  e = error_of(kMinimal + "[geometry]\nlength = \"30 um\"\n");
  EXPECT_EQ(e.key(), "geometry.length");
  expect_message_has(e, "no room");
  // A cell that does not fit the channel.
  e = error_of(kMinimal + "[membrane]\nradius = \"5 um\"\n");
  EXPECT_EQ(e.key(), "membrane.radius");
  expect_message_has(e, "does not fit");
  e = error_of(kMinimal + "[geometry]\nshape = \"straight\"\nr1 = \"3 um\"\n");
  expect_message_has(e, "no meaning");
  // An absurd end time (found by the fuzzer: the default shape-time list grew without bound).
  e = error_of("[time]\nend = \"2e50 ms\"\n");
  EXPECT_EQ(e.key(), "time.end");
  expect_message_has(e, "must be <= 1");
}

// IB's walls take the cells' contact strength unless the case gives their own.
TEST(Reader, TheWallsContactStrengthIsTheCellsUnlessGiven) {
  const Scene d = read_case_text(kMinimal + "[contact]\nstrength = \"7e-4 N/m\"\n", "min.toml");
  EXPECT_FALSE(d.ib.wall_contact_strength.has_value());
  EXPECT_DOUBLE_EQ(d.ib.wall_strength(d.contact), 7e-4);
  const Scene g = read_case_text(kMinimal, "min.toml", {"ib.wall_contact_strength=2 mN/m"});
  EXPECT_DOUBLE_EQ(g.ib.wall_strength(g.contact), 2e-3);
  EXPECT_DOUBLE_EQ(g.contact.strength, 5e-4) << "the cells' law is left as it was";
  CaseError e = error_of(kMinimal + "[ib]\nwall_contact_strength = \"0 N/m\"\n");
  EXPECT_EQ(e.key(), "ib.wall_contact_strength");
  expect_message_has(e, "must be > 0");
  e = error_of(kMinimal + "[ib]\nwall_contact = false\nwall_contact_strength = \"1e-3 N/m\"\n");
  EXPECT_EQ(e.key(), "ib.wall_contact_strength");
  expect_message_has(e, "no meaning");
}

TEST(Reader, IntegerKeysAreHeldToTheirRange) {
  // The key table's bounds held for quantities only: ib.refinement = 12 went
  // through to a mesh of 4^12 x 288 cells and an uncaught std::bad_alloc.
  CaseError e = error_of(kMinimal, {"ib.refinement=12"});
  EXPECT_EQ(e.key(), "ib.refinement");
  expect_message_has(e, "must be <= 8 (got 12)");
  e = error_of(kMinimal + "[membrane]\nnodes = 7\n");
  EXPECT_EQ(e.key(), "membrane.nodes");
  expect_message_has(e, "must be >= 8 (got 7)");
  e = error_of(kMinimal, {"sph.threads=-1"});
  EXPECT_EQ(e.key(), "sph.threads");
  e = error_of(kMinimal, {"membrane.nodes=4294967384"});  // 2^32 + 88: must not wrap to 88 in an int
  EXPECT_EQ(e.key(), "membrane.nodes");
  // The bounds themselves are accepted.
  EXPECT_EQ(read_case_text(kMinimal, "ok.toml", {"ib.refinement=8"}).ib.refinement, 8);
  EXPECT_EQ(read_case_text(kMinimal, "ok.toml", {"ib.refinement=0"}).ib.refinement, 0);
}

TEST(Reader, RestPerimeterMustMatchTheInitialCircleAndEncloseTheArea) {
  // l0 = 5 um with 88 nodes: a rest perimeter of 440 um around a circle of
  // 17.6 um; check printed "max |F| = -nan" for it.
  CaseError e = error_of(kMinimal + "[membrane]\n", {"membrane.l0=5 um"});
  EXPECT_EQ(e.key(), "membrane.l0");
  expect_message_has(e, "440 um is far from the initial circle's 2 pi R0 = 17.59 um");
  expect_message_has(e, "l0 = 2 pi R0 / N = 0.1999 um");
  // The key the user changed is the one named.
  e = error_of(kMinimal + "[membrane]\nl0 = \"0.2 um\"\n", {"membrane.nodes=100000"});
  EXPECT_EQ(e.key(), "membrane.nodes");
  // A perimeter that cannot hold the target area even as a circle.
  e = error_of(kMinimal + "[membrane]\nl0 = \"0.18 um\"\narea_ratio = 0.95\n");
  EXPECT_EQ(e.key(), "membrane.area_ratio");
  expect_message_has(e, "cannot be enclosed by the rest perimeter");
  // Within a factor of two of the circle, and an area it can hold: accepted.
  EXPECT_NO_THROW((void)read_case_text(kMinimal + "[membrane]\nl0 = \"0.18 um\"\n", "ok.toml"));
  EXPECT_NO_THROW((void)read_case_text(kMinimal + "[membrane]\nnodes = 176\nl0 = \"0.1 um\"\n", "ok.toml"));
}

TEST(Reader, RestShapeCostIsPredictedAndHopelessRelaxationsRefused) {
  // The N^2 law against the iterations measured (membrane-rest with l0 = 2 pi R0 / N):
  // within 6 % of each.
  MembraneSpec m;
  EXPECT_NEAR(rest_shape_cost(m).iterations / 48724.0, 1.0, 0.1) << "measured at N = 88";
  m.nodes = 176;
  EXPECT_NEAR(rest_shape_cost(m).iterations / 219162.0, 1.0, 0.1) << "measured at N = 176";
  m.nodes = 352;
  EXPECT_NEAR(rest_shape_cost(m).iterations / 821991.0, 1.0, 0.1) << "measured at N = 352";
  Scene s = read_case_text(kMinimal + "[membrane]\nnodes = 352\nl0 = \"0.05 um\"\n", "ok.toml");
  EXPECT_NO_THROW(require_relaxable(s));
  s = read_case_text(kMinimal + "[membrane]\nnodes = 1000\nl0 = \"0.0176 um\"\n", "big.toml");
  try {
    require_relaxable(s);
    ADD_FAILURE() << "1000 nodes did not converge within the cap when tried; expected a refusal";
  } catch (const CaseError& err) {
    EXPECT_EQ(err.key(), "membrane.nodes");
    expect_message_has(err, "over twice the cap");
  }
}

TEST(Reader, SyntaxErrorNamesTheLine) {
  const CaseError e = error_of(kMinimal + "[fluid]\nviscosity = = 3\n");
  EXPECT_EQ(e.line(), 4);
  expect_message_has(e, "bad.toml:4");
  expect_message_has(e, "syntax error");
}

TEST(Reader, StudyValuesAreCheckedUpFront) {
  const Scene s = read_case_text(
      kMinimal + "[membrane]\n[study]\nparameter = \"membrane.kb\"\nvalues = [5e-9, \"5e-10 J/m\"]\n", "s.toml");
  ASSERT_TRUE(s.study.has_value());
  EXPECT_EQ(s.study->values.size(), 2u);
  expect_message_has(error_of(kMinimal + "[membrane]\n[study]\nparameter = \"membrane.kb\"\nvalues = [\"1 s\"]\n"),
                     "value \"1 s\" of membrane.kb is invalid");
  expect_message_has(error_of(kMinimal + "[study]\nparameter = \"membrane.kbx\"\nvalues = [1]\n"), "not a case key");
}

// rbcflow run --value K: a value's text, its index, or the same quantity
// ("5e-9" for the "5e-9 J/m" the study lists, as its error message prints it).
TEST(Reader, AStudyValueIsNamedByItsTextItsIndexOrItsQuantity) {
  const StudyParams st{"membrane.kb", {"5e-9 J/m", "5e-10 J/m", "5e-11 J/m"}};
  EXPECT_EQ(study_value_index(st, "5e-10 J/m"), 1u);
  EXPECT_EQ(study_value_index(st, "2"), 2u);
  EXPECT_EQ(study_value_index(st, "5e-9"), 0u);
  EXPECT_EQ(study_value_index(st, "5 nJ/m"), 0u);
  EXPECT_EQ(study_value_index(st, "0.5 nJ/m"), 1u);
  EXPECT_EQ(study_value_index(st, "5.0e-11 J/m"), 2u);
  EXPECT_FALSE(study_value_index(st, "5e-8").has_value());
  EXPECT_FALSE(study_value_index(st, "5e-9 Pa").has_value()) << "another dimension names no value";
  EXPECT_FALSE(study_value_index(st, "3").has_value()) << "an index past the end, and no value 3";
  EXPECT_FALSE(study_value_index(st, "stiff").has_value());
  const StudyParams names{"sph.time_integration", {"explicit", "implicit"}};
  EXPECT_EQ(study_value_index(names, "implicit"), 1u);
  EXPECT_FALSE(study_value_index(names, "1e-3").has_value());
}

TEST(Reader, UsedCaseReadsBackToTheSameScene) {
  const Scene a =
      read_case_text(kMinimal + "[membrane]\nkb = \"5e-9 J/m\"\n[geometry]\nthroat_height = \"5 um\"\n", "a.toml");
  const std::string text = to_case_toml(a);
  const Scene b = read_case_text(text, "case.used.toml");
  EXPECT_EQ(to_case_toml(b), text);
  EXPECT_NEAR(b.membrane->kb, 5e-9, 1e-22);
  EXPECT_NEAR(*b.channel.throat_height, 5e-6, 1e-19);
  // A straight channel with a cell and a study reads back too.
  const Scene c = read_case_text(
      kMinimal +
          "[geometry]\nshape = \"straight\"\n[membrane]\n[study]\nparameter = \"membrane.kb\"\nvalues = [1e-9]\n",
      "c.toml");
  EXPECT_EQ(to_case_toml(read_case_text(to_case_toml(c), "c.used.toml")), to_case_toml(c));
}

// Rerunning (or resuming) from case.used.toml must be the same run: every
// value reads back as the same double, defaults included (exact on purpose).
TEST(Reader, UsedCaseReadsBackBitForBit) {
  for (const char* name : {"stenosis_45um.toml", "stenosis_35um.toml", "compare_ci.toml", "poiseuille.toml"}) {
    const Scene a = read_case(std::filesystem::path(RBC_SOURCE_DIR) / "cases" / name);
    const Scene b = read_case_text(to_case_toml(a), "case.used.toml");
    EXPECT_EQ(b.channel.length, a.channel.length) << name;
    EXPECT_EQ(b.channel.height_inlet, a.channel.height_inlet) << name;
    EXPECT_EQ(b.channel.l2, a.channel.l2) << name;
    EXPECT_EQ(b.channel.r3, a.channel.r3) << name;
    EXPECT_EQ(b.fluid.viscosity, a.fluid.viscosity) << name;
    EXPECT_EQ(b.driving.pressure_gradient, a.driving.pressure_gradient) << name;
    EXPECT_EQ(b.time.end, a.time.end) << name;
    EXPECT_EQ(b.time.sample_interval, a.time.sample_interval) << name;
    EXPECT_EQ(b.sph.spacing, a.sph.spacing) << name;
    EXPECT_EQ(b.ib.time_step, a.ib.time_step) << name;
    EXPECT_EQ(b.ib.membrane_band, a.ib.membrane_band) << name;
    ASSERT_EQ(a.membrane.has_value(), b.membrane.has_value()) << name;
    if (a.membrane) {
      EXPECT_EQ(b.membrane->radius, a.membrane->radius) << name;
      EXPECT_EQ(b.membrane->kl, a.membrane->kl) << name;
      EXPECT_EQ(b.membrane->l0, a.membrane->l0) << name;
      EXPECT_EQ(b.membrane->x0, a.membrane->x0) << name;
    }
  }
}

TEST(Reader, ShippedCasesReadAndTheCellFits) {
  for (const char* name : {"stenosis_45um.toml", "stenosis_35um.toml", "poiseuille.toml", "stenosis_45um_train.toml",
                           "stenosis_45um_stiff_leader.toml", "compare_ci_two_cells.toml", "suspension_straight.toml",
                           "straight_45um_cell.toml"}) {
    const std::string path = std::string(RBC_SOURCE_DIR) + "/cases/" + name;
    Scene s;
    ASSERT_NO_THROW(s = read_case(path)) << path;
    const ChannelGeometry g(s.channel);
    if (s.membrane) {
      std::vector<PlacedCell> cells;
      EXPECT_NO_THROW(cells = place_cells(s, g, s.sph.spacing)) << path;
      EXPECT_EQ(static_cast<int>(cells.size()), cell_count(s)) << path;
    }
  }
  const Scene b = read_case(std::string(RBC_SOURCE_DIR) + "/cases/stenosis_35um.toml");
  ASSERT_TRUE(b.study.has_value());
  EXPECT_EQ(b.study->parameter, "membrane.kb");
  EXPECT_EQ(b.study->values.size(), 3u);
}

TEST(Reader, DocsAreGeneratedFromTheKeyTable) {
  std::ifstream in(std::string(RBC_SOURCE_DIR) + "/docs/CASE_FILE.md");
  ASSERT_TRUE(in.good()) << "docs/CASE_FILE.md is missing: run `rbcflow keys > docs/CASE_FILE.md`";
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), case_reference_markdown())
      << "docs/CASE_FILE.md is stale: run `rbcflow keys > docs/CASE_FILE.md`";
}

}  // namespace
}  // namespace rbc::cases
