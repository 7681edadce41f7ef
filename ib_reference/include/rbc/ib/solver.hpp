#pragma once
/// \file
/// \brief The immersed-boundary reference (MODEL.md §7): unsteady Stokes /
/// Navier–Stokes with Taylor–Hood elements on the body-fitted channel mesh,
/// the shared membrane as a Lagrangian ring of point forces.
///
/// One time step (backward Euler, matrix A = ρ/Δt M + μ K with the pressure
/// coupling, factorised by MUMPS):
///
///   (A − c Δt Jᵀ H J) uⁿ⁺¹ = ρ/Δt M uⁿ − ρ (uⁿ·∇)uⁿ + f + Jᵀ F(Xⁿ),
///   Xⁿ⁺¹ = Xⁿ + Δt J uⁿ⁺¹,
///
/// where J interpolates the velocity at the membrane nodes (Jᵀ spreads their
/// forces: the two are adjoint, so the membrane's power equals the fluid's),
/// F are the library's membrane forces and H = ∂F/∂X their Jacobian
/// (stretching and bending; the area term stays explicit). c = 1 is the
/// semi-implicit coupling: F(Xⁿ⁺¹) ≈ F(Xⁿ) + H (Xⁿ⁺¹ − Xⁿ), a linearised
/// backward Euler step of the membrane, stable at steps far above the
/// explicit limit Δt ~ μ h /(K_l/l0). c = 0 is the explicit coupling, whose
/// matrix never changes and is factorised once. The convective term, when
/// asked for, is explicit (Re ≈ 1 here). F also holds the explicit contact
/// forces (shared_membrane's contact law): between cells, and between every
/// node and the walls when ib.wall_contact is on (the default).

#include <rbc/cases/channel.hpp>
#include <rbc/cases/failure.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/ib/estimate.hpp>
#include <rbc/membrane/membrane.hpp>

#include <mpi.h>
#include <Eigen/Core>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace rbc::ib {

struct FlowDiagnostics {
  double u_max = 0.0;           ///< largest speed at the velocity nodes, m/s
  double u_mean = 0.0;          ///< mean x-velocity over the fluid domain, m/s
  double kinetic_energy = 0.0;  ///< ½ ρ ∫|u|² dA, J/m
  double divergence_l2 = 0.0;   ///< ‖div u‖ over the domain, 1/s · m
};

/// \brief Mesh and step sizes actually used.
struct IbNumbers {
  unsigned cells = 0;
  unsigned long long dofs = 0;
  double h_min = 0.0;        ///< smallest cell diameter, m
  double dt = 0.0;           ///< s
  double dt_explicit = 0.0;  ///< μ h_min / (K_l/l0): explicit coupling's scale, s
  int degree = 2;
  int ranks = 1;
};

/// \brief A failed step: what and where (membrane node or position) in
/// `what`, and when.
using Failure = cases::Failure;

/// \brief Everything a run needs to continue as if never stopped: time,
/// membrane, the velocity–pressure solution and the history of the refined
/// band (the node positions at each re-fit, replayed on restore so that the
/// mesh and its cell order are the original's). On the same number of MPI
/// ranks the unknowns are numbered as before and the solution is restored by
/// index (the continued run is the same computation, bit for bit); on another
/// number each velocity unknown is found by its component and support point
/// (the continued run then agrees to round-off).
struct SolverState {
  double time = 0.0;
  long steps = 0;
  membrane::Nodes x, v;                      ///< node positions and velocities (empty without a cell)
  membrane::Nodes x_at_adapt;                ///< positions at the last band fit
  std::vector<membrane::Nodes> band_fits;    ///< positions at each re-fit, in order
  std::vector<double> solution;              ///< all unknowns (complete on rank 0 only)
  std::vector<double> support_x, support_y;  ///< each unknown's support point, m (rank 0 only)
  std::vector<double> component;             ///< each unknown's component: 0, 1 velocity, 2 pressure (rank 0 only)
  unsigned long long dofs = 0;
  int ranks = 1;
};

/// \brief Files of one field snapshot (write_fields).
struct FieldFiles {
  std::string pvtu;        ///< the PVTU record's file name (in the directory)
  std::string xdmf_entry;  ///< this snapshot's <Grid> element for an XDMF time series
};

class Solver {
 public:
  /// \param comm all ranks that share the mesh (every rank calls every method)
  Solver(const cases::Scene& scene, MPI_Comm comm);
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  /// \brief One time step; returns the failure when the step went wrong (the
  /// state is then the one before the step).
  std::optional<Failure> step();

  [[nodiscard]] double time() const;
  [[nodiscard]] long steps() const;
  [[nodiscard]] const IbNumbers& numbers() const;
  [[nodiscard]] const cases::ChannelGeometry& channel() const;
  /// \brief Membrane node positions (x unwrapped), or nullptr without a cell.
  [[nodiscard]] const membrane::Nodes* cell() const;
  /// \brief Every cell's nodes, in the scene's order (cell() is the first).
  [[nodiscard]] std::vector<const membrane::Nodes*> cells() const;
  /// \brief Every cell's mean node x-velocity over the last step.
  [[nodiscard]] std::vector<double> cell_velocities() const;
  /// \brief Velocity of the membrane nodes over the last step.
  [[nodiscard]] const membrane::Nodes& node_velocity() const;
  [[nodiscard]] double factorisation_seconds() const;  ///< wall time spent in LU so far
  [[nodiscard]] long factorisations() const;
  [[nodiscard]] int adaptations() const;  ///< times the refined band was re-fitted

  /// Collective.
  [[nodiscard]] FlowDiagnostics diagnostics() const;
  /// Collective: the velocity at a point of the channel (x wrapped).
  [[nodiscard]] Eigen::Vector2d probe_velocity(const Eigen::Vector2d& q) const;
  /// \brief Replaces the constant driving by a body force per volume f(x, y)
  /// (N/m³), e.g. for a manufactured solution. Collective.
  void set_body_force(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& f);
  /// \brief Replaces the membrane's node positions (same node count). Collective.
  void set_cell(const membrane::Nodes& x);
  /// \brief ‖u_h − u‖ over the domain (L2, m²/s). Collective.
  [[nodiscard]] double velocity_error_l2(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& exact) const;

  /// Collective: velocity and pressure on the mesh as VTU (+PVTU) and as
  /// HDF5 (`name_NNNNN.h5`); returns the file names and the XDMF entry, which
  /// the caller collects into its time series (both open in ParaView).
  FieldFiles write_fields(const std::string& directory, const std::string& name, unsigned index);

  /// \brief The state to checkpoint. Collective; the solution is gathered on rank 0.
  [[nodiscard]] SolverState state() const;
  /// \brief Continues from a state of this scene (the solution complete on
  /// every rank). Collective. Throws std::runtime_error when the state does
  /// not fit (another mesh, an unknown without a match).
  void restore(const SolverState& s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rbc::ib
