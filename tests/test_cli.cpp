// The rbcflow program as a user runs it: exit codes, messages, files written.
#include <rbc/io/csv.hpp>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <sstream>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

namespace {

struct Result {
  int code;
  std::string output;  // stdout and stderr together
};

// A shell command line as given (for ulimit and the like), stdout and stderr together.
Result run_shell(const std::string& cmd) {
  std::FILE* p = popen(("(" + cmd + ") 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) out += buf.data();
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

Result run(const std::string& args) { return run_shell(std::string(RBC_BINARY) + " " + args); }

std::string source(const std::string& rel) { return std::string(RBC_SOURCE_DIR) + "/" + rel; }

std::filesystem::path temp_dir(const std::string& name) {
  auto d = std::filesystem::path(RBC_TEST_TMP) / ("rbcflow_test_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

TEST(Cli, CheckPrintsTheDerivedNumbersOfStudyA) {
  const Result r = run("check " + source("cases/stenosis_45um.toml"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("throat height h3             5.72"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("0.12005 m/s"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1.17649"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("24.5000 .. 35.3000 um"), std::string::npos) << r.output;
}

TEST(Cli, BadInputExitsWithTwoAndNamesFileLineAndKey) {
  const auto dir = temp_dir("bad");
  const auto file = dir / "bad.toml";
  std::ofstream(file) << "[time]\nend = \"1 ms\"\n[membrane]\nkb = \"2.8 s\"\n";
  const Result r = run("check " + file.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find(file.string() + ":4: key 'membrane.kb': expected an energy per unit depth"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << "no crash, no stack trace";

  const Result missing = run("check " + (dir / "nope.toml").string());
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.output.find("cannot open the case file"), std::string::npos) << missing.output;

  const Result set = run("check " + source("cases/poiseuille.toml") + " --set fluid.viscosity=-1");
  EXPECT_EQ(set.code, 2);
  EXPECT_NE(set.output.find("fluid.viscosity"), std::string::npos) << set.output;

  EXPECT_EQ(run("frobnicate").code, 2);
}

TEST(Cli, MembraneRestWritesShapeAndSummary) {
  const auto dir = temp_dir("rest");
  const Result r = run("membrane-rest --no-plots --out " + dir.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const auto shape = rbc::io::read_csv(dir / "rest_shape.csv");
  ASSERT_EQ(shape.columns, (std::vector<std::string>{"x_m", "y_m"}));
  EXPECT_EQ(shape.rows.size(), 88u);
  std::ifstream in(dir / "summary.json");
  const auto j = nlohmann::json::parse(in);
  for (const char* key :
       {"di", "length_m", "height_m", "area_m2", "perimeter_m", "energy_J_per_m", "max_force_N_per_m", "iterations"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["status"], "converged");
  EXPECT_TRUE(j["biconcave"].get<bool>());
  EXPECT_NEAR(j["area_m2"].get<double>() / j["area_target_m2"].get<double>(), 1.0, 1e-3);
  EXPECT_NEAR(j["perimeter_m"].get<double>() / (88 * 0.2e-6), 1.0, 5e-3);
  EXPECT_LT(j["di"].get<double>(), 1.0);  // long axis along y
  EXPECT_TRUE(std::filesystem::exists(dir / "case.used.toml"));
}

// Input only a solver can judge (here: a channel shorter than three SPH
// neighbour cells) is still bad input: exit 2, the key named, no crash, from
// check as from run.
TEST(Cli, SolverSpecificBadInputIsReportedAsBadInput) {
  for (const char* cmd : {"check", "run"}) {
    const auto out = temp_dir(std::string("short_") + cmd);
    const Result r =
        run(std::string(cmd) + " " + source("cases/poiseuille.toml") + " --set \"geometry.length=1.5 um\"" +
            (std::string(cmd) == "run" ? " --quiet --no-plots --out " + out.string() : ""));
    EXPECT_EQ(r.code, 2) << cmd << ": " << r.output;
    EXPECT_NE(r.output.find("key 'geometry.length'"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out / "summary.json")) << "no half-written result";
  }
  // A scene the IB reference cannot run is still a valid case: check says why and succeeds.
  const Result contrast =
      run("check " + source("cases/stenosis_45um.toml") + " --set \"fluid.cytoplasm_viscosity=5e-3 Pa s\"");
  EXPECT_EQ(contrast.code, 0) << contrast.output;
#ifdef RBC_HAVE_IB
  EXPECT_NE(contrast.output.find("not for this scene"), std::string::npos) << contrast.output;
#endif
}

// The inputs that used to hang or crash `check` (a slipped digit, an ambitious
// refinement, a membrane of 1e5 nodes, springs 25x too long): each is refused
// with exit 2 and the key named, before anything large is built.
TEST(Cli, ScenesThatCannotRunAreRefusedAtOnce) {
  struct Case {
    const char* set;
    const char* key;
    const char* says;
  };
  const Case cases[] = {
      {"\"sph.spacing=0.001 um\"", "key 'sph.spacing'", "beyond the memory budget"},
      {"ib.refinement=12", "key 'ib.refinement'", "must be <= 8 (got 12)"},
      {"ib.refinement=8", "key 'ib.refinement'", "beyond the memory budget"},
      {"membrane.nodes=100000", "key 'membrane.nodes'", "far from the initial circle"},
      {"membrane.nodes=100000 --set \"membrane.l0=0.00017593 um\"", "key 'membrane.nodes'", "over twice the cap"},
      {"\"membrane.l0=5 um\"", "key 'membrane.l0'", "far from the initial circle"},
  };
  for (const Case& c : cases) {
    const auto t0 = std::chrono::steady_clock::now();
    const Result r = run("check " + source("cases/stenosis_45um.toml") + " --set " + c.set);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("check --set %s: exit %d in %.2f s\n", c.set, r.code, dt);
    EXPECT_EQ(r.code, 2) << c.set << ": " << r.output;
    EXPECT_NE(r.output.find(c.key), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.says), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("nan"), std::string::npos) << r.output;
    // Well under a second alone on the machine (0.3-0.6 s, mostly loading the
    // libraries); the bound leaves room for ctest running tests side by side.
    EXPECT_LT(dt, 3.0) << c.set;
  }
  // `run` refuses the same way, before it writes anything.
  const auto out = temp_dir("refused_run");
  std::filesystem::remove_all(out);
  const Result r = run("run " + source("cases/stenosis_45um.toml") +
                       " --set \"sph.spacing=0.001 um\" --quiet --no-plots --out " + out.string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("1.52e+03 GiB"), std::string::npos) << r.output;  // the implicit scheme's matrices
  EXPECT_FALSE(std::filesystem::exists(out)) << "nothing written for a refused run";
}

TEST(Cli, TheMemoryBudgetIsPrintedAndCanBeSet) {
  const Result normal = run("check " + source("cases/compare_ci.toml"));
  ASSERT_EQ(normal.code, 0) << normal.output;
  EXPECT_NE(normal.output.find("memory budget"), std::string::npos) << normal.output;
  EXPECT_NE(normal.output.find("half of this machine's"), std::string::npos) << normal.output;
  EXPECT_NE(normal.output.find("estimate "), std::string::npos) << normal.output;
  // Lowered below what compare_ci needs (~170 MiB): refused, naming the budget's source.
  const Result low = run("check " + source("cases/compare_ci.toml") + " --memory-gib 0.1");
  EXPECT_EQ(low.code, 2) << low.output;
  EXPECT_NE(low.output.find("(--memory-gib 0.1)"), std::string::npos) << low.output;
  const Result key = run("check " + source("cases/compare_ci.toml") + " --set resources.memory_gib=0.1");
  EXPECT_EQ(key.code, 2) << key.output;
  EXPECT_NE(key.output.find("resources.memory_gib = 0.1"), std::string::npos) << key.output;
  // The command line wins over the case key.
  const Result both =
      run("check " + source("cases/compare_ci.toml") + " --set resources.memory_gib=0.1 --memory-gib 4");
  EXPECT_EQ(both.code, 0) << both.output;
}

// A budget raised beyond what the process may have: the allocation that fails
// is an error naming the phase (exit 1), not an abort. The limit is real: the
// shell's ulimit -v (RLIMIT_AS) of 1.5 GB on a scene of ~2.8e7 particles.
// Which of the set-up's phases runs out depends on the address space the
// loaded libraries take before it (OpenBLAS reserves its buffers at start-up,
// the reference BLAS does not): the lattice fill or the particle arrays.
TEST(Cli, OutOfMemoryIsAnErrorThatNamesThePhase) {
  const auto out = temp_dir("oom");
  const std::string cmd =
      "ulimit -v 1500000; " + std::string(RBC_BINARY) + " run " + source("cases/stenosis_45um.toml") +
      " --set \"sph.spacing=0.004 um\" --memory-gib 100 --quiet --no-plots --out " + out.string() + "/limited";
  const Result limited = run_shell(cmd);
  EXPECT_EQ(limited.code, 1) << limited.output;
  const bool named =
      limited.output.find("error: out of memory while setting up the SPH particles") != std::string::npos ||
      limited.output.find(
          "error: out of memory while filling the channel with 11250 x 2450 lattice "
          "points") != std::string::npos;
  EXPECT_TRUE(named) << limited.output;
  EXPECT_EQ(limited.output.find("terminate"), std::string::npos) << limited.output;
  EXPECT_FALSE(std::filesystem::exists(out / "limited" / "summary.json")) << "no half-written result";
}

TEST(Cli, BenchListsAndRunsTheBenchmarkPrograms) {
  const Result list = run("bench");
  EXPECT_EQ(list.code, 0) << list.output;
  for (const char* name : {"poiseuille", "stress", "work-precision", "ib-stability", "reproduction"}) {
    EXPECT_NE(list.output.find(name), std::string::npos) << list.output;
  }
  const Result unknown = run("bench nope");
  EXPECT_EQ(unknown.code, 2) << unknown.output;
  EXPECT_NE(unknown.output.find("no benchmark 'nope'"), std::string::npos) << unknown.output;
  // The Poiseuille benchmark through rbcflow: one row, dx 0.4 um at 0.01 ms,
  // its u_max within 1 % of the series solution (the error column, in %).
  const Result p = run("bench poiseuille 0.01 0.4 1.5");
  if (p.output.find("is not built") != std::string::npos) GTEST_SKIP() << "configured without benchmarks";
  ASSERT_EQ(p.code, 0) << p.output;
  std::istringstream rows(p.output);
  std::string header, line;
  std::getline(rows, header);
  ASSERT_NE(header.find("umax_err_%"), std::string::npos) << p.output;
  std::getline(rows, line);
  std::istringstream cols(line);
  double dx = 0, ratio = 0, umax_err = 0;
  long particles = 0, steps = 0;
  cols >> dx >> ratio >> particles >> steps >> umax_err;
  EXPECT_NEAR(dx, 0.4, 1e-9) << line;
  EXPECT_GT(steps, 100) << line;
  EXPECT_LT(std::abs(umax_err), 1.0) << line;
}

// The source's driving (sph.driving, docs/REPRODUCTION.md): the pressure
// G (L - x) carried by every particle drives the same plane Poiseuille flow as
// the body force, to the SPH gradient's error with the particles' disorder.
// Measured at 0.1 ms, dx 0.2 um: mean velocity 0.9917 of the body force's in
// this 2 um channel and in a 45 um one; with walls that do not carry it (fluid
// only) 0.9892 here and 0.969 at 45 um, where the wall pairs miss up to 450 Pa
// of the drive. Tolerances: 1.5 %, and 0.5 % about the fluid-only figure. The
// implicit scheme refuses it (exit 2).
TEST(Cli, ParticlePressureDrivingGivesThePoiseuilleFlux) {
  const auto out = temp_dir("particle_pressure");
  const std::string opts =
      " --quiet --no-plots --set \"time.end=0.1 ms\" --set output.fields=false --set sph.time_integration=explicit";
  auto mean_u = [&](const std::string& driving) {
    const auto dir = out / driving;
    const Result r = run("run " + source("cases/poiseuille.toml") + " --out " + dir.string() + opts +
                         " --set sph.driving=" + driving);
    EXPECT_EQ(r.code, 0) << r.output;
    std::ifstream in(dir / "summary.json");
    return nlohmann::json::parse(in)["u_mean_mps"].get<double>();
  };
  const double body = mean_u("body_force"), all = mean_u("particle_pressure"),
               fluid = mean_u("particle_pressure_fluid");
  std::printf("mean velocity: body force %.6g m/s, particle pressure %.6g (%.4f), fluid only %.6g (%.4f)\n", body, all,
              all / body, fluid, fluid / body);
  EXPECT_NEAR(body, 2.0 / 3.0 * 0.12005, 0.002 * 0.08) << "plane Poiseuille, MODEL.md 2";
  EXPECT_NEAR(all / body, 1.0, 0.015);
  EXPECT_NEAR(fluid / body, 0.9892, 0.005);
  EXPECT_LT(fluid, all) << "walls without the drive lose more of it";
  const Result implicit = run("check " + source("cases/poiseuille.toml") +
                              " --set sph.driving=particle_pressure --set sph.time_integration=implicit");
  EXPECT_EQ(implicit.code, 2) << implicit.output;
  EXPECT_NE(implicit.output.find("key 'sph.driving'"), std::string::npos) << implicit.output;
}

// sph.membrane_coupling = "immersed" is refused, naming the key, where it
// cannot run: with the explicit scheme, beside a membrane tie, with a
// cytoplasm viscosity of its own.
TEST(Cli, ImmersedCouplingIsRefusedWhereItCannotRun) {
  const std::string c = "check " + source("cases/compare_ci.toml") + " --set sph.membrane_coupling=immersed";
  for (const char* set :
       {"sph.time_integration=explicit", "sph.membrane_tie=10", "\"fluid.cytoplasm_viscosity=5e-3 Pa s\""}) {
    const Result bad = run(c + " --set " + set);
    EXPECT_EQ(bad.code, 2) << set << ": " << bad.output;
    EXPECT_NE(bad.output.find("key 'sph.membrane_coupling'"), std::string::npos) << bad.output;
  }
  const Result good = run(c);
  EXPECT_EQ(good.code, 0) << good.output;
}

// sph.membrane_tie is solved with the implicit velocity: the explicit
// scheme refuses it before computing, naming the key.
TEST(Cli, MembraneTieNeedsTheImplicitScheme) {
  const Result bad = run("check " + source("cases/compare_ci.toml") +
                         " --set sph.membrane_tie=10 --set sph.time_integration=explicit");
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("key 'sph.membrane_tie'"), std::string::npos) << bad.output;
  const Result good =
      run("check " + source("cases/compare_ci.toml") + " --set sph.membrane_tie=10");  // implicit: the default
  EXPECT_EQ(good.code, 0) << good.output;
}

TEST(Cli, FluxRelativeIsSetAgainstTheSameChannelWithoutCells) {
  const auto out = temp_dir("flux_reference");
  const std::string c = source("cases/compare_ci_two_cells.toml");
  auto opts = [](const std::string& end) {
    return " --quiet --no-plots --set output.fields=false --set \"output.shape_times=[0]\" --set sph.threads=1 --set "
           "\"time.end=" +
           end + "\" --set \"output.profile_time=" + end + "\" --set \"time.sample_interval=0.001 ms\"";
  };
  const auto empty = out / "empty", cells = out / "cells";
  const Result e = run("run " + c + " --without-cells --out " + empty.string() + opts("0.006 ms"));
  ASSERT_EQ(e.code, 0) << e.output;
  auto text = [](const std::filesystem::path& f) {
    std::ifstream in(f);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  const std::string used_text = text(empty / "case.used.toml");
  EXPECT_EQ(used_text.find("[membrane]"), std::string::npos);
  EXPECT_EQ(used_text.find("[[cells]]"), std::string::npos);
  const Result r =
      run("run " + c + " --out " + cells.string() + " --flux-reference " + empty.string() + opts("0.006 ms"));
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(cells / "summary.json"))["cells"];
  ASSERT_TRUE(j.contains("flux_relative")) << j.dump(1);
  // Against the two time series read here: the mean of u_mean over [t_end/2, t_end] in each.
  auto mean_u = [](const std::filesystem::path& dir, double from, double to) {
    const rbc::io::CsvTable ts = rbc::io::read_csv(dir / "timeseries.csv");
    const auto t = ts.column("t_s"), u = ts.column("u_mean_mps");
    double s = 0.0;
    int n = 0;
    for (std::size_t k = 0; k < t.size(); ++k) {
      if (t[k] >= from && t[k] <= to) {
        s += u[k];
        ++n;
      }
    }
    return s / n;
  };
  const double t_end = j["flux_reference"]["averaged_to_s"].get<double>();
  EXPECT_NEAR(t_end, 6e-6, 1e-12);
  const double expected = mean_u(cells, 0.5 * t_end, t_end) / mean_u(empty, 0.5 * t_end, t_end * (1 + 1e-9));
  EXPECT_NEAR(j["flux_relative"].get<double>(), expected, 1e-12 * expected);
  std::printf("two cells in the reduced stenosis, 0.006 ms: flux over the empty channel's %.6f\n", expected);
  EXPECT_GT(expected, 0.5);
  EXPECT_LT(expected, 1.05);
  // Refused before anything is computed: a reference with cells, another channel, one that ends too soon, none.
  const std::vector<std::pair<std::string, std::string>> bad = {
      {" --flux-reference " + cells.string() + opts("0.006 ms"), "the reference run has 2 cell(s)"},
      {" --flux-reference " + empty.string() + opts("0.006 ms") + " --set \"geometry.l2=2.2 um\"",
       "its [geometry] differs"},
      {" --flux-reference " + empty.string() + opts("0.008 ms"), "it ends at 0.006 ms"},
      {" --flux-reference " + (out / "nowhere").string() + opts("0.006 ms"), "is missing"}};
  for (const auto& [args, says] : bad) {
    const auto dir = out / "refused";
    const Result b = run("run " + c + " --out " + dir.string() + args);
    EXPECT_EQ(b.code, 2) << b.output;
    EXPECT_NE(b.output.find(says), std::string::npos) << b.output;
    EXPECT_FALSE(std::filesystem::exists(dir / "summary.json")) << "nothing is run";
  }
  // A reference whose summary.json is not a run's summary: refused the same way (exit 2), not a crash.
  const auto broken = out / "broken";
  std::filesystem::copy(empty, broken, std::filesystem::copy_options::recursive);
  std::ofstream(broken / "summary.json") << "{ \"method\": ";
  const Result b = run("run " + c + " --out " + (out / "refused").string() + " --flux-reference " + broken.string() +
                       opts("0.006 ms"));
  EXPECT_EQ(b.code, 2) << b.output;
  EXPECT_NE(b.output.find("is not a run's summary"), std::string::npos) << b.output;
  // A study over a cell key is one run without cells: it runs once into --out, as the case without its study.
  const auto once = out / "study_once";
  const Result s = run("run " + c + " --without-cells --out " + once.string() + opts("0.006 ms") +
                       " --set \"study.parameter=cells[0].kb\" --set \"study.values=['5e-9 J/m', '5e-10 J/m']\"");
  ASSERT_EQ(s.code, 0) << s.output;
  EXPECT_NE(s.output.find("running it once"), std::string::npos) << s.output;
  EXPECT_FALSE(std::filesystem::exists(once / "study.json"));
  EXPECT_EQ(text(once / "case.used.toml").find("[study]"), std::string::npos);
  EXPECT_EQ(text(once / "timeseries.csv"), text(empty / "timeseries.csv")) << "the same empty channel";
}

#ifdef RBC_HAVE_IB
// The CI case to 0.005 ms by `method` into `out`, by `program` (after `env`),
// without fields or plots (`extra`: more options).
Result short_ci_run(const std::string& env, const std::string& program, const std::string& method,
                    const std::filesystem::path& out, const std::string& extra = "") {
  return run_shell(env + program + " run " + source("cases/compare_ci.toml") + " --method " + method + " --out " +
                   out.string() +
                   " --no-plots --quiet --set output.fields=false --set \"time.end=0.005 ms\" "
                   "--set 'output.shape_times=[\"0 ms\"]' --set \"output.profile_time=0.005 ms\"" +
                   extra);
}

// `check` places the cells as a run does and applies each method's own
// clearance from the walls (SPH: one spacing; IB: half its mesh's smallest
// cell), so it says what each run would: the same words, and for SPH, the
// product, the same exit 2. A cell 0.6 um from the wall suits SPH only; one
// 0.15 um from it neither.
TEST(Cli, CheckAppliesEachMethodsWallClearanceAsItsRunDoes) {
  const auto dir = temp_dir("clearance");
  const std::string near = " --set \"membrane.y0=0.5 um\"", nearer = " --set \"membrane.y0=0.95 um\"";
  const Result check = run("check " + source("cases/compare_ci.toml") + near + " --json " + (dir / "c.json").string());
  ASSERT_EQ(check.code, 0) << check.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir / "c.json"));
  const auto& clear = j["cell"]["wall_clearance"];
  EXPECT_TRUE(clear["sph"]["ok"].get<bool>()) << clear.dump();
  EXPECT_DOUBLE_EQ(clear["sph"]["needed_m"].get<double>(), 0.2e-6);
  ASSERT_FALSE(clear["ib"]["ok"].get<bool>()) << clear.dump();
  EXPECT_GT(clear["ib"]["needed_m"].get<double>(), j["cell"]["wall_gap_m"].get<double>());
  const std::string says = clear["ib"]["error"].get<std::string>();
  EXPECT_NE(says.find("key 'membrane.x0'"), std::string::npos) << says;
  EXPECT_NE(check.output.find("run --method ib refuses this placement: " + says), std::string::npos) << check.output;
  const Result ib = short_ci_run("", RBC_BINARY, "ib", dir / "ib", near);
  EXPECT_EQ(ib.code, 2) << ib.output;
  EXPECT_NE(ib.output.find(says), std::string::npos) << "the IB run refuses in check's words: " << ib.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "ib" / "summary.json"));
  const Result sph = short_ci_run("", RBC_BINARY, "sph", dir / "sph", near);
  EXPECT_EQ(sph.code, 0) << sph.output;

  const Result refused = run("check " + source("cases/compare_ci.toml") + nearer);
  EXPECT_EQ(refused.code, 2) << refused.output;
  const std::string sph_says = "at least 0.2 um is needed";
  EXPECT_NE(refused.output.find("key 'membrane.x0'"), std::string::npos) << refused.output;
  EXPECT_NE(refused.output.find(sph_says), std::string::npos) << refused.output;
  const Result sph_refused = short_ci_run("", RBC_BINARY, "sph", dir / "sph_refused", nearer);
  EXPECT_EQ(sph_refused.code, 2) << sph_refused.output;
  EXPECT_NE(sph_refused.output.find(sph_says), std::string::npos) << sph_refused.output;
}

// deal.II, PETSc and their libraries are loaded only by a run that needs the IB
// reference (its module, rbcflow_ib.so): the dynamic loader's own log
// (LD_DEBUG=files names every object it opens) shows them absent from an SPH
// run and from check, and present in an IB run, which completes through them.
TEST(Cli, OnlyAnIbRunLoadsDealII) {
  const auto dir = temp_dir("module");
  const std::string loaded = "LD_DEBUG=files ";
  const Result version = run_shell(loaded + RBC_BINARY + " --version");
  const Result check = run_shell(loaded + RBC_BINARY + " check " + source("cases/compare_ci.toml"));
  const Result sph = short_ci_run(loaded, RBC_BINARY, "sph", dir / "sph");
  const Result ib = short_ci_run(loaded, RBC_BINARY, "ib", dir / "ib");
  ASSERT_EQ(version.code, 0) << version.output;
  ASSERT_EQ(check.code, 0) << check.output;
  ASSERT_EQ(sph.code, 0) << sph.output;
  ASSERT_EQ(ib.code, 0) << ib.output;
  for (const Result* r : {&version, &check, &sph}) {
    EXPECT_EQ(r->output.find("libdeal.ii"), std::string::npos) << r->output.substr(0, 4000);
    EXPECT_EQ(r->output.find("libpetsc"), std::string::npos);
    EXPECT_EQ(r->output.find("rbcflow_ib.so"), std::string::npos);
  }
  EXPECT_NE(ib.output.find("rbcflow_ib.so"), std::string::npos) << "the IB run went through the module";
  EXPECT_NE(ib.output.find("libdeal.ii"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "ib" / "summary.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "sph" / "summary.json"));
}

// An rbcflow whose IB module is missing (a copy of the program alone, as a
// broken install would leave it) still runs SPH; an IB run stops before it
// writes anything, with exit 1 and the files it looked for, not a crash.
TEST(Cli, AMissingIbModuleIsAClearError) {
  const auto dir = temp_dir("no_module");
  const auto copy = dir / "rbcflow";
  std::filesystem::copy_file(RBC_BINARY, copy);
  const Result sph = short_ci_run("", copy.string(), "sph", dir / "sph");
  EXPECT_EQ(sph.code, 0) << sph.output;
  const Result ib = short_ci_run("", copy.string(), "ib", dir / "ib");
  EXPECT_EQ(ib.code, 1) << ib.output;
  EXPECT_NE(ib.output.find("rbcflow_ib.so could not be loaded"), std::string::npos) << ib.output;
  EXPECT_NE(ib.output.find((dir / "rbcflow_ib.so").string() + ": not there"), std::string::npos) << ib.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "ib" / "summary.json")) << "nothing half-written";
}
#endif

}  // namespace
