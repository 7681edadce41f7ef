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

/// \brief What a run of the scene needs, from formulas (no mesh, no MPI):
/// cells of the uniform mesh, plus those the membrane band adds at its peak
/// (in the throat, where the mapped cells are smallest); unknowns of
/// Taylor–Hood Q(k)/Q(k−1); memory and throughput as measured on study A
/// (docs/BENCHMARKS.md). Throws cases::CaseError for a scene the IB reference
/// does not model.
[[nodiscard]] cases::Estimate estimate(const cases::Scene& scene);

}  // namespace rbc::ib
