#include <rbc/cases/cell.hpp>
#include <rbc/cases/periodic.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/sph/cell.hpp>

#include <cmath>

namespace rbc::sph {

CellCoupling::CellCoupling(const cases::MembraneSpec& spec, membrane::Nodes nodes, double particle_mass, double length,
                           int first_id)
    : spec_(spec),
      membrane_(cases::membrane_parameters(spec)),
      x_(std::move(nodes)),
      mass_(particle_mass),
      length_(length),
      first_id_(first_id) {
  index_.assign(static_cast<std::size_t>(x_.cols()), -1);
  // Largest membrane frequency: the stretching and bending zigzag modes,
  // ω² = 4 (K_l + K_b) / (m l0²), and the collective area mode,
  // ω² = N K_s l0² / (m s_e²). Velocity Verlet is stable for Δt < 2/ω.
  const double l0 = spec.l0;
  const double se = spec.area_target();
  const double w2 = 4.0 * (spec.kl + spec.kb) / (mass_ * l0 * l0) + spec.nodes * spec.ks * l0 * l0 / (mass_ * se * se);
  dt_limit_ = 1.0 / std::sqrt(w2);
  update_forces();
}

void CellCoupling::set_positions(const membrane::Nodes& x) {
  x_ = x;
  update_forces();
}

void CellCoupling::update_forces() {
  const membrane::ForceEvaluation ev = membrane_.forces(x_, force_);
  fold_ = ev.fold;
}

void CellCoupling::map_particles(const ParticleArrays& p, int n_moving) {
  for (int i = 0; i < n_moving; ++i) {
    const int k = p.id[i] - first_id_;  // another cell's nodes fall outside [0, N)
    if (p.kind[i] == Kind::membrane && k >= 0 && k < node_count()) index_[static_cast<std::size_t>(k)] = i;
  }
}

void CellCoupling::kick_drift(ParticleArrays& p, double h) {
  const double half = 0.5 * h / mass_;
  for (int k = 0; k < node_count(); ++k) {
    const int i = index_[static_cast<std::size_t>(k)];
    p.vx[i] += half * force_(0, k);
    p.vy[i] += half * force_(1, k);
    x_(0, k) += h * p.vx[i];
    x_(1, k) += h * p.vy[i];
  }
}

void CellCoupling::kick(ParticleArrays& p, double h, double& v2max) const {
  const double half = 0.5 * h / mass_;
  for (int k = 0; k < node_count(); ++k) {
    const int i = index_[static_cast<std::size_t>(k)];
    p.vx[i] += half * force_(0, k);
    p.vy[i] += half * force_(1, k);
    v2max = std::max(v2max, p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i]);
  }
}

void CellCoupling::place(ParticleArrays& p) const {
  for (int k = 0; k < node_count(); ++k) {
    const int i = index_[static_cast<std::size_t>(k)];
    p.x[i] = cases::wrap_periodic(x_(0, k), length_);
    p.y[i] = x_(1, k);
  }
}

double CellCoupling::advance(ParticleArrays& p, double dt, int substeps) {
  const double h = dt / substeps;
  double v2max = 0.0;
  for (int s = 0; s < substeps; ++s) {
    kick_drift(p, h);
    update_forces();
    kick(p, h, v2max);
  }
  place(p);
  return std::sqrt(v2max);
}

membrane::ContactStats CellCoupling::add_contacts(std::vector<CellCoupling>& cells, const membrane::ContactLaw& law) {
  if (cells.size() < 2) return {};
  std::vector<const membrane::Nodes*> x;
  std::vector<membrane::Nodes*> f;
  for (CellCoupling& c : cells) {
    x.push_back(&c.x_);
    f.push_back(&c.force_);
  }
  return membrane::add_contact_forces(x, cells.front().length_, law, f);
}

double CellCoupling::advance_all(std::vector<CellCoupling>& cells, ParticleArrays& p, double dt, int substeps,
                                 const membrane::ContactLaw& law) {
  if (cells.size() == 1) return cells.front().advance(p, dt, substeps);
  const double h = dt / substeps;
  double v2max = 0.0;
  for (int s = 0; s < substeps; ++s) {
    for (CellCoupling& c : cells) c.kick_drift(p, h);
    for (CellCoupling& c : cells) c.update_forces();
    add_contacts(cells, law);
    for (const CellCoupling& c : cells) c.kick(p, h, v2max);
  }
  for (const CellCoupling& c : cells) c.place(p);
  return std::sqrt(v2max);
}

void CellCoupling::drift(ParticleArrays& p) {
  for (int k = 0; k < node_count(); ++k) {
    const int i = index_[static_cast<std::size_t>(k)];
    x_(0, k) += p.mx[i];
    x_(1, k) += p.my[i];
    p.x[i] = cases::wrap_periodic(x_(0, k), length_);
    p.y[i] = x_(1, k);
  }
  update_forces();
}

double CellCoupling::mean_velocity_x(const ParticleArrays& p) const {
  double u = 0.0;
  for (const int i : index_) u += p.vx[i];
  return u / node_count();
}

CellDiagnostics CellCoupling::diagnostics(const ParticleArrays& p, const cases::ChannelGeometry& g) const {
  return membrane::measure_cell(x_, mean_velocity_x(p), [&](const Eigen::Vector2d& q) { return g.signed_distance(q); });
}

Eigen::Vector4d CellCoupling::bounds() const {
  return {x_.row(0).minCoeff(), x_.row(1).minCoeff(), x_.row(0).maxCoeff(), x_.row(1).maxCoeff()};
}

bool CellCoupling::contains(double x, double y) const {
  // Bring x to the periodic image nearest the cell's centre, then count the
  // crossings of a ray towards +x (even–odd rule).
  const double cx = 0.5 * (x_.row(0).minCoeff() + x_.row(0).maxCoeff());
  x = cases::nearest_image(x, cx, length_);
  const int n = node_count();
  bool inside = false;
  for (int i = 0, j = n - 1; i < n; j = i++) {
    const double yi = x_(1, i), yj = x_(1, j);
    if ((yi > y) != (yj > y)) {
      const double xc = x_(0, i) + (y - yi) / (yj - yi) * (x_(0, j) - x_(0, i));
      if (x < xc) inside = !inside;
    }
  }
  return inside;
}

}  // namespace rbc::sph
