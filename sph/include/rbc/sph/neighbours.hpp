#pragma once
/// \file
/// \brief Cell lists and Verlet neighbour lists (with a skin) in a channel periodic in x.

#include <rbc/sph/particles.hpp>

#include <vector>

namespace rbc::sph {

/// \brief Neighbour lists in CSR form, rebuilt only when particles have moved
/// more than half the skin. Moving particles see moving and wall particles;
/// wall particles see moving particles (for the wall extrapolation).
class NeighbourLists {
 public:
  /// \param length periodic length in x; \param cutoff kernel support + skin;
  /// \param y_min, y_max bounds of every particle (walls included).
  NeighbourLists(double length, double cutoff, double y_min, double y_max);

  /// \brief Sorts the moving particles by cell (for memory locality), then builds both lists.
  void rebuild(ParticleArrays& p, int n_moving);

  [[nodiscard]] double cutoff() const { return cutoff_; }
  std::vector<int> start, index;            ///< moving i: neighbours index[start[i] .. start[i+1])
  std::vector<int> wall_start, wall_index;  ///< wall w (offset by n_moving): moving neighbours

 private:
  [[nodiscard]] int cell_x(double x) const;
  [[nodiscard]] int cell_y(double y) const;
  void bin(const ParticleArrays& p, int first, int last, std::vector<int>& cstart, std::vector<int>& items) const;

  double length_, cutoff_, y_min_;
  int ncx_, ncy_;
  double csx_, csy_;
  std::vector<int> moving_start_, moving_items_, wall_cstart_, wall_items_;
  std::vector<std::vector<int>> scratch_;  ///< one list buffer per thread (rebuild)
};

/// \brief Minimum-image x difference in a periodic box of length L.
inline double min_image(double dx, double length) {
  if (dx > 0.5 * length) return dx - length;
  if (dx < -0.5 * length) return dx + length;
  return dx;
}

}  // namespace rbc::sph
