#pragma once
// The subcommands of rbcflow. Each returns the process exit code:
// 0 success, 1 runtime failure, 2 bad input, 3 numerically unstable run.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rbc::app {

enum ExitCode : int { ok = 0, failure = 1, bad_input = 2, unstable = 3 };

struct CaseArgs {
  std::string file;  // may be empty where a default case is allowed
  std::vector<std::string> overrides;
  std::optional<double> memory_gib;  // --memory-gib: the memory budget, over resources.memory_gib
};

int cmd_check(const CaseArgs& a);
int cmd_membrane_rest(const CaseArgs& a, const std::filesystem::path& out, bool plots);
int cmd_keys();

struct RunArgs {
  CaseArgs input;
  std::string method = "sph";
  std::filesystem::path out;
  bool plots = true;
  bool progress = true;
  bool resume = false;
};
int cmd_run(const RunArgs& a);
/// The method ("sph" or "ib") that wrote a checkpoint; "sph" when it cannot be
/// read (the run then reports why).
std::string method_of_checkpoint(const std::filesystem::path& file);

struct CompareArgs {
  RunArgs run;                            // case, overrides, out, plots, progress
  std::filesystem::path sph_dir, ib_dir;  // reuse these run folders instead of running
};
int cmd_compare(const CompareArgs& a);

/// `rbcflow bench NAME [ARGS...]`: runs one of the benchmark programs
/// (docs/BENCHMARKS.md, docs/STABILITY.md) and returns its exit code; no NAME
/// lists them. `self` is this rbcflow (the Python benchmarks drive it).
int cmd_bench(const std::string& name, const std::vector<std::string>& args, const std::string& self);

/// Runs a program (argv[0] a path) and returns its exit code (128 + N for a signal).
int run_program(const std::vector<std::string>& argv);

/// Runs tools/<script> with the plotting Python; false (with a warning) if none.
bool run_plot_script(const std::string& script, const std::vector<std::string>& args);

}  // namespace rbc::app
