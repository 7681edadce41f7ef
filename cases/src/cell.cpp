#include <rbc/cases/cell.hpp>
#include <rbc/cases/phase.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/membrane/contact.hpp>
#include <rbc/membrane/metrics.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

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

namespace {

// Throws CaseError when the relaxation failed (naming `key`) or did not
// converge (naming `tolerance_key`).
void require_converged(const Scene& scene, const membrane::RestShapeResult& rest, const std::string& key,
                       const std::string& tolerance_key) {
  if (!rest.failure.empty()) throw CaseError(scene.source_file, 0, key, "rest shape: " + rest.failure);
  if (!rest.converged) {
    throw CaseError(scene.source_file, 0, tolerance_key,
                    "rest shape did not converge in " + std::to_string(rest.iterations) +
                        " iterations (max |F| = " + std::to_string(rest.max_force) + " N/m)");
  }
}

}  // namespace

PlacedCell placed_cell(const Scene& scene, membrane::RestShapeResult* rest_out) {
  PlacedCell c;
  c.spec = scene.membrane.value();
  membrane::RestShapeResult rest = relaxed_cell(c.spec);
  require_converged(scene, rest, "membrane", "membrane.rest_force_tolerance");
  c.nodes = rest.nodes;
  c.nodes.colwise() += Eigen::Vector2d(c.spec.x0, c.spec.y0);
  c.rest_height = membrane::height_y(c.nodes);
  c.rest_length = membrane::length_x(c.nodes);
  c.key = "membrane.x0";
  if (rest_out != nullptr) *rest_out = std::move(rest);
  return c;
}

double wall_gap(const ChannelGeometry& channel, const membrane::Nodes& nodes) {
  return membrane::min_wall_distance(nodes, [&](const Eigen::Vector2d& p) { return channel.signed_distance(p); });
}

}  // namespace rbc::cases

namespace rbc::cases {

namespace {

bool same_membrane(const MembraneSpec& a, const MembraneSpec& b) {
  return a.nodes == b.nodes && a.radius == b.radius && a.kl == b.kl && a.kb == b.kb && a.ks == b.ks && a.l0 == b.l0 &&
         a.area_ratio == b.area_ratio && a.rest_force_tolerance == b.rest_force_tolerance;
}

// The rest shapes, relaxed once per distinct membrane.
class RestShapes {
 public:
  explicit RestShapes(const Scene& scene) : scene_(scene) {}
  const membrane::Nodes& of(const MembraneSpec& m, const std::string& key) {
    for (const auto& [spec, nodes] : done_) {
      if (same_membrane(spec, m)) return nodes;
    }
    membrane::RestShapeResult rest = relaxed_cell(m);
    require_converged(scene_, rest, key, key);
    done_.emplace_back(m, std::move(rest.nodes));
    return done_.back().second;
  }

 private:
  const Scene& scene_;
  std::vector<std::pair<MembraneSpec, membrane::Nodes>> done_;
};

std::string um(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g um", x * 1e6);
  return b;
}

// Splitmix64 (Steele, Lea & Flood 2014): the same sequence on every platform,
// unlike the standard library's distributions.
struct SeededUniform {
  std::uint64_t state;
  double next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
};

// A random layout keeps cell_layout.wall_clearance from the walls: refused
// when that is less than the method's `clearance`.
void require_layout_clearance(const Scene& scene, double clearance) {
  const double kept = scene.cell_layout->wall_clearance;
  if (kept >= clearance) return;
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "is %s: the random placement would keep cells only that far from the walls, less than the %s "
                "this method needs; give at least %s",
                um(kept).c_str(), um(clearance).c_str(), um(clearance).c_str());
  throw CaseError(scene.source_file, 0, "cell_layout.wall_clearance", buf);
}

// A cell placed `gap` from the nearest wall: refused, naming the key that
// placed it, when that is less than `clearance` (index −1: the only cell).
void require_cell_clearance(const Scene& scene, const PlacedCell& c, int index, double gap, double clearance) {
  if (gap >= clearance) return;
  char buf[360];
  std::snprintf(buf, sizeof buf,
                "the relaxed cell%s (height %.3g um) placed at x0 = %.3g um, y0 = %.3g um comes within %.3g um of a "
                "wall; at least %.3g um is needed",
                index >= 0 ? (" " + std::to_string(index)).c_str() : "", c.rest_height * 1e6, c.spec.x0 * 1e6,
                c.spec.y0 * 1e6, gap * 1e6, clearance * 1e6);
  throw CaseError(scene.source_file, 0, c.key, buf);
}

}  // namespace

double channel_area(const ChannelGeometry& channel) {
  const int n = 20000;
  const double dx = channel.length() / n;
  double a = 0.0;
  for (int i = 0; i < n; ++i) a += 2.0 * channel.half_height((i + 0.5) * dx) * dx;
  return a;
}

int cell_count(const Scene& scene) {
  if (!scene.cells.empty()) return static_cast<int>(scene.cells.size());
  if (scene.cell_layout) {
    const CellLayout& l = *scene.cell_layout;
    if (l.count > 0) return l.count;
    const double area = channel_area(ChannelGeometry(scene.channel));
    return std::max(1, static_cast<int>(std::lround(l.area_fraction * area / scene.membrane->area_target())));
  }
  return scene.membrane ? 1 : 0;
}

std::vector<PlacedCell> place_cells(const Scene& scene, const ChannelGeometry& channel, double wall_clearance) {
  std::vector<PlacedCell> out;
  if (!scene.membrane) return out;
  RestShapes shapes(scene);
  const double period = channel.length(), range = scene.contact.range;
  // The nearest other cell to x, and its distance (any periodic image).
  auto nearest = [&](const membrane::Nodes& x) {
    std::pair<int, double> best{-1, std::numeric_limits<double>::infinity()};
    for (std::size_t j = 0; j < out.size(); ++j) {
      const membrane::Nodes& y = out[j].nodes;
      const double d =
          membrane::periodic_rings_overlap(x, y, period) ? 0.0 : membrane::periodic_ring_distance(x, y, period, range);
      if (d < best.second) best = {static_cast<int>(j), d};
    }
    return best;
  };
  auto placed = [&](const MembraneSpec& m, const std::string& key) {
    PlacedCell c;
    c.spec = m;
    c.spec.x0 = channel.wrap_x(m.x0);
    c.nodes = shapes.of(m, key);
    c.rest_height = membrane::height_y(c.nodes);
    c.rest_length = membrane::length_x(c.nodes);
    c.nodes.colwise() += Eigen::Vector2d(c.spec.x0, c.spec.y0);
    return c;
  };
  auto fail = [&](const std::string& key, const std::string& msg) { throw CaseError(scene.source_file, 0, key, msg); };

  if (scene.cell_layout && scene.cell_layout->arrangement == CellArrangement::random) {
    const CellLayout& l = *scene.cell_layout;
    const int n = cell_count(scene);
    const std::string key = l.count > 0 ? "cell_layout.count" : "cell_layout.area_fraction";
    // The placement keeps l.wall_clearance from the walls, not the method's
    // own need: SPH and IB then place the same cells (the method's need only
    // bounds the value from below).
    require_layout_clearance(scene, wall_clearance);
    SeededUniform u{static_cast<std::uint64_t>(l.seed)};
    const double half = 0.5 * membrane::height_y(shapes.of(*scene.membrane, "membrane"));
    const int tries = 5000;
    for (int k = 0; k < n; ++k) {
      bool done = false;
      for (int t = 0; t < tries && !done; ++t) {
        MembraneSpec m = *scene.membrane;
        m.x0 = period * u.next();
        const double room = std::max(0.0, channel.half_height(m.x0) - half - l.wall_clearance);
        m.y0 = (2.0 * u.next() - 1.0) * room;
        PlacedCell c = placed(m, "membrane");
        c.key = key;
        if (wall_gap(channel, c.nodes) < l.wall_clearance || channel.signed_distance(c.nodes.col(0)) < 0.0) continue;
        if (nearest(c.nodes).second < range) continue;
        out.push_back(std::move(c));
        done = true;
      }
      if (!done) {
        char buf[400];
        std::snprintf(buf, sizeof buf,
                      "only %d of the %d cells fit: %d random places for cell %d all came within %s of a wall "
                      "(cell_layout.wall_clearance) or contact.range of another cell (%d cells of %.3g um^2 in a "
                      "channel of %.4g um^2 is an area fraction of %.3g); place fewer cells, or widen the channel",
                      k, n, tries, k, um(l.wall_clearance).c_str(), n, scene.membrane->area_target() * 1e12,
                      channel_area(channel) * 1e12, n * scene.membrane->area_target() / channel_area(channel));
        fail(key, buf);
      }
    }
    return out;
  }

  std::vector<MembraneSpec> specs;
  std::vector<std::string> keys;  // the key that places each cell
  if (!scene.cells.empty()) {
    for (std::size_t i = 0; i < scene.cells.size(); ++i) {
      specs.push_back(scene.cells[i]);
      keys.push_back("cells[" + std::to_string(i) + "].x0");
    }
  } else if (scene.cell_layout) {
    const CellLayout& l = *scene.cell_layout;
    const int n = cell_count(scene);
    const double spacing = l.spacing > 0.0 ? l.spacing : period / n;
    for (int i = 0; i < n; ++i) {
      MembraneSpec m = *scene.membrane;
      m.x0 = l.x0 + i * spacing;
      m.y0 = l.y0;
      specs.push_back(m);
      keys.push_back(i == 0 ? "cell_layout.x0" : "cell_layout.spacing");
    }
  } else {
    specs.push_back(*scene.membrane);
    keys.emplace_back("membrane.x0");
  }
  for (std::size_t i = 0; i < specs.size(); ++i) {
    PlacedCell c = placed(specs[i], keys[i].substr(0, keys[i].rfind('.')));
    c.key = keys[i];
    require_cell_clearance(scene, c, specs.size() > 1 ? static_cast<int>(i) : -1, wall_gap(channel, c.nodes),
                           wall_clearance);
    if (const auto [j, d] = nearest(c.nodes); d < range) {
      fail(keys[i], "cell " + std::to_string(i) + " at x0 = " + um(c.spec.x0) + ", y0 = " + um(c.spec.y0) +
                        (d == 0.0 ? " overlaps cell " : " comes within " + um(d) + " of cell ") + std::to_string(j) +
                        " (x0 = " + um(out[j].spec.x0) + "); cells must start at least contact.range = " + um(range) +
                        " apart (each rest shape is " + um(c.rest_length) + " long and " + um(c.rest_height) +
                        " high)");
    }
    out.push_back(std::move(c));
  }
  return out;
}

void require_wall_clearance(const Scene& scene, const ChannelGeometry& channel, const std::vector<PlacedCell>& cells,
                            double wall_clearance) {
  if (scene.cell_layout && scene.cell_layout->arrangement == CellArrangement::random) {
    require_layout_clearance(scene, wall_clearance);
    return;
  }
  for (std::size_t i = 0; i < cells.size(); ++i) {
    require_cell_clearance(scene, cells[i], cells.size() > 1 ? static_cast<int>(i) : -1,
                           wall_gap(channel, cells[i].nodes), wall_clearance);
  }
}

}  // namespace rbc::cases
