// Channel geometry of MODEL.md §4: derived numbers, continuity, signed distance.
#include <rbc/cases/channel.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace rbc::cases {
namespace {

TEST(Channel, ModelStenosisHasTheDerivedThroat) {
  const ChannelGeometry g(ChannelParams{});
  // MODEL.md: L_t = 5.1 um, alpha = 43.57 deg, delta = 2.038 um, h3 = 5.72 um.
  EXPECT_NEAR(g.transition_length(), 5.1e-6, 1e-12);
  EXPECT_NEAR(g.entry_arc_angle() * 180 / std::numbers::pi, 43.57, 0.01);
  EXPECT_NEAR(g.throat_height(), 5.72e-6, 0.005e-6);
  EXPECT_NEAR(g.stenosis_start(), 24.5e-6, 1e-12);
  EXPECT_NEAR(g.stenosis_end(), 35.3e-6, 1e-12);
  EXPECT_NEAR(g.throat_start(), 29.6e-6, 1e-12);
  EXPECT_NEAR(g.throat_end(), 30.2e-6, 1e-12);
}

TEST(Channel, WallIsContinuousAndMonotoneThroughTheTransitions) {
  const ChannelGeometry g(ChannelParams{});
  // Steps of 1 nm: the steepest wall slope is tan(43.57 deg) = 0.95, so a
  // change of more than 1 nm per step is a jump, not the arc.
  const double dx = 1e-9;
  double prev = g.half_height(0.0);
  for (double x = dx; x < g.length(); x += dx) {
    const double h = g.half_height(x);
    ASSERT_LT(std::abs(h - prev), dx) << "jump at x = " << x;
    if (x < g.throat_start()) {
      EXPECT_LE(h, prev + 1e-15);
    }
    if (x > g.throat_end()) {
      EXPECT_GE(h, prev - 1e-15);
    }
    prev = h;
  }
  EXPECT_NEAR(g.half_height(10e-6), 4.9e-6, 1e-15);
  EXPECT_NEAR(g.half_height(29.9e-6), 0.5 * g.throat_height(), 1e-15);
  EXPECT_NEAR(g.half_height(40e-6), 4.9e-6, 1e-15);
  EXPECT_NEAR(g.half_height(45e-6 + 10e-6), 4.9e-6, 1e-15);  // periodic
}

TEST(Channel, GivenThroatHeightDerivesTheRadii) {
  ChannelParams p;
  p.throat_height = 4.0e-6;
  const ChannelGeometry g(p);
  EXPECT_NEAR(g.throat_height(), 4.0e-6, 1e-15);
  EXPECT_NEAR(g.half_height(29.9e-6), 2.0e-6, 1e-15);
  // R = (L_t^2 + delta^2) / (2 delta) with delta = 2.9 um.
  const double r = (5.1e-6 * 5.1e-6 + 2.9e-6 * 2.9e-6) / (2 * 2.9e-6);
  EXPECT_NEAR(g.params().r1 + g.params().r2, r, 1e-15);
}

TEST(Channel, SignedDistanceIsPositiveInsideAndExactOnLinesAndArcs) {
  const ChannelGeometry g(ChannelParams{});
  EXPECT_NEAR(g.signed_distance({10e-6, 0.0}), 4.9e-6, 1e-15);
  EXPECT_NEAR(g.signed_distance({10e-6, 4.0e-6}), 0.9e-6, 1e-15);
  EXPECT_NEAR(g.signed_distance({10e-6, -5.2e-6}), -0.3e-6, 1e-15);
  EXPECT_NEAR(g.signed_distance({29.9e-6, 0.0}), 0.5 * g.throat_height(), 1e-15);
  // On the first entry arc (centre (24.5, 4.9 - 3.7) um, radius 3.7 um): a point
  // 0.1 um inside along the radius at 20 degrees is 0.1 um from the wall.
  const Eigen::Vector2d c(24.5e-6, 4.9e-6 - 3.7e-6);
  const double a = 20.0 * std::numbers::pi / 180;
  const Eigen::Vector2d dir(std::sin(a), std::cos(a));
  EXPECT_NEAR(g.signed_distance(c + (3.7e-6 - 0.1e-6) * dir), 0.1e-6, 1e-13);
  EXPECT_NEAR(g.signed_distance(c + (3.7e-6 + 0.1e-6) * dir), -0.1e-6, 1e-13);
  // Mirror symmetry.
  EXPECT_NEAR(g.signed_distance(c + 3.6e-6 * dir), g.signed_distance({(c + 3.6e-6 * dir).x(), -(c + 3.6e-6 * dir).y()}),
              1e-18);
}

TEST(Channel, NearestWallPointLiesOnTheWallAlongTheDistancesGradient) {
  const ChannelGeometry g(ChannelParams{});
  // Points on both walls' lines and arcs, inside and beyond the wall, and
  // across the periodic seam (x < 0 and x > L stay at their own image).
  const double xs[] = {-0.3e-6, 1e-6, 25.1e-6, 27.0e-6, 28.9e-6, 29.9e-6, 31.0e-6, 33.5e-6, 45.2e-6};
  const double offsets[] = {-0.05e-6, 0.01e-6, 0.1e-6, 0.6e-6};
  const double e = 1e-10;
  int checked = 0;
  for (const double x : xs) {
    for (const double side : {1.0, -1.0}) {
      for (const double o : offsets) {
        const Eigen::Vector2d p(x, side * (g.half_height(x) - o));
        const ChannelGeometry::WallFoot w = g.nearest_wall(p);
        EXPECT_DOUBLE_EQ(w.distance, g.signed_distance(p));
        EXPECT_NEAR(w.normal.norm(), 1.0, 1e-12);
        // The foot is on the wall, at the distance, along the normal.
        EXPECT_NEAR(g.signed_distance(w.point), 0.0, 1e-15) << x << " " << side << " " << o;
        EXPECT_NEAR((p - (w.point + w.distance * w.normal)).norm(), 0.0, 1e-14) << x << " " << side << " " << o;
        EXPECT_LT(std::abs(w.point.x() - p.x()), 1e-6) << "the foot is at p's own periodic image";
        // The normal is the signed distance's gradient (central differences).
        const Eigen::Vector2d grad(
            (g.signed_distance(p + Eigen::Vector2d(e, 0)) - g.signed_distance(p - Eigen::Vector2d(e, 0))) / (2 * e),
            (g.signed_distance(p + Eigen::Vector2d(0, e)) - g.signed_distance(p - Eigen::Vector2d(0, e))) / (2 * e));
        EXPECT_NEAR((grad - w.normal).norm(), 0.0, 1e-5) << x << " " << side << " " << o;
        // Into the fluid: a small step along it from the wall is in the fluid.
        EXPECT_GT(g.signed_distance(w.point + 1e-9 * w.normal), 0.0);
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 72);
}

TEST(Channel, PoiseuillePeakMatchesTheModel) {
  // MODEL.md §2: u_max = 0.12005 m/s, Re = 1.17649.
  const double u = poiseuille_u_max(1e7, 9.8e-6, 1e-3);
  EXPECT_NEAR(u, 0.12005, 5e-6);
  EXPECT_NEAR(1000 * u * 9.8e-6 / 1e-3, 1.17649, 5e-5);
}

}  // namespace
}  // namespace rbc::cases
