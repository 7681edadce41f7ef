#pragma once
/// \file
/// \brief The channel geometry both solvers use: wall profile y = ±h(x)/2 and signed distance.

#include <rbc/cases/scene.hpp>

#include <Eigen/Core>

#include <vector>

namespace rbc::cases {

/// \brief One piece of the upper wall: a horizontal line or a circular arc.
struct WallPiece {
  enum class Kind { line, arc_centre_below, arc_centre_above };
  Kind kind = Kind::line;
  double x_begin = 0.0, x_end = 0.0;
  double y = 0.0;                    ///< line: its height
  Eigen::Vector2d centre{0.0, 0.0};  ///< arc: its centre
  double radius = 0.0;               ///< arc: its radius
};

/// \brief The symmetric channel of MODEL.md §4, periodic in x over [0, L).
///
/// The upper wall is a chain of lines and arcs (two tangent arcs per
/// transition, α = 2 atan(δ / L_t)); the lower wall is its mirror image.
class ChannelGeometry {
 public:
  /// Builds the profile; throws std::invalid_argument when the geometry is
  /// impossible (the case reader checks first and reports with the key).
  explicit ChannelGeometry(const ChannelParams& p);

  [[nodiscard]] double length() const { return length_; }
  [[nodiscard]] double inlet_height() const { return h1_; }
  [[nodiscard]] double throat_height() const { return h3_; }
  [[nodiscard]] double min_height() const { return h3_ < h1_ ? h3_ : h1_; }
  [[nodiscard]] bool is_stenosed() const { return stenosed_; }
  [[nodiscard]] double stenosis_start() const { return x_stenosis_begin_; }
  [[nodiscard]] double stenosis_end() const { return x_stenosis_end_; }
  [[nodiscard]] double throat_start() const { return x_throat_begin_; }
  [[nodiscard]] double throat_end() const { return x_throat_end_; }
  [[nodiscard]] double transition_length() const { return transition_; }
  [[nodiscard]] double entry_arc_angle() const { return alpha_in_; }     ///< α of the entry arcs, rad
  [[nodiscard]] const ChannelParams& params() const { return params_; }  ///< with derived radii

  /// \brief Half-height h(x)/2 of the channel at x (x wrapped periodically).
  [[nodiscard]] double half_height(double x) const;
  /// \brief Signed distance to the nearest wall: positive in the fluid.
  [[nodiscard]] double signed_distance(const Eigen::Vector2d& p) const;
  /// \brief The nearest wall point to p: `distance` is signed_distance(p), `normal` the unit
  /// normal of the wall there, pointing into the fluid, `point` the wall point itself (at p's
  /// periodic image nearest to it, not wrapped).
  struct WallFoot {
    double distance = 0.0;
    Eigen::Vector2d normal{0.0, 0.0};
    Eigen::Vector2d point{0.0, 0.0};
  };
  [[nodiscard]] WallFoot nearest_wall(const Eigen::Vector2d& p) const;
  /// \brief Wraps x into [0, L).
  [[nodiscard]] double wrap_x(double x) const;
  /// \brief Upper-wall outline sampled at `n` points (for plots).
  [[nodiscard]] std::vector<Eigen::Vector2d> upper_outline(int n) const;
  [[nodiscard]] const std::vector<WallPiece>& pieces() const { return pieces_; }

 private:
  [[nodiscard]] double distance_to_upper(const Eigen::Vector2d& p) const;

  ChannelParams params_;
  std::vector<WallPiece> pieces_;
  double length_ = 0.0, h1_ = 0.0, h3_ = 0.0, transition_ = 0.0, alpha_in_ = 0.0;
  bool stenosed_ = false;
  double x_stenosis_begin_ = 0.0, x_stenosis_end_ = 0.0, x_throat_begin_ = 0.0, x_throat_end_ = 0.0;
};

/// \brief Plane-Poiseuille peak velocity u_max = G H² / (8 μ).
[[nodiscard]] double poiseuille_u_max(double gradient, double height, double viscosity);

}  // namespace rbc::cases
