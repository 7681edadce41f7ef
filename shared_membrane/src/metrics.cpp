#include <rbc/membrane/metrics.hpp>

#include <algorithm>
#include <limits>
#include <vector>

namespace rbc::membrane {

namespace {
inline int next(int i, int n) { return i + 1 == n ? 0 : i + 1; }
}  // namespace

double area(const Nodes& x) {
  const int n = static_cast<int>(x.cols());
  double s = 0.0;
  for (int i = 0; i < n; ++i) {
    const int j = next(i, n);
    s += x(0, i) * x(1, j) - x(0, j) * x(1, i);
  }
  return 0.5 * s;
}

double perimeter(const Nodes& x) {
  const int n = static_cast<int>(x.cols());
  double p = 0.0;
  for (int i = 0; i < n; ++i) p += (x.col(next(i, n)) - x.col(i)).norm();
  return p;
}

Eigen::Vector2d centroid(const Nodes& x) {
  // C = 1/(6A) Σ (r_i + r_{i+1}) (x_i y_{i+1} − x_{i+1} y_i)
  const int n = static_cast<int>(x.cols());
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double a2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const int j = next(i, n);
    const double w = x(0, i) * x(1, j) - x(0, j) * x(1, i);
    a2 += w;
    c += w * (x.col(i) + x.col(j));
  }
  return c / (3.0 * a2);
}

double length_x(const Nodes& x) { return x.row(0).maxCoeff() - x.row(0).minCoeff(); }
double height_y(const Nodes& x) { return x.row(1).maxCoeff() - x.row(1).minCoeff(); }
double deformation_index(const Nodes& x) { return length_x(x) / height_y(x); }

Eigen::Vector2d mean_velocity(const Nodes& v) { return v.rowwise().mean(); }

double min_wall_distance(const Nodes& x, const std::function<double(const Eigen::Vector2d&)>& signed_distance) {
  double g = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < x.cols(); ++i) g = std::min(g, signed_distance(x.col(i)));
  return g;
}

double thickness_at(const Nodes& x, double c) {
  const int n = static_cast<int>(x.cols());
  std::vector<double> xs;
  for (int i = 0; i < n; ++i) {
    const int j = next(i, n);
    const double yi = x(1, i);
    const double yj = x(1, j);
    // Half-open rule: an edge counts when c lies in [min, max), so a vertex
    // exactly on the line is counted once.
    if ((yi <= c && c < yj) || (yj <= c && c < yi)) {
      const double s = (c - yi) / (yj - yi);
      xs.push_back(x(0, i) + s * (x(0, j) - x(0, i)));
    }
  }
  std::sort(xs.begin(), xs.end());
  double t = 0.0;
  for (std::size_t k = 0; k + 1 < xs.size(); k += 2) t += xs[k + 1] - xs[k];
  return t;
}

CellMetrics measure_cell(const Nodes& x, double u_cell,
                         const std::function<double(const Eigen::Vector2d&)>& signed_distance) {
  CellMetrics d;
  d.centroid = centroid(x);
  d.length = length_x(x);
  d.height = height_y(x);
  d.di = d.length / d.height;
  d.area = area(x);
  d.perimeter = perimeter(x);
  d.u_cell = u_cell;
  d.gap = min_wall_distance(x, signed_distance);
  return d;
}

std::optional<std::pair<int, int>> self_intersection(const Nodes& x) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
  };
  const int n = static_cast<int>(x.cols());
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2d a = x.col(k), b = x.col((k + 1) % n);
    for (int l = k + 2; l < n; ++l) {
      if (k == 0 && l == n - 1) continue;  // neighbours through the closing segment
      const Eigen::Vector2d c = x.col(l), d = x.col((l + 1) % n);
      if (orient(a, b, c) * orient(a, b, d) < 0 && orient(c, d, a) * orient(c, d, b) < 0) return std::pair{k, l};
    }
  }
  return std::nullopt;
}

}  // namespace rbc::membrane
