#pragma once
/// \file
/// \brief Membrane–membrane contact between different cells: one short-range
/// repulsion, the same law in every solver, so that membranes never cross.
///
/// Each node p of a ring is pushed off the nearest segment of every other
/// ring within `range`, with the force per unit depth
///
///   f = strength · (1 − d/range)² · r/d,   r = p − q, d = |r|,
///
/// q the segment's nearest point, q = (1 − t) b0 + t b1; the reaction −f is
/// shared by b0 and b1 as (1 − t) and t. The force is the gradient of the
/// energy strength · range/3 · (1 − d/range)³ (d the node's distance to the
/// other ring), conserves linear momentum exactly and angular momentum
/// wherever the foot point lies inside the segment, and vanishes with its
/// derivative at the range. Both directions count (a's nodes off b's
/// segments and b's off a's). Rings whose bounding boxes, grown by the
/// range, do not meet are never compared node by node.

#include <rbc/membrane/terms.hpp>

#include <functional>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

namespace rbc::membrane {

/// \brief The contact law's two constants.
struct ContactLaw {
  double range = 0.2e-6;   ///< m: no force beyond it
  double strength = 5e-4;  ///< N/m: the force at d = 0
};

/// \brief What one evaluation met.
struct ContactStats {
  int ring_pairs = 0;          ///< pairs of rings whose boxes met (compared node by node)
  int contacts = 0;            ///< node–ring contacts within the range
  double min_distance = -1.0;  ///< smallest node–ring distance among compared pairs (−1: none compared)
  double energy = 0.0;         ///< J/m
};

/// \brief The x-shift (a multiple of `period`) that brings ring b nearest to
/// ring a (by their bounding-box centres); 0 when period ≤ 0 (not periodic).
[[nodiscard]] double nearest_image_shift(const Nodes& a, const Nodes& b, double period);

/// \brief Smallest distance from a node of either ring to the other ring
/// (b shifted by `shift` in x). O(N_a N_b).
[[nodiscard]] double ring_distance(const Nodes& a, const Nodes& b, double shift = 0.0);

/// \brief The first segment (k, k+1) of a and (l, l+1) of b (shifted by
/// `shift` in x) that cross, as (k, l), or none.
[[nodiscard]] std::optional<std::pair<int, int>> ring_crossing(const Nodes& a, const Nodes& b, double shift = 0.0);

/// \brief True if point (px, py) lies inside the closed ring (even–odd rule).
[[nodiscard]] bool ring_contains(const Nodes& x, double px, double py);

/// \brief The x-shifts of ring b's periodic images that can come near ring a:
/// the nearest image and its two neighbours (period ≤ 0: b itself only).
[[nodiscard]] std::vector<double> near_image_shifts(const Nodes& a, const Nodes& b, double period);

/// \brief Smallest distance between ring a and any periodic image of ring b
/// (ring_distance over near_image_shifts), looking node by node only at
/// images whose bounding box comes nearer to a's than `within` and than the
/// best distance found so far; +inf when no image does.
[[nodiscard]] double periodic_ring_distance(const Nodes& a, const Nodes& b, double period,
                                            double within = std::numeric_limits<double>::infinity());

/// \brief The first crossing of ring a with a periodic image of ring b, as
/// ring_crossing reports it (segments (k, l)), or none.
[[nodiscard]] std::optional<std::pair<int, int>> periodic_ring_crossing(const Nodes& a, const Nodes& b, double period);

/// \brief True if ring a and a periodic image of ring b overlap: their
/// segments cross, or one lies inside the other.
[[nodiscard]] bool periodic_rings_overlap(const Nodes& a, const Nodes& b, double period);

/// \brief Adds the contact forces between every pair of rings x[i], x[j]
/// (nearest periodic image in x, period ≤ 0: none) to f[i], f[j] (sized as x).
ContactStats add_contact_forces(const std::vector<const Nodes*>& x, double period, const ContactLaw& law,
                                const std::vector<Nodes*>& f);

/// \brief Where a node stands against a wall, as the solver's geometry gives it:
/// its signed distance (positive in the fluid) and the wall's unit normal at
/// the nearest wall point, pointing into the fluid (the distance's gradient).
struct WallDistance {
  double distance = 0.0;
  Eigen::Vector2d normal{0.0, 0.0};
};

/// \brief The same law against a wall: the wall counts as the other ring.
/// Every node of x nearer than law.range to it gets f += strength (1 −
/// d/range)² n (d its signed distance, n the normal), the gradient of the
/// energy strength · range/3 · (1 − d/range)³; the wall takes the reaction.
/// `ring_pairs` is 0; `min_distance` is the smallest d of any node.
ContactStats add_wall_contact_forces(const Nodes& x, const std::function<WallDistance(const Eigen::Vector2d&)>& wall,
                                     const ContactLaw& law, Nodes& f);

}  // namespace rbc::membrane
