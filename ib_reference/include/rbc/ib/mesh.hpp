#pragma once
/// \file
/// \brief The body-fitted finite-element mesh of the channel (MODEL.md §4).
///
/// The mesh is a structured grid of the rectangle [0, L] × [−h1/2, h1/2]
/// mapped by (x, η) → (x, η · h(x)/h1): every vertical grid line spans the
/// channel from wall to wall. The same map is attached as a deal.II chart
/// manifold to every cell, so refinement and the higher-order mapping place
/// their new points on the exact arcs of the stenosis, not on a staircase.

#include <rbc/cases/channel.hpp>

#include <deal.II/distributed/tria.h>
#include <deal.II/grid/manifold.h>

#include <memory>

namespace rbc::ib {

/// Boundary ids of the channel mesh.
enum BoundaryId : unsigned int { inlet = 0, outlet = 1, bottom_wall = 2, top_wall = 3 };

/// \brief The map (x, η) → (x, η h(x)/h1) as a chart manifold.
class ChannelChart final : public dealii::ChartManifold<2, 2, 2> {
 public:
  explicit ChannelChart(const cases::ChannelGeometry& g) : g_(g) {}
  [[nodiscard]] std::unique_ptr<dealii::Manifold<2, 2>> clone() const override {
    return std::make_unique<ChannelChart>(g_);
  }
  [[nodiscard]] dealii::Point<2> pull_back(const dealii::Point<2>& p) const override;
  [[nodiscard]] dealii::Point<2> push_forward(const dealii::Point<2>& c) const override;
  [[nodiscard]] dealii::DerivativeForm<1, 2, 2> push_forward_gradient(const dealii::Point<2>& c) const override;

 private:
  cases::ChannelGeometry g_;
};

/// \brief Coarse mesh with `cells_across` cells over the inlet height and
/// square-ish cells along x, the chart manifold attached (id 0), then
/// `refinement` global refinements. `periodic` couples inlet and outlet
/// faces (before refinement, as p4est requires).
void make_channel_mesh(dealii::parallel::distributed::Triangulation<2>& tria, const cases::ChannelGeometry& g,
                       int cells_across, int refinement, bool periodic);

}  // namespace rbc::ib
