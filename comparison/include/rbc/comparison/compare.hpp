#pragma once
/// \file
/// \brief SPH against IB on the same case: both runs' time series resampled
/// onto common times, their differences, and what each cost.

#include <rbc/cases/channel.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>

namespace rbc::comparison {

/// \brief Reads `sph_dir` and `ib_dir` (run folders of the output contract),
/// writes `out/comparison.csv` (t_s, di_sph, di_ib, centroid_x_sph_m,
/// centroid_x_ib_m, u_cell_sph_mps, u_cell_ib_mps) on the times both cover
/// (the SPH samples, the IB series interpolated linearly), and returns the
/// numbers of comparison.json: max and RMS DI difference over time and over
/// centroid position, peak DI and its time and position per method, transit
/// time through the stenosis per method, wall time per method; and the DI(t)
/// difference split into timing (IB's DI where SPH's cell is, less IB's DI at
/// that time) and shape (SPH's DI less IB's at the same place), their RMS and
/// correlation (di_timing_rms_difference, di_shape_rms_difference,
/// di_timing_shape_correlation), and SPH's centroid less IB's at the end
/// (centroid_x_difference_at_end_m). Throws
/// std::runtime_error naming the file when a folder lacks what is needed.
[[nodiscard]] nlohmann::json compare_runs(const std::filesystem::path& sph_dir, const std::filesystem::path& ib_dir,
                                          const cases::ChannelGeometry& channel, const std::filesystem::path& out);

}  // namespace rbc::comparison
