#include <rbc/ib/mesh.hpp>

#include <deal.II/grid/grid_generator.h>
#include <deal.II/grid/grid_tools.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace rbc::ib {

using dealii::Point;

Point<2> ChannelChart::pull_back(const Point<2>& p) const {
  const double h1_half = 0.5 * g_.inlet_height();
  return {p[0], p[1] * h1_half / g_.half_height(p[0])};
}

Point<2> ChannelChart::push_forward(const Point<2>& c) const {
  const double h1_half = 0.5 * g_.inlet_height();
  return {c[0], c[1] * g_.half_height(c[0]) / h1_half};
}

dealii::DerivativeForm<1, 2, 2> ChannelChart::push_forward_gradient(const Point<2>& c) const {
  // h(x) is C1 (tangent arcs), so a central difference is accurate to O(step²).
  const double h1_half = 0.5 * g_.inlet_height();
  const double step = 1e-7 * g_.length();
  const double dh = (g_.half_height(c[0] + step) - g_.half_height(c[0] - step)) / (2 * step);
  dealii::DerivativeForm<1, 2, 2> d;
  d[0][0] = 1.0;
  d[0][1] = 0.0;
  d[1][0] = c[1] * dh / h1_half;
  d[1][1] = g_.half_height(c[0]) / h1_half;
  return d;
}

void make_channel_mesh(dealii::parallel::distributed::Triangulation<2>& tria, const cases::ChannelGeometry& g,
                       int cells_across, int refinement, bool periodic) {
  const double h1 = g.inlet_height();
  const double length = g.length();
  const unsigned ny = static_cast<unsigned>(std::max(cells_across, 1));
  const unsigned nx = static_cast<unsigned>(std::max(1.0, std::round(length / (h1 / ny))));
  // The coarse mesh is shaped serially, then handed to p4est.
  dealii::Triangulation<2> coarse;
  dealii::GridGenerator::subdivided_hyper_rectangle(coarse, {nx, ny}, Point<2>(0.0, -0.5 * h1),
                                                    Point<2>(length, 0.5 * h1), /*colorize=*/true);
  const ChannelChart chart(g);
  dealii::GridTools::transform([&](const Point<2>& p) { return chart.push_forward(p); }, coarse);
  coarse.set_all_manifold_ids(0);
  tria.copy_triangulation(coarse);
  tria.set_manifold(0, chart);
  if (periodic) {
    std::vector<dealii::GridTools::PeriodicFacePair<dealii::parallel::distributed::Triangulation<2>::cell_iterator>>
        faces;
    dealii::GridTools::collect_periodic_faces(tria, inlet, outlet, 0, faces);
    tria.add_periodicity(faces);
  }
  if (refinement > 0) tria.refine_global(static_cast<unsigned>(refinement));
}

}  // namespace rbc::ib
