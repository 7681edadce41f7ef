#pragma once
/// \file
/// \brief From the scene's cell to the shared membrane library: parameters,
/// rest shape, and its placement in the channel (MODEL.md §1).

#include <rbc/cases/channel.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/rest_shape.hpp>

namespace rbc::cases {

/// \brief Membrane parameters of the scene's cell (s_e = area_ratio · π R0²).
[[nodiscard]] membrane::MembraneParameters membrane_parameters(const MembraneSpec& m);

/// \brief The relaxed rest shape, long axis along y, centroid at the origin.
[[nodiscard]] membrane::RestShapeResult relaxed_cell(const MembraneSpec& m);

/// \brief The rest shape placed at (x0, y0); throws CaseError when it does not
/// fit the channel there with at least `clearance` to each wall.
[[nodiscard]] membrane::Nodes placed_cell(const Scene& scene, const ChannelGeometry& channel, double clearance,
                                          membrane::RestShapeResult* rest_out = nullptr);

}  // namespace rbc::cases
