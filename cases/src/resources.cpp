#include <rbc/cases/reader.hpp>
#include <rbc/cases/resources.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace rbc::cases {

double physical_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page = sysconf(_SC_PAGESIZE);
  return pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0.0;
}

std::string format_count(double n) {
  char buf[32];
  std::snprintf(buf, sizeof buf, n < 1e7 ? "%.0f" : "%.3g", n);
  return buf;
}

std::string format_bytes(double bytes) {
  char buf[64];
  if (!std::isfinite(bytes)) return "an unbounded amount";
  if (bytes >= 0x1p30) {
    std::snprintf(buf, sizeof buf, "%.3g GiB", bytes / 0x1p30);
  } else {
    std::snprintf(buf, sizeof buf, "%.3g MiB", bytes / 0x1p20);
  }
  return buf;
}

Budget memory_budget(const Scene& scene, std::optional<double> cli_gib) {
  char buf[128];
  if (cli_gib && *cli_gib > 0.0) {
    std::snprintf(buf, sizeof buf, "--memory-gib %g", *cli_gib);
    return {*cli_gib * 0x1p30, buf};
  }
  if (scene.resources.memory_gib > 0.0) {
    std::snprintf(buf, sizeof buf, "resources.memory_gib = %g", scene.resources.memory_gib);
    return {scene.resources.memory_gib * 0x1p30, buf};
  }
  const double phys = physical_memory_bytes();
  if (phys <= 0.0) return {16.0 * 0x1p30, "a 16 GiB default (this machine's memory is unknown)"};
  return {0.5 * phys, "half of this machine's " + format_bytes(phys)};
}

void require_within_budget(const Scene& scene, const Estimate& e, const Budget& budget) {
  if (e.bytes <= budget.bytes) return;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "the %s run needs about %s for %s, beyond the memory budget of %s (%s); refine less, or raise "
                "the budget with --memory-gib or resources.memory_gib if the machine has the memory",
                e.method.c_str(), format_bytes(e.bytes).c_str(), e.counts.c_str(), format_bytes(budget.bytes).c_str(),
                budget.source.c_str());
  throw CaseError(scene.source_file, 0, e.size_keys, buf);
}

}  // namespace rbc::cases
