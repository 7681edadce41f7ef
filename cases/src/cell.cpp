#include <rbc/cases/cell.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>

#include <cstdio>
#include <string>

namespace rbc::cases {

membrane::MembraneParameters membrane_parameters(const MembraneSpec& m) {
  return {m.nodes, m.kl, m.kb, m.ks, m.l0, m.area_target()};
}

membrane::RestShapeResult relaxed_cell(const MembraneSpec& m) {
  const membrane::Membrane mem(membrane_parameters(m));
  membrane::RestShapeOptions opt;
  opt.force_tolerance = m.rest_force_tolerance;
  return membrane::relax_rest_shape(mem, m.radius, opt);
}

membrane::Nodes placed_cell(const Scene& scene, const ChannelGeometry& channel, double clearance,
                            membrane::RestShapeResult* rest_out) {
  const MembraneSpec& m = scene.membrane.value();
  membrane::RestShapeResult rest = relaxed_cell(m);
  if (!rest.converged) {
    throw CaseError(scene.source_file, 0, "membrane.rest_force_tolerance",
                    "rest shape did not converge in " + std::to_string(rest.iterations) +
                        " iterations (max |F| = " + std::to_string(rest.max_force) + " N/m)");
  }
  membrane::Nodes x = rest.nodes;
  x.colwise() += Eigen::Vector2d(m.x0, m.y0);
  const double gap =
      membrane::min_wall_distance(x, [&](const Eigen::Vector2d& p) { return channel.signed_distance(p); });
  if (gap < clearance) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "the relaxed cell (height %.3g um) placed at x0 = %.3g um comes within %.3g um of a wall; "
                  "at least %.3g um is needed",
                  membrane::height_y(x) * 1e6, m.x0 * 1e6, gap * 1e6, clearance * 1e6);
    throw CaseError(scene.source_file, 0, "membrane.x0", buf);
  }
  if (rest_out != nullptr) *rest_out = std::move(rest);
  return x;
}

}  // namespace rbc::cases
