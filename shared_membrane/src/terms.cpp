#include <rbc/membrane/terms.hpp>

#include <cmath>

namespace rbc::membrane {

namespace {
inline int next(int i, int n) { return i + 1 == n ? 0 : i + 1; }
inline int prev(int i, int n) { return i == 0 ? n - 1 : i - 1; }
inline double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Shoelace sum, s = ½ Σ (x_i y_{i+1} − x_{i+1} y_i).
double polygon_area(const Nodes& x) {
  const int n = static_cast<int>(x.cols());
  double s = 0.0;
  for (int i = 0; i < n; ++i) s += cross(x.col(i), x.col(next(i, n)));
  return 0.5 * s;
}
}  // namespace

// ---- stretching ---------------------------------------------------------------

double StretchingTerm::energy(const Nodes& x) const {
  const int n = static_cast<int>(x.cols());
  double e = 0.0;
  for (int i = 0; i < n; ++i) {
    const double strain = ((x.col(next(i, n)) - x.col(i)).norm() - l0) / l0;
    e += strain * strain;
  }
  return 0.5 * kl * e;
}

double StretchingTerm::add_forces(const Nodes& x, Nodes& f) const {
  const int n = static_cast<int>(x.cols());
  double e = 0.0;
  for (int i = 0; i < n; ++i) {
    const int j = next(i, n);
    const Eigen::Vector2d d = x.col(j) - x.col(i);
    const double l = d.norm();
    const double strain = (l - l0) / l0;
    e += strain * strain;
    // ∂E/∂x_j = K_l (l − l0)/l0² · d/l ; the force on j is minus that, on i plus.
    const Eigen::Vector2d g = (kl * strain / (l0 * l)) * d;
    f.col(j) -= g;
    f.col(i) += g;
  }
  return 0.5 * kl * e;
}

// ---- bending ------------------------------------------------------------------

double BendingTerm::energy(const Nodes& x) const {
  const int n = static_cast<int>(x.cols());
  double e = 0.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d a = x.col(i) - x.col(prev(i, n));
    const Eigen::Vector2d b = x.col(next(i, n)) - x.col(i);
    const double t = cross(a, b) / (a.norm() * b.norm() + a.dot(b));  // tan(θ/2)
    e += t * t;
  }
  return 0.5 * kb * e;
}

double BendingTerm::add_forces(const Nodes& x, Nodes& f, std::optional<FoldReport>* fold) const {
  const int n = static_cast<int>(x.cols());
  double e = 0.0;
  double worst = 0.0;
  int worst_node = -1;
  const double cos_fold = std::cos(fold_angle);
  for (int i = 0; i < n; ++i) {
    const int im = prev(i, n);
    const int ip = next(i, n);
    const Eigen::Vector2d a = x.col(i) - x.col(im);
    const Eigen::Vector2d b = x.col(ip) - x.col(i);
    const double la = a.norm();
    const double lb = b.norm();
    const double c = cross(a, b);
    const double d = a.dot(b);
    const double q = la * lb + d;  // |a||b|(1 + cos θ)
    // The fold test needs θ only near the fold angle: cos θ = d/(|a||b|) above
    // cos(fold_angle) by far more than rounding already puts |θ| below it.
    if (d <= (cos_fold + 1e-9) * la * lb) {
      const double theta = std::atan2(c, d);
      if (std::abs(theta) > fold_angle && std::abs(theta) > worst) {
        worst = std::abs(theta);
        worst_node = i;
      }
    }
    if (q <= 1e-14 * la * lb) continue;  // θ = ±π: E is infinite, report only
    const double t = c / q;
    e += t * t;
    // t = c/q: ∂t = ∂c/q − c ∂q/q², with ∂c/∂a = (b_y, −b_x), ∂c/∂b = (−a_y, a_x),
    // ∂q/∂a = |b| a/|a| + b, ∂q/∂b = |a| b/|b| + a.
    const Eigen::Vector2d dc_da(b.y(), -b.x());
    const Eigen::Vector2d dc_db(-a.y(), a.x());
    const Eigen::Vector2d dq_da = (lb / la) * a + b;
    const Eigen::Vector2d dq_db = (la / lb) * b + a;
    const Eigen::Vector2d dt_da = dc_da / q - (c / (q * q)) * dq_da;
    const Eigen::Vector2d dt_db = dc_db / q - (c / (q * q)) * dq_db;
    const double s = kb * t;  // ∂E_i/∂t
    // a = x_i − x_{i−1}, b = x_{i+1} − x_i ; F = −∂E/∂x.
    f.col(im) += s * dt_da;
    f.col(i) += s * (dt_db - dt_da);
    f.col(ip) -= s * dt_db;
  }
  if (fold != nullptr && worst_node >= 0) {
    const Eigen::Vector2d a = x.col(worst_node) - x.col(prev(worst_node, n));
    const Eigen::Vector2d b = x.col(next(worst_node, n)) - x.col(worst_node);
    *fold = FoldReport{worst_node, std::atan2(cross(a, b), a.dot(b))};
  }
  return 0.5 * kb * e;
}

Eigen::VectorXd turning_angles(const Nodes& x) {
  const int n = static_cast<int>(x.cols());
  Eigen::VectorXd theta(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d a = x.col(i) - x.col(prev(i, n));
    const Eigen::Vector2d b = x.col(next(i, n)) - x.col(i);
    theta(i) = std::atan2(cross(a, b), a.dot(b));
  }
  return theta;
}

// ---- area ---------------------------------------------------------------------

double AreaTerm::energy(const Nodes& x) const {
  const double r = (polygon_area(x) - area_target) / area_target;
  return 0.5 * ks * r * r;
}

double AreaTerm::add_forces(const Nodes& x, Nodes& f) const {
  const int n = static_cast<int>(x.cols());
  const double r = (polygon_area(x) - area_target) / area_target;
  // ∂s/∂x_i = ½ (y_{i+1} − y_{i−1}), ∂s/∂y_i = ½ (x_{i−1} − x_{i+1}).
  const double k = -ks * r / area_target * 0.5;
  for (int i = 0; i < n; ++i) {
    const auto p = x.col(prev(i, n));
    const auto q = x.col(next(i, n));
    f(0, i) += k * (q.y() - p.y());
    f(1, i) += k * (p.x() - q.x());
  }
  return 0.5 * ks * r * r;
}

}  // namespace rbc::membrane
