#pragma once
/// \file
/// \brief The red blood cell inside the SPH fluid: membrane nodes are SPH
/// particles that also carry the forces of the shared membrane library.
///
/// The spring forces are far stiffer than anything in the fluid (the stretching
/// zigzag mode has ω² = 4 K_l / (m l0²), a period of ~1e-8 s for the source's
/// constants), so they are integrated with multiple time stepping (r-RESPA,
/// Tuckerman et al., JCP 97, 1992): the fluid step Δt kicks every particle with
/// its SPH force; inside it, the membrane nodes take n substeps of velocity
/// Verlet with the membrane force alone. The fluid pays nothing for the
/// membrane's stiffness; 88 nodes cost a few microseconds per substep.

#include <rbc/cases/channel.hpp>
#include <rbc/cases/scene.hpp>
#include <rbc/membrane/contact.hpp>
#include <rbc/membrane/jacobian.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/particles.hpp>

#include <Eigen/Core>

#include <optional>
#include <vector>

namespace rbc::sph {

using CellDiagnostics = membrane::CellMetrics;  ///< shape and motion of the cell (MODEL.md §5)

/// \brief The membrane and its nodes' place among the SPH particles.
class CellCoupling {
 public:
  /// \param nodes the placed rest shape (unwrapped coordinates)
  /// \param first_id particle id of node 0 (node k has id first_id + k)
  CellCoupling(const cases::MembraneSpec& spec, membrane::Nodes nodes, double particle_mass, double length,
               int first_id);

  [[nodiscard]] int node_count() const { return static_cast<int>(x_.cols()); }
  [[nodiscard]] const cases::MembraneSpec& spec() const { return spec_; }
  [[nodiscard]] int first_id() const { return first_id_; }
  /// \brief Unwrapped node positions.
  [[nodiscard]] const membrane::Nodes& positions() const { return x_; }
  /// \brief The step bound of the membrane alone: 1/ω_max (half the leapfrog limit 2/ω).
  [[nodiscard]] double dt_limit() const { return dt_limit_; }
  /// \brief A fold found at the last force evaluation, if any.
  [[nodiscard]] const std::optional<membrane::FoldReport>& fold() const { return fold_; }

  /// \brief Moves the nodes to `x` (unwrapped), recomputing the forces.
  void set_positions(const membrane::Nodes& x);
  /// \brief The membrane force at the current positions.
  [[nodiscard]] const membrane::Nodes& forces() const { return force_; }
  /// \brief Its exact Jacobian ∂F/∂x at the current positions (implicit integration).
  [[nodiscard]] membrane::ForceJacobian jacobian() const { return membrane::force_jacobian(membrane_, x_); }
  /// \brief Implicit integration: moves every node by its particle's
  /// displacement of this step (mx, my; x of the particles wrapped into
  /// [0, L)) and recomputes the forces.
  void drift(ParticleArrays& p);
  /// \brief Particle index of node k (valid after map_particles).
  [[nodiscard]] int particle_index(int k) const { return index_[static_cast<std::size_t>(k)]; }
  /// \brief Finds each node's particle index after the particles were sorted.
  void map_particles(const ParticleArrays& p, int n_moving);
  /// \brief The inner loop of r-RESPA: `substeps` velocity-Verlet steps of Δt/substeps
  /// with the membrane force, moving the node particles (x wrapped into [0, L)).
  /// Returns the largest node speed met.
  double advance(ParticleArrays& p, double dt, int substeps);

  /// \brief Several cells at once: the same inner loop, every cell's
  /// substep taken together so that the contact forces between them
  /// (membrane::add_contact_forces, period `length`) join each cell's
  /// membrane force. One cell: exactly advance().
  static double advance_all(std::vector<CellCoupling>& cells, ParticleArrays& p, double dt, int substeps,
                            const membrane::ContactLaw& law);
  /// \brief Adds the contact forces between the cells at their current
  /// positions to their forces (after set_positions or drift); nothing for one cell.
  static membrane::ContactStats add_contacts(std::vector<CellCoupling>& cells, const membrane::ContactLaw& law);

  /// \brief Mean x-velocity of the node particles.
  [[nodiscard]] double mean_velocity_x(const ParticleArrays& p) const;
  [[nodiscard]] CellDiagnostics diagnostics(const ParticleArrays& p, const cases::ChannelGeometry& g) const;
  /// \brief True if (x, y) (any periodic image) is inside the membrane polygon.
  [[nodiscard]] bool contains(double x, double y) const;
  /// \brief Bounding box of the nodes, unwrapped: (xmin, ymin, xmax, ymax).
  [[nodiscard]] Eigen::Vector4d bounds() const;

 private:
  void update_forces();
  /// One substep's first half kick with the force, then the drift (node positions only).
  void kick_drift(ParticleArrays& p, double h);
  /// The second half kick; raises v2max to the largest |v|² met.
  void kick(ParticleArrays& p, double h, double& v2max) const;
  /// Puts the node particles at the nodes (x wrapped into [0, L)).
  void place(ParticleArrays& p) const;

  cases::MembraneSpec spec_;
  membrane::Membrane membrane_;
  membrane::Nodes x_;      ///< unwrapped positions
  membrane::Nodes force_;  ///< membrane force at x_
  std::optional<membrane::FoldReport> fold_;
  std::vector<int> index_;  ///< node → particle index
  double mass_, length_, dt_limit_;
  int first_id_;
};

}  // namespace rbc::sph
