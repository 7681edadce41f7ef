// shared_membrane: exact forces, invariances, rest shape, metrics (MODEL.md §1, §5).
#include <rbc/membrane/jacobian.hpp>
#include <rbc/membrane/membrane.hpp>
#include <rbc/membrane/metrics.hpp>
#include <rbc/membrane/rest_shape.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace rbc::membrane {
namespace {

constexpr double kR0 = 2.8e-6;
constexpr double kL0 = 0.2e-6;

MembraneParameters model_parameters() { return {88, 5e-8, 5e-10, 1e-5, kL0, 0.55 * std::numbers::pi * kR0 * kR0}; }

// A circle with random radial and tangential noise: no symmetry left.
Nodes random_shape(unsigned seed, double amplitude = 0.15) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Nodes x = circle(88, kR0, {1.3e-6, -0.4e-6}, 0.3);
  for (Eigen::Index i = 0; i < x.cols(); ++i) x.col(i) += amplitude * kL0 * Eigen::Vector2d(u(rng), u(rng));
  return x;
}

// max_i |F_i − (−∇E)_i| / max_i |F_i| by central differences.
template <class EnergyFn, class ForceFn>
double fd_relative_error(const Nodes& x, EnergyFn energy, ForceFn force) {
  Nodes f = Nodes::Zero(2, x.cols());
  force(x, f);
  const double eps = 1e-6 * kL0;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    for (int c = 0; c < 2; ++c) {
      Nodes xp = x, xm = x;
      xp(c, i) += eps;
      xm(c, i) -= eps;
      const double fd = -(energy(xp) - energy(xm)) / (2 * eps);
      worst = std::max(worst, std::abs(fd - f(c, i)));
    }
  }
  return worst / f.colwise().norm().maxCoeff();
}

// Tolerance from the issue: the force equals −∇E to 1e-6 relative.
constexpr double kFdTolerance = 1e-6;

TEST(MembraneTerms, StretchingForceIsMinusGradient) {
  const StretchingTerm t{5e-8, kL0};
  for (unsigned seed : {1u, 2u, 3u}) {
    const Nodes x = random_shape(seed);
    EXPECT_LT(
        fd_relative_error(
            x, [&](const Nodes& y) { return t.energy(y); }, [&](const Nodes& y, Nodes& f) { t.add_forces(y, f); }),
        kFdTolerance);
  }
}

TEST(MembraneTerms, BendingForceIsMinusGradient) {
  const BendingTerm t{5e-10};
  for (unsigned seed : {4u, 5u, 6u}) {
    const Nodes x = random_shape(seed, 0.4);
    EXPECT_LT(
        fd_relative_error(
            x, [&](const Nodes& y) { return t.energy(y); }, [&](const Nodes& y, Nodes& f) { t.add_forces(y, f); }),
        kFdTolerance);
  }
}

TEST(MembraneTerms, AreaForceIsMinusGradient) {
  const AreaTerm t{1e-5, 0.55 * std::numbers::pi * kR0 * kR0};
  for (unsigned seed : {7u, 8u}) {
    const Nodes x = random_shape(seed);
    EXPECT_LT(
        fd_relative_error(
            x, [&](const Nodes& y) { return t.energy(y); }, [&](const Nodes& y, Nodes& f) { t.add_forces(y, f); }),
        kFdTolerance);
  }
}

TEST(MembraneTerms, WholeMembraneForceIsMinusGradient) {
  const Membrane m(model_parameters());
  const Nodes x = random_shape(11, 0.3);
  EXPECT_LT(fd_relative_error(
                x, [&](const Nodes& y) { return m.energy(y); }, [&](const Nodes& y, Nodes& f) { m.forces(y, f); }),
            kFdTolerance);
}

TEST(MembraneTerms, InternalForcesHaveNoNetForceOrTorque) {
  const Membrane m(model_parameters());
  const Nodes x = random_shape(12, 0.3);
  Nodes f;
  m.forces(x, f);
  const double scale = f.colwise().norm().maxCoeff();
  const Eigen::Vector2d net = f.rowwise().sum();
  double torque = 0.0;
  for (Eigen::Index i = 0; i < x.cols(); ++i) torque += x(0, i) * f(1, i) - x(1, i) * f(0, i);
  // Round-off of a sum of 88 terms of size `scale`: 1e-12 relative is generous and still 1e4 below any real defect.
  EXPECT_LT(net.norm() / scale, 1e-12);
  EXPECT_LT(std::abs(torque) / (scale * kR0), 1e-12);
}

TEST(MembraneTerms, CircleAtRestLengthHasNoStretchingForce) {
  // Chord 2 R sin(π/N) = l0 exactly.
  const double r = kL0 / (2.0 * std::sin(std::numbers::pi / 88));
  const Nodes x = circle(88, r, {0.5e-6, 0.2e-6}, 0.1);
  const StretchingTerm t{5e-8, kL0};
  Nodes f = Nodes::Zero(2, 88);
  const double e = t.add_forces(x, f);
  EXPECT_LT(e, 1e-28);
  EXPECT_LT(f.colwise().norm().maxCoeff(), 1e-12 * 5e-8 / kL0);
}

TEST(MembraneTerms, FoldIsReportedAndForcesStayFinite) {
  // A spike: the ring turns back at its tip (node 4) by π − 2 atan(ε); no other corner is sharp.
  const double eps = 5e-4;
  Nodes x(2, 8);
  x << 0, 1, 2, 3, 4, 3, 1.5, 0,  //
      0, 0, 0, 0, eps, 2 * eps, 1, 1;
  const double phi = std::numbers::pi - 2 * std::atan(eps);
  const BendingTerm t{5e-10};
  Nodes f = Nodes::Zero(2, 8);
  std::optional<FoldReport> fold;
  const double e = t.add_forces(x, f, &fold);
  ASSERT_TRUE(fold.has_value());
  EXPECT_EQ(fold->node, 4);
  EXPECT_NEAR(std::abs(fold->angle), phi, 1e-9);
  EXPECT_TRUE(std::isfinite(e));
  EXPECT_TRUE(f.allFinite());

  // Exactly π: infinite energy, still no NaN, still reported.
  x.col(4) = Eigen::Vector2d(4, 0);
  x.col(5) = Eigen::Vector2d(3, 0);  // tip folded flat: θ = π exactly at node 4
  f.setZero();
  fold.reset();
  t.add_forces(x, f, &fold);
  EXPECT_TRUE(fold.has_value());
  EXPECT_TRUE(f.allFinite());
}

TEST(MembraneTerms, FoldIsReportedExactlyPastTheFoldAngle) {
  // One corner (node 1 of a thin triangle) turning by the fold angle ± 1e-7 rad:
  // reported past it, not short of it (the test skips atan2 only far from it).
  const BendingTerm t{5e-10};
  for (const double delta : {-1e-7, 1e-7}) {
    const double theta = t.fold_angle + delta;  // the turn at node 1: its exterior angle
    Nodes x(2, 3);
    x << 0, 1, 1 + std::cos(theta), 0, 0, std::sin(theta);
    Nodes f = Nodes::Zero(2, 3);
    std::optional<FoldReport> fold;
    t.add_forces(x, f, &fold);
    EXPECT_EQ(fold.has_value(), delta > 0.0) << "delta " << delta;
    if (fold) {
      EXPECT_EQ(fold->node, 1);
      EXPECT_NEAR(fold->angle, theta, 1e-12);
    }
  }
}

TEST(MembraneTerms, NoFoldOnASmoothShape) {
  const BendingTerm t{5e-10};
  Nodes f = Nodes::Zero(2, 88);
  std::optional<FoldReport> fold;
  t.add_forces(random_shape(3), f, &fold);
  EXPECT_FALSE(fold.has_value());
}

// ∂F/∂x by central differences of the exact forces, column by column.
Eigen::MatrixXd fd_jacobian(const Membrane& m, const Nodes& x) {
  const auto n = x.cols();
  const double eps = 1e-4 * kL0;
  Eigen::MatrixXd j(2 * n, 2 * n);
  Nodes xp = x, fp(2, n), fm(2, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    for (int d = 0; d < 2; ++d) {
      xp(d, k) = x(d, k) + eps;
      (void)m.forces(xp, fp);
      xp(d, k) = x(d, k) - eps;
      (void)m.forces(xp, fm);
      xp(d, k) = x(d, k);
      const Eigen::Matrix2Xd col = (fp - fm) / (2 * eps);
      j.col(2 * k + d) = Eigen::Map<const Eigen::VectorXd>(col.data(), 2 * n);
    }
  }
  return j;
}

// The library's Jacobian against finite differences of the forces, term by
// term and together, on shapes with no symmetry left and with the area off
// its target (so the area term's curvature part is not zero): central
// differences are accurate to ~(eps/l0)² ≈ 1e-8, so 1e-6 of the largest entry.
TEST(MembraneJacobian, EqualsFiniteDifferencesOfTheForces) {
  for (unsigned seed : {11u, 12u, 13u}) {
    const Nodes x = random_shape(seed, 0.4);
    MembraneParameters all = model_parameters();
    all.area_target *= 1.1;
    MembraneParameters only_l = all, only_b = all, only_s = all;
    only_l.kb = only_l.ks = 0.0;
    only_b.kl = only_b.ks = 0.0;
    only_s.kl = only_s.kb = 0.0;
    for (const MembraneParameters& p : {only_l, only_b, only_s, all}) {
      const Membrane m(p);
      const Eigen::MatrixXd exact = force_jacobian(m, x).dense();
      const Eigen::MatrixXd fd = fd_jacobian(m, x);
      const double scale = fd.cwiseAbs().maxCoeff();
      ASSERT_GT(scale, 0.0);
      EXPECT_LT((exact - fd).cwiseAbs().maxCoeff() / scale, 1e-6)
          << "seed " << seed << " kl " << p.kl << " kb " << p.kb << " ks " << p.ks;
    }
  }
}

// J is −∇²E: symmetric; rigid translations are in its null space (no net
// force arises from a shift); apply() is the dense product; the band reaches
// two nodes either side.
TEST(MembraneJacobian, IsSymmetricBandedPlusRankOneAndAnnihilatesTranslations) {
  MembraneParameters p = model_parameters();
  p.area_target *= 0.95;
  const Membrane m(p);
  const Nodes x = random_shape(21, 0.3);
  const ForceJacobian j = force_jacobian(m, x);
  const Eigen::MatrixXd d = j.dense();
  const double scale = d.cwiseAbs().maxCoeff();
  EXPECT_LT((d - d.transpose()).cwiseAbs().maxCoeff(), 1e-12 * scale);
  for (int c = 0; c < 2; ++c) {
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(2 * x.cols());
    for (Eigen::Index k = 0; k < x.cols(); ++k) shift(2 * k + c) = 1.0;
    EXPECT_LT((d * shift).cwiseAbs().maxCoeff(), 1e-9 * scale) << "component " << c;
  }
  const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(2 * x.cols(), -1.0, 2.0);
  EXPECT_LT((j.apply(v) - d * v).cwiseAbs().maxCoeff(), 1e-12 * (d * v).cwiseAbs().maxCoeff());
  const auto n = static_cast<int>(x.cols());
  for (int k = 0; k < j.band.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(j.band, k); it; ++it) {
      const int a = static_cast<int>(it.row()) / 2, b = static_cast<int>(it.col()) / 2;
      const int gap = std::min((a - b + n) % n, (b - a + n) % n);
      EXPECT_LE(gap, 2) << "entry (" << it.row() << ", " << it.col() << ")";
    }
  }
}

TEST(RestShape, ConvergesToABiconcaveShapeOfTheTargetAreaAndPerimeter) {
  const Membrane m(model_parameters());
  const RestShapeResult r = relax_rest_shape(m, kR0);
  ASSERT_TRUE(r.converged) << "iterations " << r.iterations << " max|F| " << r.max_force;
  EXPECT_LT(r.max_force, 1e-9 * 5e-8 / kL0);
  const double s_e = m.parameters().area_target;
  // Done-when criteria of the foundation issue.
  EXPECT_NEAR(area(r.nodes) / s_e, 1.0, 1e-3);
  EXPECT_NEAR(perimeter(r.nodes) / (88 * kL0), 1.0, 5e-3);
  // Long axis along y, centroid at the origin.
  EXPECT_GT(height_y(r.nodes), length_x(r.nodes));
  EXPECT_LT(centroid(r.nodes).norm(), 1e-12);
  // Biconcave: thinner at the centre than at its thickest.
  const double centre = thickness_at(r.nodes, 0.0);
  double thickest = 0.0;
  for (int k = -50; k <= 50; ++k)
    thickest = std::max(thickest, thickness_at(r.nodes, 0.45 * height_y(r.nodes) * k / 50));
  EXPECT_LT(centre, 0.9 * thickest);
  // The forces really vanish at the result (not just in the optimiser's units).
  Nodes f;
  m.forces(r.nodes, f);
  EXPECT_LT(f.colwise().norm().maxCoeff(), 1e-9 * 5e-8 / kL0 * 1.0001);
}

TEST(RestShape, NonFiniteForceStopsAtOnceWithTheNodeAndIteration) {
  // Springs 25x too long for the initial circle (l0 = 5 um, 88 nodes, R0 = 2.8 um):
  // the first versions ran the 2e6 iterations on NaN and reported max|F| = -nan.
  MembraneParameters p = model_parameters();
  p.l0 = 5e-6;
  const Membrane m(p);
  int calls = 0;
  RestShapeOptions opt;
  opt.progress_every = 1000;
  opt.progress = [&](int, double) { ++calls; };
  const RestShapeResult r = relax_rest_shape(m, kR0, opt);
  EXPECT_FALSE(r.converged);
  ASSERT_FALSE(r.failure.empty()) << "iterations " << r.iterations << " max|F| " << r.max_force;
  EXPECT_NE(r.failure.find("non-finite at node"), std::string::npos) << r.failure;
  EXPECT_LT(r.iterations, 1'000'000) << "stopped at the first non-finite force, not at the cap";
  EXPECT_FALSE(std::isnan(r.max_force)) << "no NaN reaches the caller as a number";
  EXPECT_EQ(calls, std::max(0, r.iterations - 1) / 1000) << "the progress callback saw every 1000th iteration";
}

TEST(RestShape, ProgressIsReportedAndChangesNothing) {
  const Membrane m(model_parameters());
  RestShapeOptions opt;
  std::vector<double> seen;
  opt.progress = [&](int, double f) { seen.push_back(f); };
  const RestShapeResult quiet = relax_rest_shape(m, kR0);
  const RestShapeResult loud = relax_rest_shape(m, kR0, opt);
  ASSERT_TRUE(loud.converged);
  EXPECT_TRUE(loud.failure.empty());
  EXPECT_EQ(static_cast<int>(seen.size()), loud.iterations / opt.progress_every);
  EXPECT_EQ(loud.iterations, quiet.iterations);
  EXPECT_EQ((loud.nodes - quiet.nodes).cwiseAbs().maxCoeff(), 0.0) << "bit-identical with and without progress";
}

TEST(Metrics, SquareHasKnownAreaPerimeterCentroidAndExtents) {
  Nodes sq(2, 4);
  sq << 1, 3, 3, 1,  //
      2, 2, 4, 4;
  EXPECT_DOUBLE_EQ(area(sq), 4.0);
  EXPECT_DOUBLE_EQ(perimeter(sq), 8.0);
  EXPECT_NEAR((centroid(sq) - Eigen::Vector2d(2, 3)).norm(), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(length_x(sq), 2.0);
  EXPECT_DOUBLE_EQ(height_y(sq), 2.0);
  EXPECT_DOUBLE_EQ(deformation_index(sq), 1.0);
  EXPECT_DOUBLE_EQ(thickness_at(sq, 3.0), 2.0);
  EXPECT_DOUBLE_EQ(thickness_at(sq, 5.0), 0.0);
}

TEST(Metrics, SelfIntersectionFindsTheCrossingSegmentsAndNothingOnASimpleRing) {
  EXPECT_FALSE(self_intersection(circle(88, 2.0, {0, 0})));
  Nodes sq(2, 4);
  sq << 1, 3, 3, 1,  //
      2, 2, 4, 4;
  EXPECT_FALSE(self_intersection(sq)) << "adjacent segments share a node, which is not a crossing";
  // A bow tie: 0-1 and 2-3 cross at (2, 3).
  Nodes bow(2, 4);
  bow << 1, 3, 1, 3,  //
      2, 4, 4, 2;
  const auto cross = self_intersection(bow);
  ASSERT_TRUE(cross);
  EXPECT_EQ(*cross, (std::pair<int, int>{0, 2}));
  // A ring folded over itself: one node pulled across the far side.
  Nodes c = circle(88, 2.0, {0, 0});
  c.col(10) = Eigen::Vector2d(-2.5, 0.1);
  const auto fold = self_intersection(c);
  ASSERT_TRUE(fold);
  EXPECT_TRUE(fold->first == 9 || fold->first == 10) << fold->first << ", " << fold->second;
}

TEST(Metrics, RegularPolygonAreaAndEllipseDeformationIndex) {
  const Nodes c = circle(88, 2.0, {0, 0});
  EXPECT_NEAR(area(c), 0.5 * 88 * 4.0 * std::sin(2 * std::numbers::pi / 88), 1e-12);
  Nodes e = circle(360, 1.0);
  e.row(0) *= 3.0;  // ellipse with semi-axes 3 and 1
  EXPECT_NEAR(deformation_index(e), 3.0, 1e-12);
  EXPECT_NEAR(area(e), 3.0 * std::numbers::pi, 3.0 * std::numbers::pi * 1e-3);
}

TEST(Metrics, MeanVelocityAndWallDistance) {
  Nodes v(2, 3);
  v << 1, 2, 3, 0, 0, 3;
  EXPECT_NEAR((mean_velocity(v) - Eigen::Vector2d(2, 1)).norm(), 0.0, 1e-15);
  const Nodes c = circle(64, 1.0, {0.0, 0.5});
  // Wall y = 2 (fluid below): signed distance 2 − y, smallest at the top node y = 1.5.
  const double gap = min_wall_distance(c, [](const Eigen::Vector2d& p) { return 2.0 - p.y(); });
  EXPECT_NEAR(gap, 0.5, 1e-12);
}

}  // namespace
}  // namespace rbc::membrane
