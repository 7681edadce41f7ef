#include <rbc/cases/cell.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/metrics.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace rbc::cases {

membrane::MembraneParameters membrane_parameters(const MembraneSpec& m) {
  return {m.nodes, m.kl, m.kb, m.ks, m.l0, m.area_target()};
}

RestShapeCost rest_shape_cost(const MembraneSpec& m) {
  RestShapeCost c;
  c.cap = membrane::RestShapeOptions{}.max_iterations;
  const double n = m.nodes;
  c.iterations = 6.667 * n * n;  // the mean of iterations / N^2 over the three measurements
  c.seconds = std::min(c.iterations, static_cast<double>(c.cap)) * n * 5e-8;
  return c;
}

void require_relaxable(const Scene& scene) {
  if (!scene.membrane) return;
  const RestShapeCost c = rest_shape_cost(*scene.membrane);
  if (c.iterations <= 2.0 * c.cap) return;
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "a rest shape of %d nodes needs ~%.2g FIRE iterations (they grow as N^2, 48724 at the model's 88), "
                "over twice the cap of %d, so the relaxation would run for ~%.0f s and then fail; use at most ~%d "
                "nodes (with l0 = 2 pi R0 / N)",
                scene.membrane->nodes, c.iterations, c.cap, c.seconds,
                static_cast<int>(std::sqrt(2.0 * c.cap / 6.667)));
  throw CaseError(scene.source_file, 0, "membrane.nodes", buf);
}

membrane::RestShapeResult relaxed_cell(const MembraneSpec& m) {
  const membrane::Membrane mem(membrane_parameters(m));
  membrane::RestShapeOptions opt;
  opt.force_tolerance = m.rest_force_tolerance;
  Phase phase("relaxing the rest shape of " + std::to_string(m.nodes) + " nodes");
  const double predicted = std::min(rest_shape_cost(m).iterations, static_cast<double>(opt.max_iterations));
  const double tolerance = m.rest_force_tolerance * m.kl / m.l0;
  opt.progress_every = std::max(1000, 2'000'000 / std::max(1, m.nodes));
  opt.progress = [&](int it, double max_force) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%d FIRE iterations, max|F| %.3g N/m (converged below %.3g)", it, max_force,
                  tolerance);
    phase.tick(buf, it / predicted);
  };
  return membrane::relax_rest_shape(mem, m.radius, opt);
}

membrane::Nodes placed_cell(const Scene& scene, const ChannelGeometry& channel, double clearance,
                            membrane::RestShapeResult* rest_out) {
  const MembraneSpec& m = scene.membrane.value();
  membrane::RestShapeResult rest = relaxed_cell(m);
  if (!rest.failure.empty()) throw CaseError(scene.source_file, 0, "membrane", "rest shape: " + rest.failure);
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
