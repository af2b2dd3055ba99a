// The exploration policies' geometry (Sim and Dudek 2003 V), the primitives planned from a
// pose, and the safety bumper.
#include "planning/exploration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace scooter::planning {
namespace {

constexpr double kStep = 0.2;

ExplorationParams params() {
  ExplorationParams p;
  p.step_m = kStep;
  p.wheelbase_m = 1.0;
  return p;
}

// Twice the signed area of a closed polygon: + counter-clockwise.
double signed_area(const std::vector<Eigen::Vector2d>& pts) {
  double a = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d& p = pts[i];
    const Eigen::Vector2d& q = pts[(i + 1) % pts.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return a;
}

std::vector<Eigen::Vector2d> round_points(const ExplorationPlanner& planner, int k) {
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < planner.points_in_round(k); ++i) pts.push_back(planner.point(k, i));
  return pts;
}

TEST(ExplorationPolicyNames, ParsesTheSixLowerCaseNamesAndNothingElse) {
  for (ExplorationPolicy p : kExplorationPolicies) {
    EXPECT_EQ(parse_exploration_policy(to_string(p)), p);
  }
  EXPECT_FALSE(parse_exploration_policy("SeedSpreader"));
  EXPECT_FALSE(parse_exploration_policy("spiral"));
  EXPECT_EQ(exploration_policy_choices(),
            "seedspreader, concentric, figureeight, random, triangle, star");
  EXPECT_STREQ(paper_name(ExplorationPolicy::kFigureEight), "FigureEight");
}

TEST(ExplorationPolicyGeometry, ConcentricRingsGrowByAStepAndAlternateDirection) {
  const ExplorationPlanner planner(ExplorationPolicy::kConcentric, params(), {0, 0}, 1);
  for (int k = 1; k <= 6; ++k) {
    const auto pts = round_points(planner, k);
    EXPECT_GE(static_cast<int>(pts.size()), 6);
    for (const auto& p : pts) EXPECT_NEAR(p.norm(), k * kStep, 1e-9) << "ring " << k;
    // Neighbouring targets about a step apart along the ring.
    EXPECT_NEAR((pts[1] - pts[0]).norm(), kStep, 0.25 * kStep) << "ring " << k;
    if (k % 2 == 1) {
      EXPECT_GT(signed_area(pts), 0.0) << "ring " << k << " counter-clockwise";
    } else {
      EXPECT_LT(signed_area(pts), 0.0) << "ring " << k << " clockwise";
    }
  }
}

TEST(ExplorationPolicyGeometry, FigureEightIsTwoLoopsTouchingAtTheStart) {
  const ExplorationPlanner planner(ExplorationPolicy::kFigureEight, params(), {0, 0}, 1);
  for (int k = 1; k <= 5; ++k) {
    const auto pts = round_points(planner, k);
    ASSERT_EQ(pts.size() % 2, 0u);
    const size_t n = pts.size() / 2;
    const std::vector<Eigen::Vector2d> first(pts.begin(), pts.begin() + n);
    const std::vector<Eigen::Vector2d> second(pts.begin() + n, pts.end());
    // Each loop ends back at the start.
    EXPECT_LT(first.back().norm(), 1e-9);
    EXPECT_LT(second.back().norm(), 1e-9);
    const double r = k * kStep;
    for (const auto& p : first) {
      EXPECT_GE(p.y(), -1e-9);
      EXPECT_NEAR((p - Eigen::Vector2d(0, r)).norm(), r, 1e-9);
    }
    for (const auto& p : second) {
      EXPECT_LE(p.y(), 1e-9);
      EXPECT_NEAR((p - Eigen::Vector2d(0, -r)).norm(), r, 1e-9);
    }
    // The left loop counter-clockwise, the right one clockwise: an eight, not two circles
    // the same way.
    EXPECT_GT(signed_area(first), 0.0);
    EXPECT_LT(signed_area(second), 0.0);
  }
}

TEST(ExplorationPolicyGeometry, TriangleHasThreeStraightLegsGrowingByAStepOfInradius) {
  const ExplorationPlanner planner(ExplorationPolicy::kTriangle, params(), {0, 0}, 1);
  for (int k = 1; k <= 4; ++k) {
    const auto pts = round_points(planner, k);
    ASSERT_EQ((pts.size() - 1) % 3, 0u);
    const size_t n = (pts.size() - 1) / 3;
    const double rho = 2.0 * k * kStep;
    EXPECT_NEAR(pts.front().norm(), rho, 1e-9);
    EXPECT_LT((pts.back() - pts.front()).norm(), 1e-9) << "closes at the first vertex";
    for (int leg = 0; leg < 3; ++leg) {
      const Eigen::Vector2d a = pts[leg * n], b = pts[(leg + 1) * n];
      EXPECT_NEAR(a.norm(), rho, 1e-9);
      EXPECT_NEAR((b - a).norm(), std::sqrt(3.0) * rho, 1e-9) << "equilateral";
      const Eigen::Vector2d u = (b - a).normalized();
      for (size_t j = leg * n; j <= (leg + 1) * n; ++j) {
        const Eigen::Vector2d d = pts[j] - a;
        EXPECT_NEAR(u.x() * d.y() - u.y() * d.x(), 0.0, 1e-9) << "on the leg";
        // Each leg's inradius (distance from the centre) is k steps.
        const double dist = std::abs(u.x() * a.y() - u.y() * a.x());
        EXPECT_NEAR(dist, k * kStep, 1e-9);
      }
      EXPECT_NEAR((pts[leg * n + 1] - a).norm(), kStep, 0.25 * kStep) << "a target every step";
    }
  }
}

TEST(ExplorationPolicyGeometry, StarReturnsToTheCentreBetweenRaysThatGrow) {
  const ExplorationPlanner planner(ExplorationPolicy::kStar, params(), {0, 0}, 1);
  for (int k = 1; k <= 4; ++k) {
    const auto pts = round_points(planner, k);
    const int per_ray = 2 * k;
    ASSERT_EQ(pts.size() % per_ray, 0u);
    const int rays = static_cast<int>(pts.size()) / per_ray;
    EXPECT_GE(rays, 6);
    for (int ray = 0; ray < rays; ++ray) {
      const Eigen::Vector2d tip = pts[ray * per_ray + k - 1];
      EXPECT_NEAR(tip.norm(), k * kStep, 1e-9) << "round " << k << " ray " << ray;
      EXPECT_LT(pts[(ray + 1) * per_ray - 1].norm(), 1e-9) << "back at the centre";
      for (int j = 0; j < per_ray - 1; ++j) {
        const Eigen::Vector2d p = pts[ray * per_ray + j];
        EXPECT_NEAR(std::abs(tip.x() * p.y() - tip.y() * p.x()), 0.0, 1e-9) << "on the ray";
      }
    }
  }
}

TEST(ExplorationPolicyGeometry, SeedSpreaderZigZagsAlongLanesThatAlternate) {
  const ExplorationPlanner planner(ExplorationPolicy::kSeedSpreader, params(), {0, 0}, 1);
  const int m = planner.points_in_round(1) - 1;
  EXPECT_EQ(m, 14);  // 2.8 m lanes, a target every 0.2 m
  for (int k = 1; k <= 4; ++k) {
    const auto pts = round_points(planner, k);
    const double dir = k % 2 == 1 ? 1.0 : -1.0;
    for (int i = 0; i + 1 < static_cast<int>(pts.size()); ++i) {
      EXPECT_NEAR(pts[i + 1].x() - pts[i].x(), dir * kStep, 1e-9) << "along the lane";
      // The zig-zag: every other target a step across, so the first lane spans two dimensions.
      EXPECT_NEAR(std::abs(pts[i + 1].y() - pts[i].y()), kStep, 1e-9);
    }
    EXPECT_NEAR(pts.front().y(), 2.0 * (k - 1) * kStep, 1e-9) << "lanes two steps apart";
  }
}

// Executing the planned primitives exactly moves the pivot to every target in order.
TEST(ExplorationPlanner, ExactExecutionVisitsTheTargetsWithTheHeadingInReachOfTheMap) {
  for (ExplorationPolicy policy :
       {ExplorationPolicy::kConcentric, ExplorationPolicy::kFigureEight,
        ExplorationPolicy::kTriangle, ExplorationPolicy::kStar, ExplorationPolicy::kSeedSpreader}) {
    const Eigen::Vector3d start(3.0, 2.0, 0.0);
    const Eigen::Vector2d origin = pivot_of(start, 1.0);
    ExplorationPlanner planner(policy, params(), origin, 1);
    Eigen::Vector3d pose = start;
    int translations = 0, rotations = 0;
    for (int step = 0; step < 400; ++step) {
      const ExplorationAction a = planner.next_action(pose);
      pose = apply_action(a, pose, 1.0);
      EXPECT_LE(std::abs(pose.z()), M_PI / 2.0 + 1e-9) << to_string(policy);
      if (a.kind == ExplorationAction::Kind::kTranslate) {
        ++translations;
        // The pivot lands on the target, within the heading tolerance's sideways error.
        EXPECT_LT((pivot_of(pose, 1.0) - a.target).norm(),
                  std::abs(a.translate_m) * params().heading_tolerance_rad + 1e-9)
            << to_string(policy) << " step " << step;
      } else {
        ++rotations;
        EXPECT_GT(std::abs(a.rotate_rad), params().heading_tolerance_rad);
        EXPECT_LT((pivot_of(pose, 1.0) - a.target).norm(), 10.0);
      }
    }
    EXPECT_GE(translations, 200) << to_string(policy) << ": never two rotations in a row";
    EXPECT_GT(rotations, 0) << to_string(policy);
    EXPECT_GT(planner.round(), 1) << to_string(policy);
  }
}

TEST(ExplorationPlanner, RotatesThenTranslatesAndReversesToATargetBehind) {
  ExplorationPlanner planner(ExplorationPolicy::kConcentric, params(), {0, 0}, 1);
  // The first target is (0.2, 0) about the origin; the pivot 1 m behind a front wheel at the
  // origin facing +x is at (-1, 0): straight ahead, no rotation.
  ExplorationAction a = planner.next_action({0.0, 0.0, 0.0});
  EXPECT_EQ(a.kind, ExplorationAction::Kind::kTranslate);
  EXPECT_NEAR(a.translate_m, 1.2, 1e-9);
  // A target straight behind (pivot at (1.4, 0)): in reverse, no turn of the body.
  ExplorationPlanner behind(ExplorationPolicy::kConcentric, params(), {0, 0}, 1);
  a = behind.next_action({2.4, 0.0, 0.0});
  EXPECT_EQ(a.kind, ExplorationAction::Kind::kTranslate);
  EXPECT_NEAR(a.translate_m, -1.2, 1e-9);
  // A target to the left: a rotation first, then the translation.
  ExplorationPlanner left(ExplorationPolicy::kConcentric, params(), {0, 0}, 1);
  // The pivot at (1.2, -2): the target is ahead-left, 117 deg, beyond the pan head's reach of
  // the map heading, so the body turns to -63 deg to reverse to it.
  a = left.next_action({1.2, -1.0, M_PI / 2.0});
  ASSERT_EQ(a.kind, ExplorationAction::Kind::kRotate);
  EXPECT_NEAR(a.rotate_rad, std::atan2(-2.0, 1.0) - M_PI / 2.0, 1e-9);
  const Eigen::Vector3d turned = apply_action(a, {1.2, -1.0, M_PI / 2.0}, 1.0);
  EXPECT_NEAR((pivot_of(turned, 1.0) - Eigen::Vector2d(1.2, -2.0)).norm(), 0.0, 1e-9)
      << "a rotation pivots about the rear axle";
  a = left.next_action(turned);
  EXPECT_EQ(a.kind, ExplorationAction::Kind::kTranslate);
}

TEST(ExplorationPlanner, RandomIsDeterministicForASeedWithStepsInRange) {
  const auto run = [](uint64_t seed) {
    ExplorationPlanner planner(ExplorationPolicy::kRandom, params(), {0, 0}, seed);
    Eigen::Vector3d pose(0, 0, 0);
    std::vector<Eigen::Vector2d> targets;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector2d before = pivot_of(pose, 1.0);
      const ExplorationAction a = planner.next_action(pose);
      if (a.kind == ExplorationAction::Kind::kTranslate) {
        const double len = (a.target - before).norm();
        EXPECT_GE(len, params().random_step_min_m - 1e-9);
        EXPECT_LE(len, params().random_step_max_m + 1e-9);
        targets.push_back(a.target);
      }
      pose = apply_action(a, pose, 1.0);
    }
    return targets;
  };
  const auto a = run(7), b = run(7), c = run(8);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]);
  EXPECT_NE(a.front(), c.front());
  EXPECT_GT(a.size(), 60u);
}

TEST(ExplorationPlanner, RefusesBadParametersNamingThem) {
  ExplorationParams p = params();
  p.step_m = 0.0;
  try {
    ExplorationPlanner(ExplorationPolicy::kStar, p, {0, 0}, 1);
    ADD_FAILURE() << "a zero step was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("step_m"), std::string::npos) << e.what();
  }
  p = params();
  p.random_step_max_m = 0.05;
  try {
    p.validate();
    ADD_FAILURE() << "max below min was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("random_step_max_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ExplorationPlanner(ExplorationPolicy::kStar, params(), {NAN, 0}, 1),
               std::invalid_argument);
}

TEST(SafetyBumper, AnActionTowardsAWallPointIsUnsafeAndAwayFromItSafe) {
  SafetyBumper bumper(100, 0.4, 1.0, 0.15, 0.1);
  ExplorationAction forward;
  forward.kind = ExplorationAction::Kind::kTranslate;
  forward.translate_m = 0.5;
  // Nothing seen: safe.
  EXPECT_TRUE(bumper.check(forward, {0, 0, 0}).safe);
  // A wall 0.8 m ahead of the front wheel, as object points in the robot frame.
  std::vector<estimation::ObjectPoint> wall;
  for (int i = -5; i <= 5; ++i) {
    estimation::ObjectPoint p;
    p.position = {0.8, 0.1 * i};
    wall.push_back(p);
  }
  bumper.add(wall, {0, 0, 0});
  EXPECT_EQ(bumper.size(), 11);
  // Seen from one viewpoint only: not confirmed, not an obstacle yet.
  EXPECT_TRUE(bumper.check(forward, {0, 0, 0}).safe);
  EXPECT_FALSE(bumper.confirmed(0));
  // The same wall seen again after 0.2 m forward (0.6 m ahead then) confirms it.
  for (auto& p : wall) p.position.x() -= 0.2;
  bumper.add(wall, {0.2, 0, 0});
  EXPECT_TRUE(bumper.confirmed(0));
  const SafetyCheck ahead = bumper.check(forward, {0, 0, 0});
  EXPECT_FALSE(ahead.safe);
  EXPECT_NEAR(ahead.clearance_m, 0.3, 1e-9);
  forward.translate_m = 0.3;  // stops 0.5 m short
  EXPECT_TRUE(bumper.check(forward, {0, 0, 0}).safe);
  forward.translate_m = -1.0;  // reversing away
  EXPECT_TRUE(bumper.check(forward, {0, 0, 0}).safe);
  // Points seen from another pose land in the world frame: the same wall seen from (0, 0)
  // facing +y is at y = 0.8.
  SafetyBumper turned(100, 0.4, 1.0, 0.15, 0.1);
  for (int i = -5; i <= 5; ++i) turned.add_world({0.1 * i, 0.8}, {0.0, 0.0});
  for (int i = -5; i <= 5; ++i) turned.add_world({0.1 * i, 0.8}, {0.0, -0.5});
  // A lone point beside the path, seen once: a stereo mismatch does not stop the robot.
  turned.add_world({0.3, 0.1}, {0.0, 0.0});
  forward.translate_m = 0.5;
  EXPECT_TRUE(turned.check(forward, {0, 0, 0}).safe);
  EXPECT_FALSE(turned.check(forward, {0, 0, M_PI / 2.0}).safe);
}

TEST(SafetyBumper, ARotationSweepsTheFrontWheelsArcAboutTheRearAxle) {
  SafetyBumper bumper(10, 0.3, 1.0, 0.15, 0.1);
  // The front wheel at (0, 0) facing +x: the pivot at (-1, 0); a left quarter turn takes the
  // front wheel to (-1, 1) along the unit arc, passing (-1 + cos 45, sin 45).
  const Eigen::Vector2d p(-1.0 + std::cos(M_PI / 4.0) * 1.1, std::sin(M_PI / 4.0) * 1.1);
  bumper.add_world(p, {0.0, 0.0});
  bumper.add_world(p + Eigen::Vector2d(0.02, 0.0), {-1.0, 0.0});
  ExplorationAction rot;
  rot.kind = ExplorationAction::Kind::kRotate;
  rot.rotate_rad = M_PI / 2.0;
  const SafetyCheck left = bumper.check(rot, {0, 0, 0});
  EXPECT_FALSE(left.safe);
  EXPECT_NEAR(left.clearance_m, 0.1, 0.01);
  rot.rotate_rad = -M_PI / 2.0;  // the other way: the point stays 1.1 m from the pivot behind
  EXPECT_TRUE(bumper.check(rot, {0, 0, 0}).safe);
}

TEST(SafetyBumper, KeepsTheLatestPointsAndRefusesBadSizes) {
  SafetyBumper bumper(3, 0.2, 1.0, 1.5, 0.1);
  for (int i = 0; i < 5; ++i) bumper.add_world({10.0 + i, 0.0}, {0.0, i % 2 == 0 ? 1.0 : 0.0});
  EXPECT_EQ(bumper.size(), 3);
  bumper.add_world({NAN, 0.0}, {0.0, 0.0});
  EXPECT_EQ(bumper.size(), 3);
  ExplorationAction stay;
  stay.kind = ExplorationAction::Kind::kTranslate;
  stay.translate_m = 0.0;
  const SafetyCheck c = bumper.check(stay, {0, 0, 0});
  EXPECT_NEAR(c.clearance_m, 12.0, 1e-9) << "points 10 and 11 were overwritten";
  try {
    SafetyBumper(0, 0.2, 1.0, 0.15, 0.1);
    ADD_FAILURE() << "capacity 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("capacity"), std::string::npos) << e.what();
  }
  try {
    SafetyBumper(10, -1.0, 1.0, 0.15, 0.1);
    ADD_FAILURE() << "a negative margin accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("margin"), std::string::npos) << e.what();
  }
  try {
    SafetyBumper(10, 0.2, 1.0, 0.0, 0.1);
    ADD_FAILURE() << "a zero support distance accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("support"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::planning
