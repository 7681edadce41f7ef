#pragma once
/// \file
/// \brief What a scene needs from the machine, estimated from formulas before
/// anything large is allocated, and the memory budget a run is held to.
///
/// Each method estimates its own scene (sph::estimate, ib::estimate); the
/// commands print the estimate (`rbcflow check`) and refuse, with exit 2, a
/// scene whose memory is beyond the budget before a run builds it. The budget
/// is half the machine's physical memory unless `--memory-gib` or the case key
/// `resources.memory_gib` raises (or lowers) it.

#include <rbc/cases/scene.hpp>

#include <optional>
#include <string>

namespace rbc::cases {

/// \brief One method's needs for one scene.
struct Estimate {
  std::string method;          ///< "sph", "ib"
  std::string counts;          ///< what is counted, e.g. "10370 fluid + 1380 wall particles"
  std::string unknown;         ///< the unit of `unknowns`: "particle", "unknown"
  double unknowns = 0.0;       ///< particles or degrees of freedom
  double bytes = 0.0;          ///< peak resident memory of the run, bytes
  double steps = 0.0;          ///< time steps to time.end
  double step_seconds = 0.0;   ///< wall time of the time loop at the measured throughput
  double setup_seconds = 0.0;  ///< before the first step (rest-shape relaxation, mesh, factorisation)
  std::string throughput;      ///< where the throughput figure comes from
  std::string size_keys;       ///< the keys that drive `unknowns`, for a refusal's message
};

/// \brief Physical memory of this machine, bytes (0 if unknown).
[[nodiscard]] double physical_memory_bytes();

/// \brief The budget a run is held to, bytes, and where it comes from.
struct Budget {
  double bytes = 0.0;
  std::string source;  ///< "half of this machine's 23.5 GiB", "--memory-gib 40", "resources.memory_gib = 40"
};

/// \brief `cli_gib` (the command line) wins over `resources.memory_gib`, which
/// wins over half the physical memory.
[[nodiscard]] Budget memory_budget(const Scene& scene, std::optional<double> cli_gib);

/// \brief A count as people read it: "10417" below ten million, "4.41e+08" above.
[[nodiscard]] std::string format_count(double n);

/// \brief "1.5 GiB", "240 MiB".
[[nodiscard]] std::string format_bytes(double bytes);

/// \brief Throws CaseError naming the size keys when the estimate is
/// beyond the budget.
void require_within_budget(const Scene& scene, const Estimate& e, const Budget& budget);

}  // namespace rbc::cases
