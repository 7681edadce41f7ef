#pragma once
/// \file
/// \brief Shape metrics of a membrane ring (MODEL.md §5).

#include <rbc/membrane/terms.hpp>

#include <algorithm>
#include <functional>
#include <optional>
#include <utility>

namespace rbc::membrane {

/// \brief Signed area of the polygon (positive for counter-clockwise order).
[[nodiscard]] double area(const Nodes& x);
/// \brief Sum of the spring lengths.
[[nodiscard]] double perimeter(const Nodes& x);
/// \brief Area centroid of the polygon.
[[nodiscard]] Eigen::Vector2d centroid(const Nodes& x);
/// \brief x-extent (max − min), the cell "length" l.
[[nodiscard]] double length_x(const Nodes& x);
/// \brief y-extent (max − min), the cell "height" d.
[[nodiscard]] double height_y(const Nodes& x);
/// \brief Deformation index DI = l / d.
[[nodiscard]] double deformation_index(const Nodes& x);
/// \brief Mean of the node velocities.
[[nodiscard]] Eigen::Vector2d mean_velocity(const Nodes& v);
/// \brief Smallest value of a signed distance to the wall over the nodes
/// (positive in the fluid): the gap between membrane and wall.
[[nodiscard]] double min_wall_distance(const Nodes& x,
                                       const std::function<double(const Eigen::Vector2d&)>& signed_distance);
/// \brief Total length of the polygon's interior along the horizontal line y = c
/// (the cell's thickness along x at height c; 0 if the line misses it).
[[nodiscard]] double thickness_at(const Nodes& x, double c);

/// \brief The first pair of non-adjacent segments (k, k+1) and (l, l+1) of
/// the closed ring that cross, as (k, l) with k < l, or none: a membrane that
/// intersects itself. O(N²) (88 nodes: 3 700 pairs).
[[nodiscard]] std::optional<std::pair<int, int>> self_intersection(const Nodes& x);

/// \brief Where the perpendicular from r = (rx, ry) meets the segment from
/// the origin to e = (ex, ey), as the segment's parameter, clamped to [0, 1].
[[nodiscard]] inline double segment_parameter(double rx, double ry, double ex, double ey) {
  return std::clamp((rx * ex + ry * ey) / (ex * ex + ey * ey), 0.0, 1.0);
}

/// \brief The measured shape and motion of a cell (MODEL.md §5).
struct CellMetrics {
  Eigen::Vector2d centroid{0.0, 0.0};  ///< area centroid, x unwrapped
  double di = 0.0, length = 0.0, height = 0.0;
  double u_cell = 0.0;  ///< mean x-velocity of the nodes
  double area = 0.0, perimeter = 0.0;
  double gap = 0.0;  ///< smallest node–wall distance
};

/// \brief Measures the ring `x` moving with mean x-velocity `u_cell`;
/// `signed_distance` is the channel's (positive in the fluid).
[[nodiscard]] CellMetrics measure_cell(const Nodes& x, double u_cell,
                                       const std::function<double(const Eigen::Vector2d&)>& signed_distance);

}  // namespace rbc::membrane
