#pragma once
/// \file
/// \brief Analytic channel flows used to verify both solvers.

#include <cmath>
#include <numbers>

namespace rbc::cases::analytic {

/// \brief Start-up of plane Poiseuille flow from rest between walls y = ±H/2,
/// driven by the body force G/ρ (ν = μ/ρ):
///   u(y,t) = G/(2μ) (a² − y²) − Σ_n 2G(−1)ⁿ/(μ a λ_n³) cos(λ_n y) exp(−ν λ_n² t),
///   a = H/2, λ_n = (2n+1)π/(2a).
inline double poiseuille_startup(double y, double t, double gradient, double height, double viscosity, double density,
                                 int terms = 200) {
  const double a = 0.5 * height;
  const double nu = viscosity / density;
  double u = gradient / (2.0 * viscosity) * (a * a - y * y);
  for (int n = 0; n < terms; ++n) {
    const double lam = (2 * n + 1) * std::numbers::pi / (2.0 * a);
    const double sign = n % 2 == 0 ? 1.0 : -1.0;
    const double decay = std::exp(-nu * lam * lam * t);
    if (decay < 1e-300) break;
    u -= 2.0 * gradient * sign / (viscosity * a * lam * lam * lam) * std::cos(lam * y) * decay;
  }
  return u;
}

/// \brief Start-up of plane Couette flow from rest: lower wall y = −H/2 fixed,
/// upper wall y = +H/2 moving at U from t = 0:
///   u(η,t) = U η/H + Σ_n 2U(−1)ⁿ/(nπ) sin(nπ η/H) exp(−ν (nπ/H)² t),  η = y + H/2.
inline double couette_startup(double y, double t, double wall_velocity, double height, double viscosity, double density,
                              int terms = 400) {
  const double eta = y + 0.5 * height;
  const double nu = viscosity / density;
  double u = wall_velocity * eta / height;
  for (int n = 1; n <= terms; ++n) {
    const double k = n * std::numbers::pi / height;
    const double decay = std::exp(-nu * k * k * t);
    if (decay < 1e-300) break;
    const double sign = n % 2 == 0 ? 1.0 : -1.0;
    u += 2.0 * wall_velocity * sign / (n * std::numbers::pi) * std::sin(k * eta) * decay;
  }
  return u;
}

}  // namespace rbc::cases::analytic
