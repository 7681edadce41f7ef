#pragma once
/// \file
/// \brief The rbcflow version and the git commit it was built from.

#include <string>
#include <string_view>

namespace rbc {

/// \brief The release version, "MAJOR.MINOR.PATCH" (the CMake project version).
[[nodiscard]] std::string_view version();

/// \brief The git commit the binary was built from (12 hex digits, "-dirty" with local
/// edits), or "unknown" when built outside a git work tree.
[[nodiscard]] std::string_view git_commit();

/// \brief "rbcflow 0.2.0 (commit 0123456789ab)": the one line every output file carries.
[[nodiscard]] inline std::string version_line() {
  return "rbcflow " + std::string(version()) + " (commit " + std::string(git_commit()) + ")";
}

}  // namespace rbc
