#include <rbc/cases/analytic.hpp>
#include <rbc/io/contract.hpp>
#include <rbc/io/csv.hpp>
#include <rbc/io/run_support.hpp>
#include <rbc/membrane/metrics.hpp>

#include <cmath>
#include <cstdio>
#include <unistd.h>

namespace rbc::io {

std::string format_duration(double s) {
  char buf[32];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

Progress::Progress(std::string tag, double t_start, double t_end, bool enabled)
    : tag_(std::move(tag)),
      t0_(t_start),
      t_end_(t_end),
      enabled_(enabled),
      tty_(isatty(fileno(stderr)) != 0),
      last_decile_(static_cast<int>(t_start / t_end * 10)),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

void Progress::update(double t, const std::string& detail) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const int decile = static_cast<int>(t / t_end_ * 10);
  if (!((tty_ && now - last_print_ > std::chrono::milliseconds(500)) || (!tty_ && decile > last_decile_))) return;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double eta = t > t0_ ? elapsed / (t - t0_) * (t_end_ - t) : 0.0;
  std::fprintf(stderr, "%s[%s] t = %.4f / %.4f ms (%5.1f %%)  %s  ETA %s%s", tty_ ? "\r" : "", tag_.c_str(), t * 1e3,
               t_end_ * 1e3, 100 * t / t_end_, detail.c_str(), format_duration(eta).c_str(), tty_ ? "   " : "\n");
  last_print_ = now;
  last_decile_ = decile;
}

void Progress::finish() {
  if (enabled_ && tty_) std::fputc('\n', stderr);
}

std::vector<double> CellMetrics::row() const {
  return {centroid.x(), centroid.y(), di, length, height, u_cell, area, perimeter, gap};
}

CellMetrics measure_cell(const Eigen::Matrix2Xd& x, double u_cell,
                         const std::function<double(const Eigen::Vector2d&)>& signed_distance) {
  CellMetrics d;
  d.centroid = membrane::centroid(x);
  d.length = membrane::length_x(x);
  d.height = membrane::height_y(x);
  d.di = d.length / d.height;
  d.area = membrane::area(x);
  d.perimeter = membrane::perimeter(x);
  d.u_cell = u_cell;
  d.gap = membrane::min_wall_distance(x, signed_distance);
  return d;
}

std::vector<std::string> cell_columns() {
  namespace c = contract::col;
  std::vector<std::string> cols;
  for (auto k : {c::centroid_x, c::centroid_y, c::di, c::length, c::height, c::u_cell, c::area, c::perimeter, c::gap}) {
    cols.emplace_back(k);
  }
  return cols;
}

nlohmann::json cell_json(const CellMetrics& m, double area_target, double perimeter_rest) {
  return {{"di", m.di},
          {"centroid_x_m", m.centroid.x()},
          {"centroid_y_m", m.centroid.y()},
          {"u_cell_mps", m.u_cell},
          {"area_m2", m.area},
          {"area_target_m2", area_target},
          {"perimeter_m", m.perimeter},
          {"perimeter_rest_m", perimeter_rest},
          {"gap_m", m.gap}};
}

CellOutputs::CellOutputs(const std::filesystem::path& out, const std::vector<Eigen::Vector2d>& upper_outline,
                         bool append)
    : out_(out) {
  shapes_.emplace(out / contract::shapes, std::vector<std::string>{"t_s", "node", "x_m", "y_m"}, append);
  CsvWriter outline(out / "channel.csv", {"x_m", "y_top_m"});
  for (const auto& q : upper_outline) outline.row({q.x(), q.y()});
}

void CellOutputs::keep_shape(double t, const Eigen::Matrix2Xd& x) {
  for (Eigen::Index k = 0; k < x.cols(); ++k) shapes_->row({t, static_cast<double>(k), x(0, k), x(1, k)});
}

void CellOutputs::keep_throat_shape(double t, const Eigen::Matrix2Xd& x, double cx, double x_throat, double length) {
  if (throat_done) return;
  if (cx - length * std::floor(cx / length) < x_throat) return;
  CsvWriter th(out_ / "throat_shape.csv", {"t_s", "node", "x_m", "y_m"});
  for (Eigen::Index k = 0; k < x.cols(); ++k) th.row({t, static_cast<double>(k), x(0, k), x(1, k)});
  throat_done = true;
}

void write_profile(const std::filesystem::path& file, const cases::Scene& scene, const cases::ChannelGeometry& g,
                   std::optional<double> centroid_x, double t,
                   const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& probe) {
  std::vector<double> lines;
  if (centroid_x) lines = {g.wrap_x(*centroid_x), g.wrap_x(*centroid_x - 10e-6)};
  else if (!g.is_stenosed()) lines = {0.5 * g.length()};
  else lines = {0.5 * g.stenosis_start(), 0.5 * (g.throat_start() + g.throat_end())};
  const bool straight = !g.is_stenosed() && !centroid_x;
  std::vector<std::string> cols{"x_m", "y_m", "u_mps", "v_mps"};
  if (straight) cols.emplace_back("u_analytic_mps");
  std::optional<CsvWriter> csv;
  if (!file.empty()) csv.emplace(file, cols);
  for (const double x : lines) {
    const double half = g.half_height(x);
    const int n = 101;
    for (int k = 0; k < n; ++k) {
      const double y = -half + 2.0 * half * k / (n - 1);
      const Eigen::Vector2d u = probe({x, y});
      std::vector<double> row{x, y, u.x(), u.y()};
      if (straight) {
        row.push_back(scene.driving.top_wall_velocity != 0.0
                          ? cases::analytic::couette_startup(y, t, scene.driving.top_wall_velocity, 2 * half,
                                                             scene.fluid.viscosity, scene.fluid.density)
                          : cases::analytic::poiseuille_startup(y, t, scene.driving.pressure_gradient, 2 * half,
                                                                scene.fluid.viscosity, scene.fluid.density));
      }
      if (csv) csv->row(row);
    }
  }
}

}  // namespace rbc::io
