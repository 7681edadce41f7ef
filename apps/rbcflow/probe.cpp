// `rbcflow probe`: velocity and pressure at user points from a run's saved
// fields, for SPH (Shepard-normalised kernel interpolation over fluid and wall
// particles, walls with their no-slip ghost velocity: what the solver's own
// probe does) and for the IB reference (bilinear interpolation on the saved
// output mesh: deal.II's patches, each cell subdivided `ib.degree` times, whose
// nodes are the finite element's support points).
#include "commands.hpp"

#include <rbc/cases/channel.hpp>
#include <rbc/cases/periodic.hpp>
#include <rbc/cases/reader.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/hdf5_fields.hpp>
#include <rbc/sph/kernel.hpp>
#include <rbc/sph/neighbours.hpp>
#include <rbc/sph/particles.hpp>

#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

namespace rbc::app {

namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::vector<double> numbers(const std::string& text, const std::string& what) {
  std::vector<double> out;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) {
    try {
      std::size_t used = 0;
      out.push_back(std::stod(item, &used));
      if (item.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw BadInput(what + ": '" + item + "' is not a number");
    }
  }
  return out;
}

// --line x0,y0,x1,y1,n (um): n points from (x0, y0) to (x1, y1), both ends included.
std::vector<Eigen::Vector2d> line_points(const std::string& spec) {
  const std::vector<double> v = numbers(spec, "--line");
  if (v.size() != 5 || v[4] < 1 || v[4] != std::floor(v[4]))
    throw BadInput("--line: expected x0,y0,x1,y1,n (um, n a whole number >= 1), got '" + spec + "'");
  const int n = static_cast<int>(v[4]);
  std::vector<Eigen::Vector2d> p;
  for (int k = 0; k < n; ++k) {
    const double s = n == 1 ? 0.0 : static_cast<double>(k) / (n - 1);
    p.emplace_back(1e-6 * (v[0] + s * (v[2] - v[0])), 1e-6 * (v[1] + s * (v[3] - v[1])));
  }
  return p;
}

// --points FILE: a CSV with a header naming x_m,y_m or x_um,y_um columns.
std::vector<Eigen::Vector2d> file_points(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw BadInput(file.string() + ": cannot be read");
  std::string header;
  std::getline(in, header);
  std::vector<std::string> cols;
  std::stringstream hs(header);
  for (std::string c; std::getline(hs, c, ',');) cols.push_back(c.substr(0, c.find_last_not_of(" \r") + 1));
  double scale = 0.0;
  std::size_t ix = cols.size(), iy = cols.size();
  for (std::size_t k = 0; k < cols.size(); ++k) {
    if (cols[k] == "x_m" || cols[k] == "x_um") {
      ix = k;
      scale = cols[k] == "x_m" ? 1.0 : 1e-6;
    }
    if (cols[k] == "y_m" || cols[k] == "y_um") iy = k;
  }
  if (ix == cols.size() || iy == cols.size())
    throw BadInput(file.string() + ": the header must name columns x_m,y_m or x_um,y_um (got '" + header + "')");
  std::vector<Eigen::Vector2d> p;
  int line = 1;
  for (std::string row; std::getline(in, row);) {
    ++line;
    if (row.find_first_not_of(" \r") == std::string::npos) continue;
    const std::vector<double> v = numbers(row, file.string() + ":" + std::to_string(line));
    if (v.size() < cols.size()) throw BadInput(file.string() + ":" + std::to_string(line) + ": too few columns");
    p.emplace_back(scale * v[ix], scale * v[iy]);
  }
  if (p.empty()) throw BadInput(file.string() + ": no points");
  return p;
}

// A point in a wall has no fluid value; one on the wall (to round-off) has the wall's.
bool in_wall(const cases::ChannelGeometry& g, const Eigen::Vector2d& p) {
  return g.signed_distance(p) < -1e-6 * g.inlet_height();
}

struct Sample {
  double u = kNaN, v = kNaN, p = kNaN;
};

// SPH: Shepard-normalised kernel interpolation with the solver's kernel, V_j = m / rho_j
// (one particle mass, so m cancels): the sums of sph::Simulation::probe_velocity.
std::vector<Sample> probe_sph(const fs::path& h5, const cases::Scene& scene, const cases::ChannelGeometry& g,
                              const std::vector<Eigen::Vector2d>& pts) {
  const auto d = io::read_datasets(h5, {"position", "velocity", "ghost_velocity", "pressure", "density", "kind"});
  const io::Dataset &x = d.at("position"), &vel = d.at("velocity"), &ghost = d.at("ghost_velocity"),
                    &pr = d.at("pressure"), &rho = d.at("density"), &kind = d.at("kind");
  const sph::CubicSpline2D kernel(scene.sph.smoothing_ratio * scene.sph.spacing);
  std::vector<Sample> out(pts.size());
  for (std::size_t k = 0; k < pts.size(); ++k) {
    if (in_wall(g, pts[k])) continue;
    const double qx = cases::wrap_periodic(pts[k].x(), g.length());
    double sw = 0.0, su = 0.0, sv = 0.0, sp = 0.0;
    for (std::size_t j = 0; j < x.rows; ++j) {
      const double r = std::hypot(sph::min_image(qx - x.at(j, 0), g.length()), pts[k].y() - x.at(j, 1));
      if (r >= kernel.support()) continue;
      const double wj = kernel.w(r) / rho.at(j);
      const bool wall = kind.at(j) == static_cast<double>(sph::Kind::wall);
      sw += wj;
      su += wj * (wall ? ghost.at(j, 0) : vel.at(j, 0));
      sv += wj * (wall ? ghost.at(j, 1) : vel.at(j, 1));
      sp += wj * pr.at(j);
    }
    if (sw > 0.0) out[k] = {su / sw, sv / sw, sp / sw};
  }
  return out;
}

// IB: the quadrilateral holding the point (inverse bilinear map by Newton), then bilinear interpolation.
std::vector<Sample> probe_ib(const fs::path& h5, const cases::ChannelGeometry& g,
                             const std::vector<Eigen::Vector2d>& pts) {
  const auto d = io::read_datasets(h5, {"nodes", "cells", "velocity", "pressure"});
  const io::Dataset &nodes = d.at("nodes"), &cells = d.at("cells"), &vel = d.at("velocity"), &pr = d.at("pressure");
  if (cells.cols != 4) throw std::runtime_error(h5.string() + ": cells are not quadrilaterals");
  std::vector<Sample> out(pts.size());
  for (std::size_t k = 0; k < pts.size(); ++k) {
    // The mesh is the fluid. The output mesh's boundary is a polygon through points on
    // the walls, so a point on a curved wall can lie just outside it: such a point (in
    // the channel, within 5 % of a cell of the nearest one) takes that cell's value at
    // the nearest point of it. A point in a wall has no value.
    const Eigen::Vector2d q(cases::wrap_periodic(pts[k].x(), g.length()), pts[k].y());
    double best = 1e300, best_s = 0.0, best_t = 0.0;
    std::size_t best_id[4] = {0, 0, 0, 0};
    for (std::size_t c = 0; c < cells.rows; ++c) {
      std::size_t id[4];
      Eigen::Vector2d v[4];
      double lo_x = 1e300, hi_x = -1e300, lo_y = 1e300, hi_y = -1e300;
      for (int a = 0; a < 4; ++a) {
        id[a] = static_cast<std::size_t>(cells.at(c, static_cast<std::size_t>(a)));
        v[a] = {nodes.at(id[a], 0), nodes.at(id[a], 1)};
        lo_x = std::min(lo_x, v[a].x());
        hi_x = std::max(hi_x, v[a].x());
        lo_y = std::min(lo_y, v[a].y());
        hi_y = std::max(hi_y, v[a].y());
      }
      const double tol = 0.05 * std::max(hi_x - lo_x, hi_y - lo_y);
      if (q.x() < lo_x - tol || q.x() > hi_x + tol || q.y() < lo_y - tol || q.y() > hi_y + tol) continue;
      // x(s, t) = (1-s)(1-t) v0 + s(1-t) v1 + s t v2 + (1-s) t v3 (counter-clockwise, as XDMF orders them)
      double s = 0.5, t = 0.5;
      for (int it = 0; it < 20; ++it) {
        const Eigen::Vector2d r = (1 - s) * (1 - t) * v[0] + s * (1 - t) * v[1] + s * t * v[2] + (1 - s) * t * v[3] - q;
        const Eigen::Vector2d ds = (1 - t) * (v[1] - v[0]) + t * (v[2] - v[3]);
        const Eigen::Vector2d dt = (1 - s) * (v[3] - v[0]) + s * (v[2] - v[1]);
        const double det = ds.x() * dt.y() - ds.y() * dt.x();
        if (det == 0.0) break;
        s -= (dt.y() * r.x() - dt.x() * r.y()) / det;
        t -= (-ds.y() * r.x() + ds.x() * r.y()) / det;
      }
      const double outside = std::max({0.0, -s, s - 1.0, -t, t - 1.0});
      if (outside < best) {
        best = outside;
        best_s = std::clamp(s, 0.0, 1.0);
        best_t = std::clamp(t, 0.0, 1.0);
        std::copy(id, id + 4, best_id);
      }
      if (outside <= 1e-9) break;
    }
    if (best > 0.05 || (best > 1e-9 && in_wall(g, pts[k]))) continue;
    const double s = best_s, t = best_t;
    const double wt[4] = {(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t};
    Sample smp{0.0, 0.0, 0.0};
    for (int a = 0; a < 4; ++a) {
      smp.u += wt[a] * vel.at(best_id[a], 0);
      smp.v += wt[a] * vel.at(best_id[a], 1);
      smp.p += wt[a] * pr.at(best_id[a]);
    }
    out[k] = smp;
  }
  return out;
}

}  // namespace

int cmd_probe(const ProbeArgs& a) {
  try {
    if (!fs::exists(a.dir / "case.used.toml"))
      throw BadInput(a.dir.string() + ": not a run folder (no case.used.toml)");
    if (a.line.empty() == a.points.empty()) throw BadInput("give either --line x0,y0,x1,y1,n or --points FILE");
    const std::vector<Eigen::Vector2d> pts = a.line.empty() ? file_points(a.points) : line_points(a.line);
    cases::Scene scene;
    try {
      scene = cases::read_case(a.dir / "case.used.toml");
    } catch (const cases::CaseError& e) {
      throw BadInput(e.what());
    }
    const cases::ChannelGeometry g(scene.channel);
    std::string method = fs::exists(a.dir / "fields.pvd") ? "ib" : "sph";
    if (std::ifstream s(a.dir / "summary.json"); s) method = nlohmann::json::parse(s).value("method", method);
    const fs::path xdmf = a.dir / "fields.xdmf";
    if (!fs::exists(xdmf))
      throw BadInput(a.dir.string() + ": no field snapshots (fields.xdmf); was output.fields off?");
    const auto snaps = io::xdmf_snapshots(xdmf);
    if (snaps.empty()) throw BadInput(xdmf.string() + ": lists no snapshot");
    // The snapshots: all, or the one nearest each requested time (ms).
    std::set<std::size_t> chosen;
    if (a.times.empty() || a.times == "all") {
      for (std::size_t k = 0; k < snaps.size(); ++k) chosen.insert(k);
    } else {
      for (const double t_ms : numbers(a.times, "--times")) {
        std::size_t best = 0;
        for (std::size_t k = 1; k < snaps.size(); ++k) {
          if (std::abs(snaps[k].first - 1e-3 * t_ms) < std::abs(snaps[best].first - 1e-3 * t_ms)) best = k;
        }
        chosen.insert(best);
      }
    }
    const fs::path out = a.out.empty() ? a.dir / "probe.csv" : a.out;
    const fs::path tmp = out.string() + ".tmp";
    std::size_t outside = 0;
    {
      io::CsvWriter csv(tmp, {"t_s", "x_m", "y_m", "u_mps", "v_mps", "p_Pa"});
      for (const std::size_t k : chosen) {
        const fs::path h5 = a.dir / snaps[k].second;
        const std::vector<Sample> s = method == "ib" ? probe_ib(h5, g, pts) : probe_sph(h5, scene, g, pts);
        for (std::size_t i = 0; i < pts.size(); ++i) {
          csv.row({snaps[k].first, pts[i].x(), pts[i].y(), s[i].u, s[i].v, s[i].p});
          if (std::isnan(s[i].u)) ++outside;
        }
      }
    }
    fs::rename(tmp, out);
    std::printf("probe: %zu points x %zu snapshots of the %s run -> %s", pts.size(), chosen.size(), method.c_str(),
                out.c_str());
    if (outside > 0) std::printf(" (%zu values outside the fluid: NaN)", outside);
    std::printf("\n");
    return ok;
  } catch (const BadInput& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return bad_input;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return failure;
  }
}

}  // namespace rbc::app
