#include <rbc/membrane/jacobian.hpp>
#include <rbc/membrane/metrics.hpp>

#include <unsupported/Eigen/AutoDiff>

#include <array>
#include <vector>

namespace rbc::membrane {

namespace {

using Triplets = std::vector<Eigen::Triplet<double>>;

// Adds the 2×2 block b at node pair (i, j).
void add_block(Triplets& t, int i, int j, const Eigen::Matrix2d& b) {
  for (int c = 0; c < 2; ++c)
    for (int d = 0; d < 2; ++d)
      if (b(c, d) != 0.0) t.emplace_back(2 * i + c, 2 * j + d, b(c, d));
}

// ∂E_i/∂(a, b) of one bending node, E_i = ½ K_b t², t = (a×b)/(|a||b| + a·b),
// in any scalar type (double, or a dual number for the Hessian).
template <class T>
std::array<T, 4> bending_gradient(const std::array<T, 4>& v, double kb) {
  using std::sqrt;
  const T &ax = v[0], &ay = v[1], &bx = v[2], &by = v[3];
  const T la = sqrt(ax * ax + ay * ay), lb = sqrt(bx * bx + by * by);
  const T c = ax * by - ay * bx;
  const T q = la * lb + (ax * bx + ay * by);
  const T t = c / q;
  const T s = kb * t;
  const T cq = c / (q * q);
  // ∂t/∂a = (b_y, −b_x)/q − c/q² (|b| a/|a| + b); ∂t/∂b = (−a_y, a_x)/q − c/q² (|a| b/|b| + a).
  return {s * (by / q - cq * (lb / la * ax + bx)), s * (-bx / q - cq * (lb / la * ay + by)),
          s * (-ay / q - cq * (la / lb * bx + ax)), s * (ax / q - cq * (la / lb * by + ay))};
}

// The Hessian of E_i with respect to (a, b), by forward differentiation of its gradient.
Eigen::Matrix4d bending_hessian(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double kb) {
  using Dual = Eigen::AutoDiffScalar<Eigen::Vector4d>;
  const std::array<double, 4> v0{a.x(), a.y(), b.x(), b.y()};
  std::array<Dual, 4> v;
  for (int k = 0; k < 4; ++k) v[k] = Dual(v0[k], 4, k);
  const std::array<Dual, 4> g = bending_gradient(v, kb);
  Eigen::Matrix4d h;
  for (int r = 0; r < 4; ++r) h.row(r) = g[r].derivatives().transpose();
  return 0.5 * (h + h.transpose());  // symmetric up to round-off already
}

}  // namespace

Eigen::VectorXd area_gradient(const Nodes& x) {
  const auto n = x.cols();
  Eigen::VectorXd g(2 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index ip = (i + 1) % n, im = (i + n - 1) % n;
    g(2 * i) = 0.5 * (x(1, ip) - x(1, im));
    g(2 * i + 1) = 0.5 * (x(0, im) - x(0, ip));
  }
  return g;
}

ForceJacobian force_jacobian(const Membrane& m, const Nodes& x) {
  const int n = static_cast<int>(x.cols());
  const MembraneParameters& p = m.parameters();
  Triplets t;
  t.reserve(static_cast<std::size_t>(n) * 4 * 25);
  // Stretching: spring (i, j = i+1), d = x_j − x_i, the force on j is −k(d) with
  // k = K_l/l0² (1 − l0/l) d, so ∂F_j/∂x_j = −K, ∂F_j/∂x_i = K, and the same for i,
  // K = ∂k/∂d = K_l/l0² [(1 − l0/l) I + (l0/l) d̂ d̂ᵀ].
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const Eigen::Vector2d d = x.col(j) - x.col(i);
    const double l = d.norm();
    const Eigen::Vector2d e = d / l;
    const Eigen::Matrix2d k =
        (p.kl / (p.l0 * p.l0)) * ((1.0 - p.l0 / l) * Eigen::Matrix2d::Identity() + (p.l0 / l) * e * e.transpose());
    add_block(t, i, i, -k);
    add_block(t, j, j, -k);
    add_block(t, i, j, k);
    add_block(t, j, i, k);
  }
  // Bending at node i: E_i(a, b), a = x_i − x_{i−1}, b = x_{i+1} − x_i, so
  // ∂(a, b)/∂(x_{i−1}, x_i, x_{i+1}) = P = [[−I, I, 0], [0, −I, I]] and ∂F/∂x = −Pᵀ H P.
  if (p.kb != 0.0) {
    for (int i = 0; i < n; ++i) {
      const int im = (i + n - 1) % n, ip = (i + 1) % n;
      const Eigen::Vector2d a = x.col(i) - x.col(im), b = x.col(ip) - x.col(i);
      const double la = a.norm(), lb = b.norm();
      if (la * lb + a.dot(b) <= 1e-14 * la * lb) continue;  // θ = ±π: no force, no Jacobian
      const Eigen::Matrix4d h = bending_hessian(a, b, p.kb);
      Eigen::Matrix<double, 4, 6> pm = Eigen::Matrix<double, 4, 6>::Zero();
      pm.block<2, 2>(0, 0) = -Eigen::Matrix2d::Identity();
      pm.block<2, 2>(0, 2) = Eigen::Matrix2d::Identity();
      pm.block<2, 2>(2, 2) = -Eigen::Matrix2d::Identity();
      pm.block<2, 2>(2, 4) = Eigen::Matrix2d::Identity();
      const Eigen::Matrix<double, 6, 6> j6 = -pm.transpose() * h * pm;
      const std::array<int, 3> nodes{im, i, ip};
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) add_block(t, nodes[r], nodes[c], j6.block<2, 2>(2 * r, 2 * c));
    }
  }
  // Area: F = −κ (s − s_e) ∇s, so J = −κ ∇s ∇sᵀ − κ (s − s_e) ∇²s, with the
  // constant ∇²s: ∂(∇_i s)_x/∂y_{i±1} = ±½, ∂(∇_i s)_y/∂x_{i±1} = ∓½.
  ForceJacobian jac;
  jac.kappa = p.ks / (p.area_target * p.area_target);
  jac.g = area_gradient(x);
  const double c = -jac.kappa * (area(x) - p.area_target) * 0.5;
  for (int i = 0; i < n; ++i) {
    const int ip = (i + 1) % n, im = (i + n - 1) % n;
    t.emplace_back(2 * i, 2 * ip + 1, c);
    t.emplace_back(2 * i, 2 * im + 1, -c);
    t.emplace_back(2 * i + 1, 2 * im, c);
    t.emplace_back(2 * i + 1, 2 * ip, -c);
  }
  jac.band.resize(2 * n, 2 * n);
  jac.band.setFromTriplets(t.begin(), t.end());  // duplicates are summed
  return jac;
}

Eigen::MatrixXd ForceJacobian::dense() const { return Eigen::MatrixXd(band) - kappa * g * g.transpose(); }

Eigen::VectorXd ForceJacobian::apply(const Eigen::VectorXd& v) const { return band * v - (kappa * g.dot(v)) * g; }

}  // namespace rbc::membrane
