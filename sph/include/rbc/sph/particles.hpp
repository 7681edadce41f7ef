#pragma once
/// \file
/// \brief Particle storage: structure of arrays, moving particles first, walls after.

#include <array>
#include <cstdint>
#include <vector>

namespace rbc::sph {

/// \brief What a particle is. Walls are never integrated.
enum class Kind : std::uint8_t { plasma = 0, cytoplasm = 1, membrane = 2, wall = 3 };

/// \brief Structure of arrays. Indices [0, n_moving) are fluid and membrane
/// particles, sorted by cell at every neighbour-list rebuild; [n_moving, n)
/// are wall particles, fixed in place and in order.
struct ParticleArrays {
  std::vector<double> x, y;      ///< position (x wrapped into [0, L))
  std::vector<double> vx, vy;    ///< velocity; for walls the extrapolated (ghost) velocity
  std::vector<double> ax, ay;    ///< acceleration (moving particles)
  std::vector<double> rho, p;    ///< density and pressure
  std::vector<double> drho;      ///< dρ/dt (moving particles)
  std::vector<double> sx, sy;    ///< particle-shifting displacement applied at the next drift
  std::vector<double> vx0, vy0;  ///< implicit integration: the velocity one step back (BDF2)
  std::vector<double> dp;        ///< implicit integration: the last pressure increment (the next solve's first guess)
  std::vector<double> mx,
      my;  ///< implicit integration: the last step's displacement by the flow, shift excluded (BDF2)
  std::vector<Kind> kind;
  std::vector<int> id;  ///< identity at creation, stable under sorting

  [[nodiscard]] int size() const { return static_cast<int>(x.size()); }
  /// \brief Every per-particle real array above, in declaration order (for the
  /// code that treats them alike: resize, permute, load and validate).
  [[nodiscard]] std::array<std::vector<double>*, 16> reals() {
    return {&x, &y, &vx, &vy, &ax, &ay, &rho, &p, &drho, &sx, &sy, &vx0, &vy0, &dp, &mx, &my};
  }
  [[nodiscard]] std::array<const std::vector<double>*, 16> reals() const {
    return {&x, &y, &vx, &vy, &ax, &ay, &rho, &p, &drho, &sx, &sy, &vx0, &vy0, &dp, &mx, &my};
  }
  void resize(int n);
  /// \brief Reorders [0, order.size()) so that new index k holds old index order[k].
  void permute_prefix(const std::vector<int>& order);
};

}  // namespace rbc::sph
