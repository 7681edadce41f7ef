#pragma once
/// \file
/// \brief From the scene's cell to the shared membrane library: parameters,
/// rest shape, and its placement in the channel (MODEL.md §1).

#include <rbc/cases/channel.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/rest_shape.hpp>

#include <string>
#include <vector>

namespace rbc::cases {

/// \brief Membrane parameters of the scene's cell (s_e = area_ratio · π R0²).
[[nodiscard]] membrane::MembraneParameters membrane_parameters(const MembraneSpec& m);

/// \brief What relaxing the rest shape will take, predicted without relaxing:
/// FIRE's iterations grow as N², ~6.67 N² (measured with MODEL.md's stiffnesses,
/// l0 = 2π R0 / N and the default tolerance: 48 724 at N = 88, 219 162 at 176,
/// 821 991 at 352, all within 6 % of the law; 1000 nodes did not converge
/// within the 2e6 cap), each costing ~5e-8 s per node.
struct RestShapeCost {
  double iterations = 0.0;  ///< predicted to converge (may exceed the cap)
  double seconds = 0.0;     ///< wall time of the iterations actually run (capped)
  int cap = 0;              ///< the iteration cap of the relaxation
};
[[nodiscard]] RestShapeCost rest_shape_cost(const MembraneSpec& m);

/// \brief Throws CaseError (key membrane.nodes) when the relaxation is
/// predicted to need over twice its iteration cap: it would run for the
/// predicted time and then fail.
void require_relaxable(const Scene& scene);

/// \brief The relaxed rest shape, long axis along y, centroid at the origin
/// (a Phase: a long relaxation shows its progress).
[[nodiscard]] membrane::RestShapeResult relaxed_cell(const MembraneSpec& m);

/// \brief One cell as placed in the channel.
struct PlacedCell {
  MembraneSpec spec;      ///< its membrane (x0, y0: its centroid)
  membrane::Nodes nodes;  ///< the relaxed rest shape there (x unwrapped, x0 in [0, L))
  double rest_height = 0.0, rest_length = 0.0;
  std::string key;  ///< the key that places it ("membrane.x0", "cells[2].x0", "cell_layout.spacing", ...)
};

/// \brief The single [membrane] cell's rest shape placed at (x0, y0), with
/// its relaxation (`check`; the clearances are require_wall_clearance's).
[[nodiscard]] PlacedCell placed_cell(const Scene& scene, membrane::RestShapeResult* rest_out = nullptr);

/// \brief The smallest distance from the nodes to a wall.
[[nodiscard]] double wall_gap(const ChannelGeometry& channel, const membrane::Nodes& nodes);

/// \brief How many cells the scene holds ([[cells]], [cell_layout] or the one [membrane]; 0 without).
[[nodiscard]] int cell_count(const Scene& scene);

/// \brief Every cell of the scene relaxed (once per distinct membrane) and
/// placed: [[cells]] where they say, a train or a seeded random placement
/// from [cell_layout], or the single [membrane] cell. Throws CaseError, naming
/// the key, for a cell within `wall_clearance` of a wall, two cells nearer
/// than contact.range (in any periodic image), or a random layout whose cells
/// do not all fit.
[[nodiscard]] std::vector<PlacedCell> place_cells(const Scene& scene, const ChannelGeometry& channel,
                                                  double wall_clearance);

/// \brief Throws the CaseError place_cells(scene, channel, wall_clearance)
/// throws for a cell too near a wall, given the cells it placed (with any
/// smaller clearance): a random layout whose cell_layout.wall_clearance is
/// below `wall_clearance`, or the first cell within it of a wall. So `check`
/// tells, for each method's clearance, what a run by that method would say.
void require_wall_clearance(const Scene& scene, const ChannelGeometry& channel, const std::vector<PlacedCell>& cells,
                            double wall_clearance);

/// \brief The channel's area over one period (m² per unit depth).
[[nodiscard]] double channel_area(const ChannelGeometry& channel);

}  // namespace rbc::cases
