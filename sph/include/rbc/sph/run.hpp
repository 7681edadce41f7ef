#pragma once
/// \file
/// \brief A complete SPH run of a scene, by the run driver (rbc/run/driver.hpp)
/// with the shared output contract: case.used.toml, timeseries.csv,
/// fields.h5 + fields.xdmf, profile.csv, summary.json and PNG plots.

#include <rbc/cases/scene.hpp>
#include <rbc/run/driver.hpp>

namespace rbc::sph {

/// \brief Runs the scene to time.end (see run::drive). A blow-up gives status
/// "unstable" and the last good state in last_good.h5/.xdmf and
/// last_good_checkpoint.h5.
[[nodiscard]] run::RunResult run(const cases::Scene& scene, const run::RunOptions& options);

}  // namespace rbc::sph
