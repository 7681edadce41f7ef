#include <rbc/membrane/membrane.hpp>

#include <cmath>
#include <numbers>

namespace rbc::membrane {

Membrane::Membrane(const MembraneParameters& p)
    : params_(p), stretching_{p.kl, p.l0}, bending_{p.kb}, area_{p.ks, p.area_target} {}

double Membrane::energy(const Nodes& x) const { return stretching_.energy(x) + bending_.energy(x) + area_.energy(x); }

ForceEvaluation Membrane::forces(const Nodes& x, Nodes& f) const {
  f.setZero(2, x.cols());
  ForceEvaluation ev;
  ev.stretching = stretching_.add_forces(x, f);
  ev.bending = bending_.add_forces(x, f, &ev.fold);
  ev.area = area_.add_forces(x, f);
  return ev;
}

Nodes circle(int n, double radius, const Eigen::Vector2d& centre, double phase) {
  Nodes x(2, n);
  for (int i = 0; i < n; ++i) {
    const double phi = phase + 2.0 * std::numbers::pi * i / n;
    x.col(i) = centre + radius * Eigen::Vector2d(std::cos(phi), std::sin(phi));
  }
  return x;
}

}  // namespace rbc::membrane
