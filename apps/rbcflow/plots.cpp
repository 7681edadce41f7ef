#include "commands.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string_view>

#include <sys/wait.h>

namespace rbc::app {

namespace {
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

const Resources& resources() {
  static const Resources r = [] {
    namespace fs = std::filesystem;
    Resources out;
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) return out;
    const fs::path bin = exe.parent_path();
    const fs::path share = bin.parent_path() / "share" / "rbcflow";
    if (fs::is_directory(share / "tools", ec)) {
      out = {share / "tools", bin.parent_path() / "libexec" / "rbcflow", share / "cases", true};
    } else if (std::ifstream in(bin / "rbcflow-build-tree.txt"); in) {
      for (std::string line; std::getline(in, line);) {
        const auto eq = line.find('=');
        if (eq == std::string::npos) continue;
        const std::string_view key = std::string_view(line).substr(0, eq);
        const fs::path value(line.begin() + static_cast<std::ptrdiff_t>(eq) + 1, line.end());
        if (key == "tools") out.tools = value;
        if (key == "bench") out.bench = value;
        if (key == "cases") out.cases = value;
      }
    }
    for (fs::path* p : {&out.tools, &out.bench, &out.cases}) {
      if (!p->empty() && !fs::is_directory(*p, ec)) p->clear();
    }
    return out;
  }();
  return r;
}

int run_program(const std::vector<std::string>& argv) {
  std::string cmd;
  for (const auto& a : argv) {
    if (!cmd.empty()) cmd += ' ';
    cmd += shell_quote(a);
  }
  const int rc = std::system(cmd.c_str());
  if (rc == -1) return 1;
  if (WIFEXITED(rc)) return WEXITSTATUS(rc);
  return WIFSIGNALED(rc) ? 128 + WTERMSIG(rc) : 1;
}

bool run_plot_script(const std::string& script, const std::vector<std::string>& args) {
  const std::string python = RBC_PYTHON;
  if (python.empty()) {
    std::fprintf(stderr,
                 "warning: no Python with matplotlib was found at configure time; PNG plots skipped "
                 "(apt-get install python3-matplotlib and reconfigure)\n");
    return false;
  }
  if (resources().tools.empty()) {
    std::fprintf(stderr, "warning: the plot scripts were not found beside this rbcflow; PNG plots skipped\n");
    return false;
  }
  std::string cmd = shell_quote(python) + " " + shell_quote((resources().tools / script).string());
  for (const auto& a : args) {
    cmd += ' ';
    cmd += shell_quote(a);
  }
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::fprintf(stderr, "warning: plotting failed (%s exited with %d); the data files are complete\n", script.c_str(),
                 rc);
    return false;
  }
  return true;
}

}  // namespace rbc::app
