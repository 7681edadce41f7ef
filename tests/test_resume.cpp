// Nothing lost: a run stopped by SIGTERM and resumed gives the same time series
// as an uninterrupted run; corrupt or mismatched checkpoints are refused.
#include <rbc/io/csv.hpp>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;

const char* kCase = R"([geometry]
shape = "straight"
length = "20 um"
[time]
end = "0.04 ms"
sample_interval = "0.001 ms"
field_interval = "0.01 ms"
[membrane]
x0 = "10 um"
[output]
plots = false
checkpoint_interval = "0.005 ms"
)";

fs::path fresh(const std::string& name) {
  const fs::path d = fs::path(RBC_TEST_TMP) / ("rbcflow_resume_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int run_blocking(const std::string& args) {
  const int rc = std::system((std::string(RBC_BINARY) + " " + args + " > /dev/null 2>&1").c_str());
  return WEXITSTATUS(rc);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs `rbcflow run CASE --quiet --out DIR [extra]`, stops it with SIGTERM once
// its first checkpoint exists, and returns its summary.json (asserting that it
// was interrupted, not finished).
void run_and_stop_at_first_checkpoint(const fs::path& case_file, const fs::path& out,
                                      const std::vector<std::string>& extra, nlohmann::json* stopped) {
  std::vector<std::string> args{RBC_BINARY, "run", case_file.string(), "--quiet", "--out", out.string()};
  args.insert(args.end(), extra.begin(), extra.end());
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(RBC_BINARY, argv.data());
    _exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(out / "checkpoint.h5") && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 128 + SIGTERM) << "the run should have been interrupted, not finished";
  *stopped = nlohmann::json::parse(slurp(out / "summary.json"));
  ASSERT_EQ((*stopped)["status"], "interrupted");
}

// The files a ParaView record names: PVD `file="..."`, XDMF `NAME.h5:/dataset` (4 per snapshot).
std::vector<std::string> referenced_files(const std::string& text) {
  std::vector<std::string> out;
  for (std::size_t at = text.find("file=\""); at != std::string::npos; at = text.find("file=\"", at + 1)) {
    const auto b = at + 6;
    out.push_back(text.substr(b, text.find('"', b) - b));
  }
  for (std::size_t at = text.find(".h5:/"); at != std::string::npos; at = text.find(".h5:/", at + 1)) {
    const auto b = text.find_last_of(" \n>", at) + 1;
    out.push_back(text.substr(b, at + 3 - b));
  }
  return out;
}

// The snapshot files in a run folder: NAME_NNNNN.h5.
std::vector<std::string> snapshot_files(const fs::path& dir, const std::string& stem) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(stem + "_", 0) == 0 && n.size() == stem.size() + 9 && n.substr(n.size() - 3) == ".h5") out.push_back(n);
  }
  return out;
}

// The case run uninterrupted into `full`, and into `cut` stopped by SIGTERM
// at its first checkpoint (before t_end) and resumed to the end.
void run_stopped_and_resumed(const fs::path& case_file, const fs::path& full, const fs::path& cut, double t_end) {
  ASSERT_EQ(run_blocking("run " + case_file.string() + " --quiet --out " + full.string()), 0);
  nlohmann::json stopped;
  ASSERT_NO_FATAL_FAILURE(run_and_stop_at_first_checkpoint(case_file, cut, {}, &stopped));
  EXPECT_LT(stopped["t_end_s"].get<double>(), t_end);
  ASSERT_EQ(run_blocking("run --resume " + cut.string() + " --quiet"), 0);
}

TEST(Resume, StoppedAndResumedEqualsUninterrupted) {
  const fs::path dir = fresh("case");
  const fs::path case_file = dir / "case.toml";
  std::ofstream(case_file) << kCase;
  const fs::path full = dir / "full", cut = dir / "cut";
  ASSERT_EQ(run_blocking("run " + case_file.string() + " --quiet --out " + full.string()), 0);

  // The same run, stopped by SIGTERM once its first checkpoint exists.
  nlohmann::json stopped;
  ASSERT_NO_FATAL_FAILURE(run_and_stop_at_first_checkpoint(case_file, cut, {}, &stopped));
  const double t_stop = stopped["t_end_s"].get<double>();
  EXPECT_LT(t_stop, 0.04e-3);

  ASSERT_EQ(run_blocking("run --resume " + cut.string() + " --quiet"), 0);
  const auto a = rbc::io::read_csv(full / "timeseries.csv");
  const auto b = rbc::io::read_csv(cut / "timeseries.csv");
  ASSERT_EQ(a.columns, b.columns);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  // The state restored is complete (neighbour lists included), so the runs
  // agree to round-off: 1e-12 relative, with an absolute floor of 1e-18 for
  // quantities that are themselves round-off (the centroid's y on the axis).
  for (std::size_t r = 0; r < a.rows.size(); ++r) {
    for (std::size_t c = 0; c < a.columns.size(); ++c) {
      const double x = a.rows[r][c], y = b.rows[r][c];
      EXPECT_LE(std::abs(x - y), 1e-12 * std::max(std::abs(x), std::abs(y)) + 1e-18) << a.columns[c] << " at row " << r;
    }
  }
  EXPECT_EQ(slurp(full / "shapes.csv"), slurp(cut / "shapes.csv"));
  EXPECT_EQ(nlohmann::json::parse(slurp(cut / "summary.json"))["status"], "completed");
  // One HDF5 file per field snapshot (t = 0, 0.01, ..., 0.04 ms), eight datasets
  // each (positions, vertices, six fields), and one membrane outline; the
  // resumed lists name exactly the files there, none left over from the
  // snapshots the stopped run wrote after its checkpoint.
  for (const fs::path& d : {full, cut}) {
    const auto named = referenced_files(slurp(d / "fields.xdmf"));
    EXPECT_EQ(named.size(), 8 * 5u) << d;
    for (const auto& f : named) EXPECT_TRUE(fs::exists(d / f)) << d << " names " << f;
    EXPECT_EQ(snapshot_files(d, "fields").size(), 5u) << d;
    const auto outlines = referenced_files(slurp(d / "fields_membrane.pvd"));
    EXPECT_EQ(outlines.size(), 5u) << d;
    for (const auto& f : outlines) EXPECT_TRUE(fs::exists(d / f)) << d << " names " << f;
    std::size_t vtp = 0;
    for (const auto& e : fs::directory_iterator(d)) vtp += e.path().extension() == ".vtp" ? 1 : 0;
    EXPECT_EQ(vtp, 6u) << d << ": five outlines and channel_walls.vtp";
  }
}

// kCase to 0.1 ms with `sph_keys` in [sph], stopped after the 0.02 ms
// checkpoint and resumed: the resumed run's outputs equal the uninterrupted
// run's byte for byte; `summary` is the resumed run's summary.json.
void expect_resumed_implicit_equal(const std::string& name, const std::string& sph_keys, nlohmann::json& summary) {
  const fs::path dir = fresh(name);
  const fs::path case_file = dir / "case.toml";
  std::string c = kCase;
  c.replace(c.find("0.04 ms"), 7, "0.1 ms");
  c.replace(c.find("0.005 ms"), 8, "0.02 ms");
  std::ofstream(case_file) << c << "[sph]\n" << sph_keys;
  const fs::path full = dir / "full", cut = dir / "cut";
  ASSERT_NO_FATAL_FAILURE(run_stopped_and_resumed(case_file, full, cut, 0.1e-3));
  summary = nlohmann::json::parse(slurp(cut / "summary.json"));
  EXPECT_EQ(summary["status"], "completed");
  EXPECT_EQ(summary["resumed"], true);
  EXPECT_EQ(slurp(full / "timeseries.csv"), slurp(cut / "timeseries.csv"));
  EXPECT_EQ(slurp(full / "shapes.csv"), slurp(cut / "shapes.csv"));
  EXPECT_EQ(slurp(full / "profile.csv"), slurp(cut / "profile.csv"));
}

// The implicit SPH integration carries a history (the velocity one step back,
// the last step and pressure increment, for BDF2 and the solves' first
// guesses): all of it is in the checkpoint, so the resumed run repeats the
// uninterrupted one byte for byte.
TEST(Resume, ImplicitSphStoppedAndResumedEqualsUninterruptedByteForByte) {
  nlohmann::json done;
  expect_resumed_implicit_equal("implicit", "time_integration = \"implicit\"\n", done);
  EXPECT_EQ(done["numerics"]["time_integration"], "implicit");
}

// The immersed markers (sph.membrane_coupling = "immersed") carry nothing
// beyond the nodes' positions and the implicit history: the resumed run
// repeats the uninterrupted one byte for byte as well.
TEST(Resume, ImmersedSphStoppedAndResumedEqualsUninterruptedByteForByte) {
  nlohmann::json done;
  expect_resumed_implicit_equal("immersed", "time_integration = \"implicit\"\nmembrane_coupling = \"immersed\"\n",
                                done);
  EXPECT_EQ(done["numerics"]["membrane_coupling"], "immersed");
}

// sph.shifting_speed = "reference" holds the fluid's volume from the state
// alone (no history of its own): resumed, the run repeats the uninterrupted
// one byte for byte.
TEST(Resume, ReferenceShiftingSphStoppedAndResumedEqualsUninterruptedByteForByte) {
  nlohmann::json done;
  expect_resumed_implicit_equal("reference_shifting",
                                "time_integration = \"implicit\"\nshifting_speed = \"reference\"\n", done);
  EXPECT_EQ(done["status"], "completed");
}

// Several cells (issue #13): every cell's nodes are in the checkpoint, and
// cells.csv is cut back to it and continued like the time series.
TEST(Resume, TwoCellSphStoppedAndResumedEqualsUninterruptedByteForByte) {
  const fs::path dir = fresh("two_cells");
  const fs::path case_file = dir / "case.toml";
  std::string c = kCase;
  c.replace(c.find("length = \"20 um\""), 16, "length = \"24 um\"");
  c.replace(c.find("x0 = \"10 um\"\n"), 13, "");
  std::ofstream(case_file) << c << "[[cells]]\nx0 = \"6 um\"\n[[cells]]\nx0 = \"18 um\"\nkb = \"5e-9 J/m\"\n"
                           << "[sph]\nthreads = 1\n";
  const fs::path full = dir / "full", cut = dir / "cut";
  ASSERT_NO_FATAL_FAILURE(run_stopped_and_resumed(case_file, full, cut, 0.04e-3));
  EXPECT_EQ(slurp(full / "timeseries.csv"), slurp(cut / "timeseries.csv"));
  EXPECT_EQ(slurp(full / "cells.csv"), slurp(cut / "cells.csv"));
  const auto tab = rbc::io::read_csv(full / "cells.csv");
  EXPECT_EQ(tab.rows.size(), 2u * 41u);  // two cells, t = 0 .. 0.04 ms every 0.001 ms
  const auto summary = nlohmann::json::parse(slurp(cut / "summary.json"));
  EXPECT_EQ(summary["cells"]["count"], 2);
  EXPECT_GT(summary["cells"]["nearest_cell_min_m"].get<double>(), 5e-6);
}

#ifdef RBC_HAVE_IB
// The IB reference in a straight channel with the refined band, which is
// re-fitted 11 times over the run.
// The first checkpoint (0.03 ms) comes after two re-fits, so the stop
// exercises their replay.
std::string ib_case() {
  std::string c = kCase;
  c.replace(c.find("0.04 ms"), 7, "0.1 ms");
  c.replace(c.find("0.005 ms"), 8, "0.03 ms");
  return c + "[ib]\ncells_across = 4\nrefinement = 1\nmembrane_refinement = 1\ntime_step = \"1e-3 ms\"\n";
}

TEST(Resume, IbStoppedAndResumedEqualsUninterruptedBitForBit) {
  const fs::path dir = fresh("ib");
  const fs::path case_file = dir / "case.toml";
  std::ofstream(case_file) << ib_case();
  const fs::path full = dir / "full", cut = dir / "cut";
  ASSERT_EQ(run_blocking("run " + case_file.string() + " --method ib --quiet --out " + full.string()), 0);

  nlohmann::json stopped;
  ASSERT_NO_FATAL_FAILURE(run_and_stop_at_first_checkpoint(case_file, cut, {"--method", "ib"}, &stopped));
  EXPECT_LT(stopped["t_end_s"].get<double>(), 0.09e-3);
  EXPECT_GE(stopped["numerics"]["band_refits"].get<int>(), 2) << "the stop should come after re-fits, to replay them";

  // No --method: the checkpoint says it is an IB run.
  ASSERT_EQ(run_blocking("run --resume " + cut.string() + " --quiet"), 0);
  const auto done = nlohmann::json::parse(slurp(cut / "summary.json"));
  EXPECT_EQ(done["status"], "completed");
  EXPECT_EQ(done["method"], "ib");
  EXPECT_EQ(done["resumed"], true);
  EXPECT_GE(done["numerics"]["band_refits"].get<int>(), 5);
  // The mesh, its numbering and the solution are restored exactly, so the
  // resumed run is the same computation: the files agree byte for byte.
  EXPECT_EQ(slurp(full / "timeseries.csv"), slurp(cut / "timeseries.csv"));
  EXPECT_EQ(slurp(full / "shapes.csv"), slurp(cut / "shapes.csv"));
  EXPECT_EQ(slurp(full / "profile.csv"), slurp(cut / "profile.csv"));
  // The snapshot records carry on across the stop, and name only files that exist.
  for (const char* record : {"fields.pvd", "fields_membrane.pvd", "fields.xdmf"}) {
    const std::string text = slurp(cut / record);
    const auto files = referenced_files(text);
    EXPECT_EQ(files.size(), std::string(record) == "fields.xdmf" ? 4 * 11u : 11u) << record;
    for (const auto& f : files) EXPECT_TRUE(fs::exists(cut / f)) << record << " names " << f;
  }
}

TEST(Resume, IbRefusesAnotherCase) {
  const fs::path dir = fresh("ib_refuse");
  const fs::path case_file = dir / "case.toml";
  std::string short_case = ib_case();
  short_case.replace(short_case.find("0.1 ms"), 6, "0.004 ms");
  std::ofstream(case_file) << short_case;
  const fs::path run_dir = dir / "run";
  ASSERT_EQ(run_blocking("run " + case_file.string() + " --method ib --quiet --out " + run_dir.string()), 0);
  const std::string used = slurp(run_dir / "case.used.toml");
  std::string other = used;
  other.replace(other.find("kb = \"5e-10 J/m\""), 16, "kb = \"5e-9 J/m\"");
  std::ofstream(run_dir / "case.used.toml") << other;
  EXPECT_EQ(run_blocking("run --resume " + run_dir.string() + " --quiet"), 1);
  std::ofstream(run_dir / "case.used.toml") << used;
  EXPECT_EQ(run_blocking("run --resume " + run_dir.string() + " --quiet"), 0);  // the right case resumes (at its end)
  // An SPH checkpoint is not an IB one.
  EXPECT_EQ(run_blocking("run --resume " + run_dir.string() + " --method sph --quiet"), 1);
}
#endif

TEST(Resume, CorruptOrForeignCheckpointsAreRefused) {
  const fs::path dir = fresh("refuse");
  const fs::path case_file = dir / "case.toml";
  std::string short_case = kCase;
  short_case.replace(short_case.find("0.04 ms"), 7, "0.002 ms");
  std::ofstream(case_file) << short_case;
  const fs::path run_dir = dir / "run";
  ASSERT_EQ(run_blocking("run " + case_file.string() + " --quiet --out " + run_dir.string()), 0);
  const std::string good = slurp(run_dir / "checkpoint.h5");

  // Another case: the same folder with a changed case.used.toml.
  const std::string used = slurp(run_dir / "case.used.toml");
  std::string other = used;
  other.replace(other.find("kb = \"5e-10 J/m\""), 16, "kb = \"5e-09 J/m\"");
  std::ofstream(run_dir / "case.used.toml") << other;
  EXPECT_EQ(run_blocking("run --resume " + run_dir.string() + " --quiet"), 1);
  std::ofstream(run_dir / "case.used.toml") << used;

  // A truncated checkpoint, one with a byte changed in its HDF5 part, one
  // without its rbcflow header (as rbcflow 0.2.0 wrote them): each refused by
  // the header check before HDF5 parses the file, with the reason.
  const std::string resume = "run --resume " + run_dir.string() + " --quiet";
  auto message = [&] {
    const std::string log = (dir / "resume.log").string();
    EXPECT_EQ(std::system((std::string(RBC_BINARY) + " " + resume + " > " + log + " 2>&1").c_str()) >> 8, 1);
    return slurp(log);
  };
  ASSERT_EQ(good.substr(0, 17), "rbcflow record 1\n");
  std::ofstream(run_dir / "checkpoint.h5", std::ios::binary) << good.substr(0, good.size() / 3);
  EXPECT_NE(message().find("checkpoint.h5: damaged: its contents"), std::string::npos);
  std::string flipped = good;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x10);
  std::ofstream(run_dir / "checkpoint.h5", std::ios::binary) << flipped;
  EXPECT_NE(message().find("checkpoint.h5: damaged: its contents"), std::string::npos);
  std::ofstream(run_dir / "checkpoint.h5", std::ios::binary) << good.substr(512);
  EXPECT_NE(message().find("without an rbcflow record header"), std::string::npos);
  std::ofstream(run_dir / "checkpoint.h5", std::ios::binary) << good;
  EXPECT_EQ(run_blocking(resume), 0) << "the undamaged checkpoint still resumes";
  // No checkpoint at all.
  fs::remove(run_dir / "checkpoint.h5");
  EXPECT_EQ(run_blocking("run --resume " + run_dir.string() + " --quiet"), 1);
}

}  // namespace
