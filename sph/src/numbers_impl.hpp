#pragma once
// Inside the SPH solver: the numbers of a scene for a channel already built.

#include <rbc/cases/channel.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/sph/numbers.hpp>

namespace rbc::sph {

/// \brief Spacing, smoothing length, sound speed and step bounds of the scene in
/// channel `g` (everything but the particle counts and mass).
[[nodiscard]] SphNumbers derive_numbers(const cases::Scene& s, const cases::ChannelGeometry& g);

}  // namespace rbc::sph
