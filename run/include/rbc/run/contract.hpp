#pragma once
/// \file
/// \brief The output contract both methods write and the comparison reads:
/// file names, time-series columns and summary keys, defined once.

#include <string_view>

namespace rbc::run::contract {

// ---- files in a run folder
inline constexpr std::string_view case_used = "case.used.toml";
inline constexpr std::string_view timeseries = "timeseries.csv";
inline constexpr std::string_view summary = "summary.json";
inline constexpr std::string_view profile = "profile.csv";
inline constexpr std::string_view shapes = "shapes.csv";
inline constexpr std::string_view cells = "cells.csv";  // several cells: one row per cell per sample

// ---- timeseries.csv columns (SI)
namespace col {
inline constexpr std::string_view t = "t_s";
inline constexpr std::string_view dt = "dt_s";
inline constexpr std::string_view u_max = "u_max_mps";
inline constexpr std::string_view u_mean = "u_mean_mps";
inline constexpr std::string_view kinetic_energy = "kinetic_energy";  // J/m (per unit depth)
inline constexpr std::string_view centroid_x = "centroid_x_m";
inline constexpr std::string_view centroid_y = "centroid_y_m";
inline constexpr std::string_view di = "di";
inline constexpr std::string_view length = "length_m";
inline constexpr std::string_view height = "height_m";
inline constexpr std::string_view u_cell = "u_cell_mps";
inline constexpr std::string_view area = "area_m2";
inline constexpr std::string_view perimeter = "perimeter_m";
inline constexpr std::string_view gap = "gap_m";
// several cells: cells.csv's own, and the time series' ensemble columns
inline constexpr std::string_view cell = "cell";
inline constexpr std::string_view nearest_cell = "nearest_cell_m";
inline constexpr std::string_view di_mean = "di_mean";
inline constexpr std::string_view di_max = "di_max";
inline constexpr std::string_view nearest_cell_min = "nearest_cell_min_m";
inline constexpr std::string_view cell_free_top = "cell_free_layer_top_m";
inline constexpr std::string_view cell_free_bottom = "cell_free_layer_bottom_m";
}  // namespace col

// ---- summary.json keys
namespace key {
inline constexpr std::string_view status = "status";  // "completed", "unstable", "interrupted"
inline constexpr std::string_view method = "method";  // "sph" or "ib"
inline constexpr std::string_view wall_time = "wall_time_s";
inline constexpr std::string_view steps = "steps";
inline constexpr std::string_view particles = "particles";  // SPH: moving particles
inline constexpr std::string_view dofs = "dofs";            // IB: finite-element unknowns
inline constexpr std::string_view particle_steps_per_s = "particle_steps_per_s";
inline constexpr std::string_view u_max = "u_max_mps";
inline constexpr std::string_view t_end = "t_end_s";
}  // namespace key

}  // namespace rbc::run::contract
