// libFuzzer target for the case reader: any byte string, with or without
// --set overrides, must either give a Scene or a CaseError, never a crash, a
// hang, another exception, or undefined behaviour (built with ASan + UBSan);
// an accepted scene's resource estimates (SPH and IB) follow, under the same rules.
#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/cases/resources.hpp>
#include <rbc/ib/estimate.hpp>
#include <rbc/sph/numbers.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  // Bytes after a form feed are taken as one override each line ("key=value").
  const std::size_t ff = all.find('\f');
  const std::string_view text = all.substr(0, ff);
  std::vector<std::string> overrides;
  if (ff != std::string_view::npos) {
    std::string_view rest = all.substr(ff + 1);
    while (!rest.empty() && overrides.size() < 8) {
      const std::size_t nl = rest.find('\n');
      overrides.emplace_back(rest.substr(0, nl));
      if (nl == std::string_view::npos) break;
      rest.remove_prefix(nl + 1);
    }
  }
  try {
    const rbc::cases::Scene s = rbc::cases::read_case_text(text, "fuzz.toml", overrides);
    // A scene that was accepted must also be writable and read back, to the
    // same values (case.used.toml reproduces the run): the text is a fixed point.
    const std::string used = rbc::cases::to_case_toml(s);
    if (rbc::cases::to_case_toml(rbc::cases::read_case_text(used, "fuzz.used.toml")) != used) __builtin_trap();
    // What an accepted scene needs is estimated from formulas, never by
    // building (libFuzzer's -malloc_limit_mb catches an estimate that
    // allocates), and is never NaN. A refusal is a CaseError, as above.
    rbc::cases::require_relaxable(s);
    const rbc::cases::Estimate sph = rbc::sph::estimate(s);
    if (std::isnan(sph.bytes) || std::isnan(sph.steps) || std::isnan(sph.unknowns)) __builtin_trap();
    try {
      const rbc::cases::Estimate ib = rbc::ib::estimate(s);
      if (std::isnan(ib.bytes) || std::isnan(ib.steps) || std::isnan(ib.unknowns)) __builtin_trap();
    } catch (const rbc::cases::CaseError&) {
      // a scene the IB reference does not model; SPH's estimate stands
    }
    rbc::cases::require_within_budget(s, sph, rbc::cases::memory_budget(s, std::nullopt));
  } catch (const rbc::cases::CaseError&) {
    // The expected outcome for bad input.
  }
  return 0;
}
