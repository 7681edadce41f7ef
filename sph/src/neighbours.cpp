#include <rbc/sph/neighbours.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rbc::sph {

NeighbourLists::NeighbourLists(double length, double cutoff, double y_min, double y_max)
    : length_(length), cutoff_(cutoff), y_min_(y_min) {
  ncx_ = std::max(1, static_cast<int>(std::floor(length / cutoff)));
  if (ncx_ < 3) throw std::invalid_argument("periodic length shorter than three kernel supports");
  csx_ = length / ncx_;
  csy_ = cutoff;
  ncy_ = std::max(1, static_cast<int>(std::ceil((y_max - y_min) / csy_)) + 1);
}

namespace {
// The cell of coordinate c in [0, n) cells: clamped before the conversion, so
// that a particle thrown far away (or to NaN) by a blowing-up step lands in an
// edge cell, to be reported by the solver's check, instead of converting an
// out-of-range double to int (undefined behaviour).
int cell_of(double c, int n) { return c >= 0.0 ? (c < n ? static_cast<int>(c) : n - 1) : 0; }
}  // namespace

int NeighbourLists::cell_x(double x) const { return cell_of(x / csx_, ncx_); }
int NeighbourLists::cell_y(double y) const { return cell_of((y - y_min_) / csy_, ncy_); }

// Counting sort of particles [first, last) into cells: items of cell c are
// items[cstart[c] .. cstart[c+1]).
void NeighbourLists::bin(const ParticleArrays& p, int first, int last, std::vector<int>& cstart,
                         std::vector<int>& items) const {
  const int nc = ncx_ * ncy_;
  cstart.assign(static_cast<std::size_t>(nc) + 1, 0);
  for (int i = first; i < last; ++i) ++cstart[static_cast<std::size_t>(cell_y(p.y[i]) * ncx_ + cell_x(p.x[i])) + 1];
  std::partial_sum(cstart.begin(), cstart.end(), cstart.begin());
  items.resize(static_cast<std::size_t>(last - first));
  std::vector<int> fill(cstart.begin(), cstart.end() - 1);
  for (int i = first; i < last; ++i)
    items[static_cast<std::size_t>(fill[static_cast<std::size_t>(cell_y(p.y[i]) * ncx_ + cell_x(p.x[i]))]++)] = i;
}

void NeighbourLists::rebuild(ParticleArrays& p, int n_moving) {
  const int n = p.size();
  // Sort the moving particles by cell: neighbours then sit close in memory.
  bin(p, 0, n_moving, moving_start_, moving_items_);
  p.permute_prefix(moving_items_);
  // Sorted, particle k of the prefix is the k-th item of the cells in order (the sort is stable).
  std::iota(moving_items_.begin(), moving_items_.end(), 0);
  if (wall_items_.empty() && n > n_moving) bin(p, n_moving, n, wall_cstart_, wall_items_);  // walls never move

  const double rc2 = cutoff_ * cutoff_;
  const double* px = p.x.data();
  const double* py = p.y.data();
  // Appends to out[pos ..] every j ≠ self among the items of the 3 × 3 cells
  // around (xi, yi) nearer than the cutoff, in the cells' order. Branch-free:
  // every candidate is written and the position advances only for a hit (a
  // third of the candidates, in no predictable pattern). The three cells of a
  // row are one range of items unless the row wraps around the period.
  auto gather = [&](double xi, double yi, int self, const std::vector<int>& cstart, const std::vector<int>& items,
                    std::vector<int>& out, std::size_t& pos) {
    const int cx = cell_x(xi), cy = cell_y(yi);
    auto range = [&](int b, int e) {
      if (out.size() < pos + static_cast<std::size_t>(e - b))
        out.resize(2 * (pos + static_cast<std::size_t>(e - b)) + 64);
      int* o = out.data();
      for (int k = b; k < e; ++k) {
        const int j = items[static_cast<std::size_t>(k)];
        const double rx = min_image(xi - px[j], length_);
        const double ry = yi - py[j];
        o[pos] = j;
        pos += static_cast<std::size_t>((rx * rx + ry * ry < rc2) & (j != self));
      }
    };
    for (int dy = -1; dy <= 1; ++dy) {
      const int yy = cy + dy;
      if (yy < 0 || yy >= ncy_) continue;
      const int row = yy * ncx_;
      if (cx >= 1 && cx + 1 < ncx_) {
        range(cstart[row + cx - 1], cstart[row + cx + 2]);
      } else {
        for (int dxc = -1; dxc <= 1; ++dxc) {
          const int c = row + (cx + dxc + ncx_) % ncx_;
          range(cstart[c], cstart[c + 1]);
        }
      }
    }
  };

  // One pass: each thread lists its contiguous share of the particles into
  // its own buffer, then the buffers are copied, in order, into the CSR array
  // (the same array a count-then-fill pair of passes gives, at half the
  // distance tests).
  auto build = [&](int first, int last, bool include_walls, std::vector<int>& st, std::vector<int>& idx) {
    const int m = last - first;
    st.assign(static_cast<std::size_t>(m) + 1, 0);
#pragma omp parallel
    {
#ifdef _OPENMP
      const int nt = omp_get_num_threads(), t = omp_get_thread_num();
#else
      const int nt = 1, t = 0;  // a build without OpenMP (the fuzz targets): one thread
#endif
      const int a0 = static_cast<int>(static_cast<long>(m) * t / nt);
      const int a1 = static_cast<int>(static_cast<long>(m) * (t + 1) / nt);
#pragma omp single
      scratch_.resize(static_cast<std::size_t>(nt));
      std::vector<int>& local = scratch_[static_cast<std::size_t>(t)];
      std::size_t pos = 0;
      for (int a = a0; a < a1; ++a) {
        const int i = first + a;
        const std::size_t before = pos;
        gather(px[i], py[i], i, moving_start_, moving_items_, local, pos);
        if (include_walls) gather(px[i], py[i], -1, wall_cstart_, wall_items_, local, pos);
        st[static_cast<std::size_t>(a) + 1] = static_cast<int>(pos - before);
      }
#pragma omp barrier
#pragma omp single
      {
        std::partial_sum(st.begin(), st.end(), st.begin());
        idx.resize(static_cast<std::size_t>(st.back()));
      }
      std::copy(local.begin(), local.begin() + static_cast<std::ptrdiff_t>(pos),
                idx.begin() + st[static_cast<std::size_t>(a0)]);
    }
  };
  build(0, n_moving, n > n_moving, start, index);
  build(n_moving, n, false, wall_start, wall_index);
}

}  // namespace rbc::sph
