#include "commands.hpp"

#include <cstdio>
#include <cstdlib>

#include <sys/wait.h>

namespace rbc::app {

namespace {
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

int run_program(const std::vector<std::string>& argv) {
  std::string cmd;
  for (const auto& a : argv) cmd += (cmd.empty() ? "" : " ") + shell_quote(a);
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
  std::string cmd = shell_quote(python) + " " + shell_quote(std::string(RBC_TOOLS_DIR) + "/" + script);
  for (const auto& a : args) cmd += " " + shell_quote(a);
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::fprintf(stderr, "warning: plotting failed (%s exited with %d); the data files are complete\n", script.c_str(),
                 rc);
    return false;
  }
  return true;
}

}  // namespace rbc::app
