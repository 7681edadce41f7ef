// The cross-method check CI runs: SPH and IB on the reduced comparison case
// (cases/compare_ci.toml: study A's stenosis in a 19.7 um channel, 0.25 ms),
// through `rbcflow compare`, the command a user runs.
#include <rbc/io/csv.hpp>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace {

int run(const std::string& args, std::string& out) {
  const std::string cmd = std::string(RBC_BINARY) + " " + args + " 2>&1";
  std::FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) out += buf.data();
  return WEXITSTATUS(pclose(p));
}

nlohmann::json read_json(const std::filesystem::path& f) {
  std::ifstream in(f);
  return nlohmann::json::parse(in);
}

// Each method's own checks on its run folder: completed, area and perimeter
// kept, the membrane never reached the wall.
void expect_own_checks(const std::filesystem::path& dir, double area_tol) {
  const auto s = read_json(dir / "summary.json");
  EXPECT_EQ(s["status"], "completed") << dir;
  const auto ts = rbc::io::read_csv(dir / "timeseries.csv");
  const auto area = ts.column("area_m2"), perim = ts.column("perimeter_m"), gap = ts.column("gap_m");
  const double a_target = s["cell"]["area_target_m2"], p_rest = s["cell"]["perimeter_rest_m"];
  double da = 0, dp = 0;
  for (std::size_t i = 0; i < area.size(); ++i) {
    da = std::max(da, std::abs(area[i] / a_target - 1));
    dp = std::max(dp, std::abs(perim[i] / p_rest - 1));
  }
  const double gmin = *std::min_element(gap.begin(), gap.end());
  std::printf("%s: area drift %.3g %%, perimeter %.3g %%, smallest gap %.3f um\n", dir.filename().c_str(), 100 * da,
              100 * dp, gmin * 1e6);
  EXPECT_LT(da, area_tol) << dir;
  EXPECT_LT(dp, 0.01) << "springs keep the perimeter within 1 % " << dir;
  EXPECT_GT(gmin, 0.2e-6) << "no penetration: the membrane stays clear of the wall " << dir;
}

TEST(IbRun, WritesTheSameContractAsSphAndRefusesWhatItCannotRun) {
  const auto out = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_ib_run";
  std::filesystem::remove_all(out);
  const std::string c = std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml";
  const std::string shorten =
      " --set \"time.end=0.02 ms\" --set \"output.shape_times=[0, \\\"0.02 ms\\\"]\" --set \"output.profile_time=0.02 "
      "ms\"";
  std::string log;
  ASSERT_EQ(run("run " + c + " --method ib --no-plots --quiet --out " + out.string() + shorten +
                    " --set output.fields=true --set \"time.field_interval=0.01 ms\"",
                log),
            0)
      << log;
  for (const char* f : {"case.used.toml", "timeseries.csv", "summary.json", "profile.csv", "shapes.csv", "channel.csv",
                        "fields.pvd", "fields_00002.pvtu", "fields.xdmf", "fields_00002.h5", "fields_membrane.pvd",
                        "fields_membrane_00002.vtp", "checkpoint.h5"}) {
    EXPECT_TRUE(std::filesystem::exists(out / f)) << f;
  }
  const auto ts = rbc::io::read_csv(out / "timeseries.csv");
  for (const char* col : {"t_s", "dt_s", "u_max_mps", "u_mean_mps", "kinetic_energy", "centroid_x_m", "centroid_y_m",
                          "di", "length_m", "height_m", "u_cell_mps", "area_m2", "perimeter_m", "gap_m"}) {
    EXPECT_NE(std::find(ts.columns.begin(), ts.columns.end(), col), ts.columns.end()) << col;
  }
  const auto s = read_json(out / "summary.json");
  EXPECT_EQ(s["method"], "ib");
  EXPECT_EQ(s["status"], "completed");
  EXPECT_GT(s["dofs"].get<long>(), 1000);
  EXPECT_EQ(s["steps"].get<long>(), 20);
  // What the IB model does not have is refused as bad input, naming the key.
  std::string bad;
  EXPECT_EQ(run("run " + c + " --method ib --out " + (out / "bad").string() + shorten +
                    " --set \"fluid.cytoplasm_viscosity=5e-3 Pa s\"",
                bad),
            2);
  EXPECT_NE(bad.find("fluid.cytoplasm_viscosity"), std::string::npos) << bad;
  EXPECT_FALSE(std::filesystem::exists(out / "bad" / "summary.json")) << "no half-written result";
}

TEST(Compare, SphAndIbAgreeOnTheReducedStenosisCase) {
  const auto out = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_compare";
  std::filesystem::remove_all(out);
  std::string log;
  const std::string ci_case = std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml";
  const int code = run("compare " + ci_case + " --out " + out.string() + " --no-plots --quiet", log);
  ASSERT_EQ(code, 0) << log;
  std::printf("%s", log.c_str());
  const auto csv = rbc::io::read_csv(out / "comparison.csv");
  const std::vector<std::string> cols{
      "t_s", "di_sph", "di_ib", "centroid_x_sph_m", "centroid_x_ib_m", "u_cell_sph_mps", "u_cell_ib_mps"};
  EXPECT_EQ(csv.columns, cols);
  EXPECT_EQ(csv.rows.size(), 51u);
  const auto j = read_json(out / "comparison.json");
  // SPH's default (since 2026-12-21): the implicit scheme, the membrane as
  // immersed markers, shifting at the flow's reference speed (BENCHMARKS 17
  // parts 6-10). Measured on this case: peak DI 1.1758 against IB's 1.1626,
  // 1.14 % above (the kernel spreads the membrane over its support, a wider
  // cell); DI(t) max 0.0750, DI(x) RMS 0.0166; the peaks 0.07 um apart in x.
  // One refinement of each moves SPH's peak by -1.39 % (dx 0.1 um: 1.1594)
  // and IB's by -0.3 % (N 176). Tolerance = measured gap + both: peak
  // 1.14 + 1.7 = 2.9 % (6.5 % before, with the free nodes' -4.9 %); DI(x) RMS
  // and DI(t) max the measured + 0.015, the allowance the explicit scheme's
  // below has.
  EXPECT_LT(j["di_of_x_rms_difference"].get<double>(), 0.032);
  EXPECT_LT(j["di_max_abs_difference"].get<double>(), 0.090);
  EXPECT_LT(j["peak_di_relative_difference"].get<double>(), 0.029);
  EXPECT_GT(j["sph"]["peak_di"].get<double>(), j["ib"]["peak_di"].get<double>()) << "the sign of its error here";
  EXPECT_LT(std::abs(j["sph"]["peak_di_centroid_x_m"].get<double>() - j["ib"]["peak_di_centroid_x_m"].get<double>()),
            0.5e-6)
      << "both peak at the same place in the throat";
  expect_own_checks(out / "sph", 1e-3);
  expect_own_checks(out / "ib", 1e-3);
  // SPH again with one key set, compared with the same IB run (compare --ib reuses it).
  auto against_the_ib_run = [&](const std::string& set, const std::string& name) {
    const auto dir = std::filesystem::path(RBC_TEST_TMP) / name;
    std::filesystem::remove_all(dir);
    std::string text;
    const int rc = run("compare " + ci_case + " --set " + set + " --ib " + (out / "ib").string() + " --out " +
                           dir.string() + " --no-plots --quiet",
                       text);
    EXPECT_EQ(rc, 0) << text;
    std::printf("%s", text.c_str());
    expect_own_checks(dir / "sph", 1e-3);
    return read_json(dir / "comparison.json");
  };

  // The source's model in the implicit scheme: the membrane nodes as
  // particles of the fluid, shifted at their own speed (the default before
  // 2026-12-21). Measured: peak DI 1.1060 against 1.1626, 4.86 % below; DI(x)
  // RMS 0.0377. That gap is issue #15's: the nodes slip against the fluid at
  // the model's resolution (1.9-3.6 % of SPH's peak, first order in l0), and
  // one consistent refinement of the membrane (N 176, l0 0.1 um) moves SPH's
  // peak by +1.3 % and IB's by -0.3 %. Tolerance = measured gap + both: peak
  // 4.9 + 1.6 = 6.5 %, DI(x) RMS 0.038 + 0.015.
  const std::string source_model = "sph.membrane_coupling=particles --set sph.shifting_speed=local";
  const auto jp = against_the_ib_run(source_model, "rbcflow_test_compare_particles");
  EXPECT_LT(jp["di_of_x_rms_difference"].get<double>(), 0.053);
  EXPECT_LT(jp["peak_di_relative_difference"].get<double>(), 0.065);
  EXPECT_LT(jp["sph"]["peak_di"].get<double>(), jp["ib"]["peak_di"].get<double>()) << "the sign of the nodes' slip";

  // The explicit scheme (its defaults: the same source's model) against the
  // same IB run. Measured: DI(x) RMS 0.0078, peak DI 1.24 % apart (0.030 and
  // 4.1 % before SPH's body-fitted fill near curved walls and its δ-SPH
  // diffusion kept within each particle kind). Its default step (the viscous
  // bound) carries +3.6 % in SPH's peak, which cancels most of the particle
  // coupling's gap above (BENCHMARKS 14). One refinement moves SPH's peak by
  // 0.5 % and IB's (refinement 2 -> 3) by 0.7 %. Tolerance = measured gap +
  // both: peak 1.24 + 1.2 = 2.5 %, DI(x) RMS 0.0078 + 0.015.
  const auto je = against_the_ib_run("sph.time_integration=explicit", "rbcflow_test_compare_explicit");
  EXPECT_LT(je["di_of_x_rms_difference"].get<double>(), 0.023);
  EXPECT_LT(je["peak_di_relative_difference"].get<double>(), 0.025);
  EXPECT_GT(je["sph"]["peak_di"].get<double>(), jp["sph"]["peak_di"].get<double>())
      << "the explicit step's error, against the same model in the implicit scheme";
}

// rbcflow compare on two finished folders whose cells follow made-up paths:
// its split of the DI(t) difference into the cell's timing and its shape at
// each place (docs/BENCHMARKS.md 9, session 39). Both cells run along x at
// constant speeds, the "SPH" one 2 % slower; their DI is the same function of
// the time (the two parts then cancel exactly) or of the place (then all of
// the difference is timing).
TEST(Compare, SplitsTheDiDifferenceIntoTimingAndShape) {
  const auto root = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_compare_split";
  std::filesystem::remove_all(root);
  auto bump = [](double s) { return 0.3 + 0.9 * std::max(0.0, 1.0 - std::abs(s - 0.5) / 0.3); };
  auto folder = [&](const std::string& name, double speed, bool on_time) {
    const auto d = root / name;
    std::filesystem::create_directories(d);
    std::ofstream ts(d / "timeseries.csv");
    ts << "t_s,di,centroid_x_m,u_cell_mps\n";
    for (int i = 0; i <= 100; ++i) {
      const double t = 2.5e-4 * i / 100.0, x = 4.9e-6 + speed * t;
      ts << t << ',' << bump(on_time ? t / 2.5e-4 : (x - 4.9e-6) / 2.5e-5) << ',' << x << ',' << speed << '\n';
    }
    std::ofstream(d / "summary.json") << R"({"status": "completed", "wall_time_s": 1.0})";
    return d;
  };
  const std::string ci_case = std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml";
  auto compare = [&](bool on_time) {
    const auto tag = std::string(on_time ? "time" : "place");
    const auto sph = folder("sph_" + tag, 0.098, on_time), ib = folder("ib_" + tag, 0.100, on_time);
    std::string log;
    EXPECT_EQ(run("compare " + ci_case + " --sph " + sph.string() + " --ib " + ib.string() + " --out " +
                      (root / ("cmp_" + tag)).string() + " --no-plots --quiet",
                  log),
              0)
        << log;
    std::printf("%s", log.c_str());
    EXPECT_NE(log.find("DI(t) difference split"), std::string::npos) << log;
    return read_json(root / ("cmp_" + tag) / "comparison.json");
  };
  // Tied to the time: no DI(t) difference, a lag of 2 % of 25 um, and the two
  // parts equal and opposite.
  const auto jt = compare(true);
  EXPECT_LT(jt["di_rms_difference"].get<double>(), 1e-9);
  EXPECT_GT(jt["di_timing_rms_difference"].get<double>(), 0.01);
  EXPECT_NEAR(jt["di_shape_rms_difference"].get<double>(), jt["di_timing_rms_difference"].get<double>(), 1e-9);
  EXPECT_NEAR(jt["di_timing_shape_correlation"].get<double>(), -1.0, 1e-9);
  EXPECT_NEAR(jt["centroid_x_difference_at_end_m"].get<double>(), -0.002 * 2.5e-4, 1e-12);
  // Tied to the place: the same DI at each x, so no shape part.
  const auto jp = compare(false);
  EXPECT_LT(jp["di_shape_rms_difference"].get<double>(), 1e-9);
  EXPECT_GT(jp["di_rms_difference"].get<double>(), 0.01);
  EXPECT_NEAR(jp["di_timing_rms_difference"].get<double>(), jp["di_rms_difference"].get<double>(), 1e-9);
}

// Two cells through the same reduced stenosis (issue #13): a stiff leader
// (K_b = 5e-9 J/m) and a healthy follower 3.4 um behind, SPH at dx 0.1 um
// (the case file says why). Measured with SPH's default (implicit, immersed
// markers, shifting at u_ref): leader peak DI 0.8598 / 0.8384 (+2.55 %),
// follower 0.6313 / 0.6398 (-1.32 %: its largest DI is its last, entering
// the stenosis), largest DI(x) RMS 0.0119; closest cells 1.027 / 1.011 um.
// Tolerances: the leader's measured gap + one refinement of each (SPH's dx
// 0.2 -> 0.1 moved it -1.9 %, IB's one level at the membrane +0.13 %): 4.6 %
// (6.5 % before); the issue's 5 % for the follower's peak; DI(x) the
// measured + 0.015, the single-cell case's allowance (0.053 before); half an
// SPH spacing for the closest approach.
TEST(Compare, TwoCellsSphAndIbAgreeOnTheReducedStenosisCase) {
  const auto out = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_compare_two_cells";
  std::filesystem::remove_all(out);
  std::string log;
  const int code = run("compare " + std::string(RBC_SOURCE_DIR) + "/cases/compare_ci_two_cells.toml --out " +
                           out.string() + " --no-plots --quiet",
                       log);
  ASSERT_EQ(code, 0) << log;
  std::printf("%s", log.c_str());
  const auto j = read_json(out / "comparison.json");
  ASSERT_TRUE(j.contains("cells"));
  const auto& cells = j["cells"];
  ASSERT_EQ(cells["count"], 2);
  const auto& lead = cells["per_cell"][0];
  const auto& follow = cells["per_cell"][1];
  EXPECT_LT(lead["peak_di_relative_difference"].get<double>(), 0.046);
  EXPECT_LT(follow["peak_di_relative_difference"].get<double>(), 0.05);
  EXPECT_LT(cells["di_of_x_rms_difference_max"].get<double>(), 0.027);
  EXPECT_GT(lead["sph"]["peak_di"].get<double>(), follow["sph"]["peak_di"].get<double>() + 0.1)
      << "the leader is the one in the throat";
  EXPECT_LT(
      std::abs(cells["sph"]["nearest_cell_min_m"].get<double>() - cells["ib"]["nearest_cell_min_m"].get<double>()),
      0.05e-6);
  // Each run's cells.csv: two rows per sample, both cells' area held.
  for (const char* m : {"sph", "ib"}) {
    const auto tab = rbc::io::read_csv(out / m / "cells.csv");
    EXPECT_EQ(tab.rows.size(), 2u * 51u) << m;
    const auto area = tab.column("area_m2");
    const double se = 0.55 * 3.14159265358979323846 * 2.8e-6 * 2.8e-6;
    for (const double a : area) EXPECT_LT(std::abs(a / se - 1.0), 1e-3) << m;
  }
}

// Plasma only through the CI case's stenosis: SPH's mean velocity against
// the IB reference's, whose flux is converged to 5 digits (refinement 1..4:
// 0.041768, 0.041784, 0.041783, 0.041784 m/s). Measured (BENCHMARKS §17): SPH
// at dx = 0.3/0.25/0.2/0.15 um +1.05/+1.29/+0.23/-0.23 % (implicit, 0.15 ms),
// explicit at 0.09 ms +0.09 %; before the body-fitted fill near curved walls
// +3.5 % and drifting. Tolerance: the largest of those, 1.3 %, plus 0.2 %.
// Those were shifted at each particle's own speed; with the default since
// 2026-12-21 (shifting at u_ref) +0.37 % here, +0.13 to +0.52 % to 0.4 ms
// (BENCHMARKS 17 part 9). The spacing sweep was not repeated with it, so the
// tolerance stays.
TEST(Compare, PlasmaFluxThroughTheStenosisMatchesTheConvergedIbFlux) {
  const auto out = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_plasma_flux";
  std::filesystem::remove_all(out);
  std::filesystem::create_directories(out);
  std::ifstream in(std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The same case without its [membrane] table (fluid only) and without cell outputs.
  const auto m = text.find("[membrane]");
  ASSERT_NE(m, std::string::npos);
  text.erase(m, text.find('[', m + 1) - m);
  const auto st = text.find("shape_times");
  ASSERT_NE(st, std::string::npos);
  text.erase(st, text.find('\n', st) + 1 - st);
  const auto case_file = out / "plasma.toml";
  std::ofstream(case_file) << text;
  const std::string opts = " --no-plots --quiet --set \"time.end=0.09 ms\" --set \"output.profile_time=0.09 ms\"";
  std::string log;
  ASSERT_EQ(run("run " + case_file.string() + " --method sph --out " + (out / "sph").string() + opts, log), 0) << log;
  ASSERT_EQ(run("run " + case_file.string() + " --method ib --out " + (out / "ib").string() + opts, log), 0) << log;
  const double u_sph = read_json(out / "sph" / "summary.json")["u_mean_mps"].get<double>();
  const double u_ib = read_json(out / "ib" / "summary.json")["u_mean_mps"].get<double>();
  std::printf("plasma mean velocity at 0.09 ms: SPH %.6g m/s, IB %.6g m/s (%+.2f %%)\n", u_sph, u_ib,
              100.0 * (u_sph / u_ib - 1.0));
  EXPECT_NEAR(u_ib, 0.041784, 0.0005 * 0.041784) << "the IB flux is converged";
  EXPECT_NEAR(u_sph / u_ib, 1.0, 0.015);
}

// A [study] case compares value by value: OUT/<parameter>=<value>/ for each,
// reusing the per-value folders of an `rbcflow run` study, and one summary row
// per value. The stiffer cell deforms less in both methods.
TEST(Compare, StudyComparesEachValueAndReusesTheStudyFolders) {
  const auto dir = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_compare_study";
  std::filesystem::remove_all(dir);
  const std::string c = std::string(RBC_SOURCE_DIR) + "/cases/compare_ci.toml";
  const std::string study =
      " --set \"time.end=0.05 ms\" --set \"output.shape_times=[0]\" --set \"output.profile_time=0.05 ms\""
      " --set \"sph.spacing=0.3 um\" --set study.parameter=membrane.kb --set \"study.values=[5e-11, 5e-9]\"";
  std::string log;
  ASSERT_EQ(run("run " + c + study + " --method sph --no-plots --quiet --out " + (dir / "sph").string(), log), 0)
      << log;
  ASSERT_EQ(run("compare " + c + study + " --sph " + (dir / "sph").string() + " --no-plots --quiet --out " +
                    (dir / "cmp").string(),
                log),
            0)
      << log;
  const auto rows = rbc::io::read_csv(dir / "cmp" / "comparison_study.csv");
  ASSERT_EQ(rows.rows.size(), 2u) << log;
  const auto peak_sph = rows.column("peak_di_sph"), peak_ib = rows.column("peak_di_ib");
  std::size_t i = 0;
  for (const char* sub : {"membrane.kb=5e-11", "membrane.kb=5e-09"}) {
    const auto j = read_json(dir / "cmp" / sub / "comparison.json");
    EXPECT_NEAR(peak_sph[i], j["sph"]["peak_di"].get<double>(), 1e-9) << sub;
    EXPECT_NEAR(peak_ib[i], j["ib"]["peak_di"].get<double>(), 1e-9) << sub;
    EXPECT_TRUE(std::filesystem::exists(dir / "cmp" / sub / "ib" / "summary.json")) << "IB run per value " << sub;
    EXPECT_FALSE(std::filesystem::exists(dir / "cmp" / sub / "sph")) << "the SPH study folder is reused " << sub;
    ++i;
  }
  EXPECT_GT(peak_sph[0], peak_sph[1]) << "SPH: the softer cell deforms more";
  EXPECT_GT(peak_ib[0], peak_ib[1]) << "IB: the softer cell deforms more";
}

// The calibrated reproduction case (cases/stenosis_45um_source_timing.toml:
// study A at 0.63 x the nominal G; docs/REPRODUCTION.md) by the IB reference
// lands in the windows a reading of the source's figures gives. The source's
// text on study A: DI "almost steady at about 0.65 by t = 0.4 ms, when the cell
// enters the narrowing"; a peak of about 1.39 at t of about 0.6 ms in the
// throat; DI back to about its 0.4 ms value once the cell has left the
// stenosis; a largest mean cell velocity of about 0.06 m/s while squeezing, and
// a lower velocity just after the stenosis than just before. Windows: ± 0.05
// in DI (± 0.07 after the stenosis), ± 0.03 ms on the peak, ± 0.005 m/s on the
// speed (tools/reproduction.py, SOURCE_A). Measured at the case's own mesh and
// step: 0.619, 1.403 at 0.62 ms, 0.061 m/s. The entry time is printed, not
// asserted: the cell's front reaches the narrowing at 0.455 ms, not the
// source's 0.4 ms (docs/REPRODUCTION.md says so; the source ties it loosely to
// DI's plateau, "by t = 0.4 ms, when the cell enters").
TEST(Reproduction, IbAtTheEffectiveDrivingLandsInTheSourcesWindows) {
  const auto out = std::filesystem::path(RBC_TEST_TMP) / "rbcflow_test_reproduction";
  std::filesystem::remove_all(out);
  std::string log;
  ASSERT_EQ(run("run " + std::string(RBC_SOURCE_DIR) + "/cases/stenosis_45um_source_timing.toml --method ib --out " +
                    out.string() + " --no-plots --quiet --set output.fields=false",
                log),
            0)
      << log;
  const auto ts = rbc::io::read_csv(out / "timeseries.csv");
  const auto t = ts.column("t_s"), di = ts.column("di"), x = ts.column("centroid_x_m"), u = ts.column("u_cell_mps");
  const auto len = ts.column("length_m");
  constexpr double s0 = 24.5e-6, s1 = 35.3e-6;  // the stenosis (MODEL.md 4)
  auto at = [](const std::vector<double>& xs, const std::vector<double>& ys, double v) {
    const auto k = static_cast<std::size_t>(std::lower_bound(xs.begin(), xs.end(), v) - xs.begin());
    if (k == 0 || k == xs.size()) return k == 0 ? ys.front() : ys.back();
    const double a = (v - xs[k - 1]) / (xs[k] - xs[k - 1]);
    return ys[k - 1] + a * (ys[k] - ys[k - 1]);
  };
  auto mean_u = [&](double lo, double hi) {
    double sum = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      if (x[i] >= lo && x[i] < hi) sum += u[i], ++n;
    }
    return n > 0 ? sum / n : std::nan("");
  };
  const auto peak = static_cast<std::size_t>(std::max_element(di.begin(), di.end()) - di.begin());
  double u_max = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i] >= s0 && x[i] < s1) u_max = std::max(u_max, u[i]);
  }
  ASSERT_TRUE(std::is_sorted(x.begin(), x.end())) << "the cell moves downstream";
  double t_enter = std::nan("");  // the first sample whose front (centroid + length/2) is in the stenosis
  for (std::size_t i = 0; i < x.size() && std::isnan(t_enter); ++i) {
    if (x[i] + 0.5 * len[i] >= s0) t_enter = t[i];
  }
  const double di04 = at(t, di, 4e-4), di_after = at(x, di, s1 + 4e-6);
  const double u_before = mean_u(s0 - 4e-6, s0), u_after = mean_u(s1, s1 + 4e-6);
  std::printf(
      "IB at 6.3e6 Pa/m: DI(0.4 ms) %.3f, enters the stenosis at %.3f ms, peak DI %.3f at %.3f ms, largest "
      "cell speed in the stenosis %.4f m/s, DI after it %.3f, speed before/after %.4f/%.4f m/s\n",
      di04, t_enter * 1e3, di[peak], t[peak] * 1e3, u_max, di_after, u_before, u_after);
  EXPECT_NEAR(di04, 0.65, 0.05);
  EXPECT_NEAR(di[peak], 1.39, 0.05);
  EXPECT_NEAR(t[peak], 0.6e-3, 0.03e-3);
  EXPECT_NEAR(u_max, 0.06, 0.005);
  EXPECT_NEAR(di_after, 0.65, 0.07);
  EXPECT_LT(u_after, u_before);
  expect_own_checks(out, 1e-3);
}

}  // namespace
