// What an IB run of a scene needs, from formulas (see rbc/ib/estimate.hpp):
// no deal.II, no MPI, so it answers at once for any input.
#include <rbc/cases/cell.hpp>
#include <rbc/cases/channel.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/ib/estimate.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

namespace rbc::ib {

void refuse_unsupported(const cases::Scene& s) {
  if (s.membrane && std::abs(s.fluid.cytoplasm_viscosity - s.fluid.viscosity) > 1e-12 * s.fluid.viscosity) {
    throw cases::CaseError(s.source_file, 0, "fluid.cytoplasm_viscosity",
                           "the IB reference has one fluid inside and outside the cell; a viscosity contrast is "
                           "SPH-only");
  }
  if (s.driving.top_wall_velocity != 0.0) {
    throw cases::CaseError(s.source_file, 0, "driving.top_wall_velocity", "a moving wall is SPH-only");
  }
}

double smallest_cell_diameter(const cases::Scene& scene) {
  const cases::ChannelGeometry g(scene.channel);
  const double h1 = g.inlet_height(), length = g.length();
  const double ny = std::max(scene.ib.cells_across, 1);
  const double nx = std::max(1.0, std::round(length / (h1 / ny)));
  const double scale = std::pow(2.0, scene.ib.refinement);
  const auto columns = static_cast<long long>(nx * scale), rows = static_cast<long long>(ny * scale);
  const double dx = length / static_cast<double>(columns), deta = h1 / static_cast<double>(rows);
  // A cell [xa, xb] × [ηa, ηa + dη] has its vertices at (x, η s(x)), s = h(x)/h1:
  // diagonals² dx² + (ηa δ + dη s_b)² and dx² + (−ηa δ + dη s_a)², δ = s_b − s_a.
  // Their larger is convex in ηa and least at ηa = −dη/2 (equal there), so a
  // column's smallest cell is one of the two rows nearest the centre line.
  auto s = [&](double x) { return g.half_height(x) / (0.5 * h1); };
  double best = std::numeric_limits<double>::infinity();
  for (long long i = 0; i < columns; ++i) {
    const double xa = static_cast<double>(i) * dx, xb = static_cast<double>(i + 1) * dx;
    const double sa = s(xa), sb = s(xb);
    for (const long long j : {(rows - 1) / 2, rows / 2}) {
      const double eta = -0.5 * h1 + static_cast<double>(j) * deta;
      const double d1 = std::hypot(xb - xa, (eta + deta) * sb - eta * sa);
      const double d2 = std::hypot(xb - xa, (eta + deta) * sa - eta * sb);
      best = std::min(best, std::max(d1, d2));
    }
  }
  return best;
}

double wall_clearance(const cases::Scene& scene) { return 0.5 * smallest_cell_diameter(scene); }

cases::Estimate estimate(const cases::Scene& scene) {
  refuse_unsupported(scene);
  const cases::ChannelGeometry g(scene.channel);
  const cases::IbParams& ib = scene.ib;
  // make_channel_mesh: ny across, nx square-ish along, 4^r after the global refinements.
  const double ny = std::max(ib.cells_across, 1);
  const double nx = std::max(1.0, std::round(g.length() / (g.inlet_height() / ny)));
  const double uniform = nx * ny * std::pow(4.0, ib.refinement);
  double cells = uniform;
  if (scene.membrane && ib.membrane_refinement > 0) {
    // Each level refines the cells whose centre lies within band + half a
    // diameter of a node: the cell dilated by that reach, area s_e + P w + pi w^2
    // (P = N l0), over the area of a cell of that level; the throat's mapping
    // shrinks cells by h_min/h1, so the band holds more there.
    const cases::MembraneSpec& m = *scene.membrane;
    const double perimeter = m.nodes * m.l0;
    const double squeeze = g.inlet_height() / g.min_height();
    double hc = g.inlet_height() / ny / std::pow(2.0, ib.refinement);
    for (int l = 0; l < ib.membrane_refinement; ++l, hc *= 0.5) {
      const double w = ib.membrane_band + 0.5 * std::sqrt(2.0) * hc;
      // Several cells: one band each, at most the whole channel.
      const double area =
          std::min(cases::cell_count(scene) * (m.area_target() + perimeter * w + std::numbers::pi * w * w),
                   g.length() * g.inlet_height());
      cells += 3.0 * area / (hc * hc) * squeeze;
    }
  }
  const double k = ib.degree;
  const double per_cell = 2.0 * k * k + (k - 1.0) * (k - 1.0);  // velocity nodes k^2 x 2, pressure (k-1)^2
  cases::Estimate e;
  e.method = "ib";
  e.unknown = "unknown";
  e.unknowns = cells * per_cell * 1.04;  // + the boundary rows (4 % on study A's meshes)
  char buf[160];
  std::snprintf(buf, sizeof buf, " unknowns (Q%d/Q%d%s)", ib.degree, ib.degree - 1,
                ib.membrane_refinement > 0 && scene.membrane ? ", the band at its peak" : "");
  e.counts = cases::format_count(std::round(cells)) + " cells, " + cases::format_count(std::round(e.unknowns)) + buf;
  // Resident memory measured with /usr/bin/time on study A at refinement 1..3
  // (4 068 to 56 977 unknowns): 189 MiB of code and libraries, then the
  // direct factorisation's fill, 390 B x n log2 n.
  e.bytes = 189.0 * 0x1p20 + 390.0 * e.unknowns * std::log2(std::max(2.0, e.unknowns));
  e.steps = std::ceil(scene.time.end / ib.time_step);
  constexpr double rate = 1.2e5;  // unknown-steps/s: study A, 850 steps x 4 176 unknowns in 28-30 s (BENCHMARKS 15b)
  e.step_seconds = e.steps * e.unknowns / rate;
  if (scene.membrane) e.setup_seconds = cases::rest_shape_cost(*scene.membrane).seconds;
  std::snprintf(buf, sizeof buf, "%.2g unknown-steps/s (study A, 1 rank of the reference machine)", rate);
  e.throughput = buf;
  e.size_keys = "ib.refinement";
  return e;
}

}  // namespace rbc::ib
