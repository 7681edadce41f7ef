#pragma once
/// \file
/// \brief What an IB run of a scene needs and whether the IB reference models
/// it, from the scene alone: no deal.II, no MPI, nothing built.

#include <rbc/cases/resources.hpp>
#include <rbc/cases/scene.hpp>

namespace rbc::ib {

/// \brief Throws cases::CaseError for what the IB reference does not model
/// (a viscosity contrast, a moving wall); cheap, builds nothing.
void refuse_unsupported(const cases::Scene& scene);

/// \brief The smallest cell diameter (the longer diagonal, as
/// dealii::GridTools::minimal_cell_diameter measures it) of the channel mesh
/// after its global refinements, before any band: from the mesh's map alone,
/// (x, η) → (x, η h(x)/h1) on the uniform grid of make_channel_mesh.
[[nodiscard]] double smallest_cell_diameter(const cases::Scene& scene);

/// \brief How far from the walls every cell must start in an IB run: half
/// smallest_cell_diameter (the rule the IB run has applied since it placed
/// cells; `rbcflow check` applies the same).
[[nodiscard]] double wall_clearance(const cases::Scene& scene);

/// \brief What a run of the scene needs, from formulas (no mesh, no MPI):
/// cells of the uniform mesh, plus those the membrane band adds at its peak
/// (in the throat, where the mapped cells are smallest); unknowns of
/// Taylor–Hood Q(k)/Q(k−1); memory and throughput as measured on study A
/// (docs/BENCHMARKS.md). Throws cases::CaseError for a scene the IB reference
/// does not model.
[[nodiscard]] cases::Estimate estimate(const cases::Scene& scene);

}  // namespace rbc::ib
