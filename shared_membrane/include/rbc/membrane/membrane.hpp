#pragma once
/// \file
/// \brief A membrane: the three energy terms over one ring of nodes.

#include <rbc/membrane/terms.hpp>

#include <optional>

namespace rbc::membrane {

/// \brief Physical parameters of the ring (MODEL.md §1), any consistent units.
struct MembraneParameters {
  int nodes = 88;            ///< N
  double kl = 5e-8;          ///< K_l
  double kb = 5e-10;         ///< K_b
  double ks = 1e-5;          ///< K_s
  double l0 = 0.2e-6;        ///< spring rest length
  double area_target = 0.0;  ///< s_e
};

/// \brief Energy and fold status of one force evaluation.
struct ForceEvaluation {
  double stretching = 0.0;
  double bending = 0.0;
  double area = 0.0;
  std::optional<FoldReport> fold;  ///< set when a turning angle passed the fold bound
  [[nodiscard]] double total() const { return stretching + bending + area; }
};

/// \brief The spring-network membrane: stretching + bending + area terms.
class Membrane {
 public:
  explicit Membrane(const MembraneParameters& p);

  /// \brief Total internal energy E_l + E_b + E_s.
  [[nodiscard]] double energy(const Nodes& x) const;
  /// \brief Overwrites `f` with F_i = −∂E/∂x_i for every node, in one pass.
  ForceEvaluation forces(const Nodes& x, Nodes& f) const;

  [[nodiscard]] const MembraneParameters& parameters() const { return params_; }
  [[nodiscard]] const StretchingTerm& stretching() const { return stretching_; }
  [[nodiscard]] const BendingTerm& bending() const { return bending_; }
  [[nodiscard]] const AreaTerm& area() const { return area_; }

 private:
  MembraneParameters params_;
  StretchingTerm stretching_;
  BendingTerm bending_;
  AreaTerm area_;
};

/// \brief N nodes on a circle of the given radius and centre, node 0 at angle `phase`.
[[nodiscard]] Nodes circle(int n, double radius, const Eigen::Vector2d& centre = Eigen::Vector2d::Zero(),
                           double phase = 0.0);

}  // namespace rbc::membrane
