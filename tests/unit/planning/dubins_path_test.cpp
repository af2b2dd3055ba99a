// Dubins paths against known cases and brute-force integration; exact projection onto lines
// and arcs.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "estimation/pose.hpp"
#include "planning/dubins.hpp"
#include "planning/path.hpp"

namespace scooter::planning {
namespace {

constexpr double kPi = std::numbers::pi;

double heading_diff(double a, double b) {
  return std::abs(estimation::wrap_angle(a - b));
}

TEST(Dubins, StraightLineWhenGoalIsAheadOnTheSameHeading) {
  const DubinsPath d = dubins_shortest({0, 0, 0}, {5, 0, 0}, 1.0);
  ASSERT_TRUE(d.valid);
  EXPECT_NEAR(d.length(), 5.0, 1e-9);
  Path p;
  d.append_to(p);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p.segment(0).kind, Segment::Kind::kLine);
}

TEST(Dubins, UTurnIsTwoQuarterArcsAndTheGap) {
  // Reverse heading 2r to the left: a half circle of radius r (length pi r).
  const double r = 1.5;
  const DubinsPath d = dubins_shortest({0, 0, 0}, {0, 2 * r, kPi}, r);
  ASSERT_TRUE(d.valid);
  EXPECT_NEAR(d.length(), kPi * r, 1e-9);
  // Farther apart: half circle plus the straight gap.
  const DubinsPath e = dubins_shortest({0, 0, 0}, {-2.0, 2 * r, kPi}, r);
  EXPECT_NEAR(e.length(), kPi * r + 2.0, 1e-9);
}

TEST(Dubins, LengthIsSymmetricUnderReversal) {
  // Reversing the direction of travel and swapping the ends mirrors the path: same length.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-6, 6), h(-kPi, kPi);
  for (int i = 0; i < 200; ++i) {
    const Pose2 a{xy(rng), xy(rng), h(rng)}, b{xy(rng), xy(rng), h(rng)};
    const double forward = dubins_shortest(a, b, 1.3).length();
    const double backward =
        dubins_shortest({b.x, b.y, b.heading + kPi}, {a.x, a.y, a.heading + kPi}, 1.3).length();
    EXPECT_NEAR(forward, backward, 1e-7) << i;
  }
}

TEST(Dubins, EveryWordReachesTheGoalExactlyWithBoundedCurvature) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> xy(-5, 5), h(-kPi, kPi);
  const double r = 1.2;
  int solved = 0;
  for (int i = 0; i < 300; ++i) {
    const Pose2 a{xy(rng), xy(rng), h(rng)}, b{xy(rng), xy(rng), h(rng)};
    double best = 1e9;
    for (int w = 0; w < 6; ++w) {
      const DubinsPath d = dubins_word(a, b, r, static_cast<DubinsWord>(w));
      if (!d.valid) continue;
      ++solved;
      best = std::min(best, d.length());
      // Brute force: integrate the kinematic car in small steps, segment by segment.
      Path p;
      d.append_to(p);
      Pose2 q = a;
      for (const Segment& seg : p.segments()) {
        const double kappa = seg.curvature();
        EXPECT_LE(std::abs(kappa), 1.0 / r + 1e-9);
        const int n = 2000;
        const double ds = seg.length / n;
        for (int k = 0; k < n; ++k) {
          const double mid = q.heading + 0.5 * ds * kappa;
          q.x += ds * std::cos(mid);
          q.y += ds * std::sin(mid);
          q.heading += ds * kappa;
        }
      }
      EXPECT_NEAR(q.x, b.x, 1e-5) << dubins_word_name(d.word) << " case " << i;
      EXPECT_NEAR(q.y, b.y, 1e-5) << dubins_word_name(d.word) << " case " << i;
      EXPECT_LT(heading_diff(q.heading, b.heading), 1e-5) << dubins_word_name(d.word);
      // And the closed-form end pose.
      const Pose2 e = p.end_pose();
      EXPECT_NEAR(e.x, b.x, 1e-9);
      EXPECT_NEAR(e.y, b.y, 1e-9);
      EXPECT_LT(heading_diff(e.heading, b.heading), 1e-9);
      EXPECT_NEAR(p.length(), d.length(), 1e-9);
    }
    // Never shorter than the straight-line distance.
    EXPECT_GE(best, std::hypot(b.x - a.x, b.y - a.y) - 1e-9);
    EXPECT_NEAR(dubins_shortest(a, b, r).length(), best, 1e-12);
  }
  EXPECT_GT(solved, 300 * 4);  // the CSC words always exist when the poses are far apart
}

TEST(PathProjection, ExactOnALine) {
  Path p;
  p.append(Segment::line({1, 1}, kPi / 4, 4.0));
  const Eigen::Vector2d dir(std::cos(kPi / 4), std::sin(kPi / 4)), left(-dir.y(), dir.x());
  const Projection r = p.project(Eigen::Vector2d(1, 1) + 2.5 * dir + 0.3 * left);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.s, 2.5, 1e-12);
  EXPECT_NEAR(r.cross_track, 0.3, 1e-12);
  EXPECT_NEAR(r.heading, kPi / 4, 1e-12);
  EXPECT_EQ(r.curvature, 0.0);
  const Projection right = p.project(Eigen::Vector2d(1, 1) + 1.0 * dir - 0.2 * left);
  EXPECT_NEAR(right.cross_track, -0.2, 1e-12);
}

TEST(PathProjection, ExactOnLeftAndRightArcs) {
  // Left arc about (0, 2) of radius 2 from (0, 0) heading east, a quarter turn.
  const Segment left = Segment::arc({0, 2}, 2.0, 0.0, kPi / 2);
  EXPECT_NEAR(left.start.x(), 0.0, 1e-12);
  EXPECT_NEAR(left.start.y(), 0.0, 1e-12);
  Path p;
  p.append(left);
  // A point inside the circle at angle 45 degrees along: left of the path.
  const double phi = kPi / 4;
  const Eigen::Vector2d q =
      Eigen::Vector2d(0, 2) + 1.7 * Eigen::Vector2d(std::sin(phi), -std::cos(phi));
  const Projection r = p.project(q);
  EXPECT_NEAR(r.s, 2.0 * phi, 1e-12);
  EXPECT_NEAR(r.cross_track, 0.3, 1e-12);
  EXPECT_NEAR(r.heading, phi, 1e-12);
  EXPECT_NEAR(r.curvature, 0.5, 1e-12);
  // Right arc: outside the circle is left of the path.
  Path pr;
  pr.append(Segment::arc_from({0, 0, 0}, 2.0, -kPi / 2));
  const Eigen::Vector2d c(0, -2);
  const Eigen::Vector2d q2 = c + 2.4 * Eigen::Vector2d(std::sin(phi), std::cos(phi));
  const Projection r2 = pr.project(q2);
  EXPECT_NEAR(r2.s, 2.0 * phi, 1e-12);
  EXPECT_NEAR(r2.cross_track, 0.4, 1e-12);
  EXPECT_NEAR(r2.curvature, -0.5, 1e-12);
}

TEST(PathProjection, LineArcLineAgreesWithDenseSamplingAndFollowsTheHint) {
  Path p;
  p.append(Segment::line({0, 0}, 0.0, 3.0));
  p.append(Segment::arc_from({3, 0, 0}, 1.8, kPi / 2));
  const Pose2 e = p.end_pose();
  p.append(Segment::line(e.position(), e.heading, 3.0));
  EXPECT_NEAR(p.length(), 6.0 + 1.8 * kPi / 2, 1e-12);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> x(-1, 6), y(-1, 5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d q(x(rng), y(rng));
    const Projection r = p.project(q);
    double best = 1e9;
    for (int k = 0; k <= 20000; ++k) {
      const Pose2 s = p.pose_at(p.length() * k / 20000.0);
      best = std::min(best, (s.position() - q).norm());
    }
    EXPECT_NEAR(r.distance, best, 1e-3) << q.transpose();
    EXPECT_LE(r.distance, best + 1e-12);
  }
  // With a hint the window decides: near the first line's end the arc's start wins.
  const Projection h = p.project({3.5, 0.1}, 3.2, 0.5, 1.0);
  EXPECT_EQ(h.segment, 1u);
}

}  // namespace
}  // namespace scooter::planning
