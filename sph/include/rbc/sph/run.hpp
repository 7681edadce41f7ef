#pragma once
/// \file
/// \brief A complete SPH run of a scene with the shared output contract
/// (io/contract.hpp): case.used.toml, timeseries.csv, fields.h5 + fields.xdmf,
/// profile.csv, summary.json and PNG plots.

#include <rbc/cases/scene.hpp>
#include <rbc/io/run_support.hpp>


namespace rbc::sph {

using io::RunOptions;
using io::RunResult;

/// \brief Runs the scene to time.end. Never throws for a numerical failure: a
/// blow-up gives status "unstable", a message saying what, where and when, and
/// the last good state in last_good.h5/.xdmf and last_good_checkpoint.h5.
/// Checkpoints (checkpoint.h5, atomic) are written every
/// output.checkpoint_interval, at the end, and on SIGINT/SIGTERM, which stop
/// the run with status "interrupted". Throws std::runtime_error for a
/// checkpoint that cannot be resumed (corrupt, other version, other case).
[[nodiscard]] RunResult run(const cases::Scene& scene, const RunOptions& options);

}  // namespace rbc::sph
