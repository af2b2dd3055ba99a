// The planner: paths around a box and between walls, collision-free when sampled, close to
// the Dubins bound in free space, and each failure named.
#include "planning/planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "test_worlds.hpp"

namespace scooter::planning {
namespace {

constexpr double kPi = std::numbers::pi;

PlannerParams params() {
  PlannerParams p;
  p.turning_radius_m = 1.1 * min_turning_radius(1.0, 40.0 * kPi / 180.0);
  return p;
}

// A closed room [0, w] x [0, h] with walls of object points.
estimation::ObjectMap room(double w, double h) {
  estimation::ObjectMap map(test::map_params());
  test::add_wall(map, {0, 0}, {w, 0});
  test::add_wall(map, {w, 0}, {w, h});
  test::add_wall(map, {w, h}, {0, h});
  test::add_wall(map, {0, h}, {0, 0});
  return map;
}

// Every pose along the path (5 mm apart) has a free footprint with its body heading, the
// curvature stays within the turning radius, and the path is continuous in position and
// tangent.
void expect_drivable(const Planner& planner, const Path& path) {
  ASSERT_FALSE(path.empty());
  for (double s = 0.0; s <= path.length(); s += 0.005) {
    const Pose2 p = path.pose_at(s);
    const double kappa = path.curvature_at(s);
    EXPECT_LE(std::abs(kappa), 1.0 / planner.params().turning_radius_m + 1e-9);
    ASSERT_GT(planner.footprint_excess(planner.body_pose(p, kappa), s < 1.0), 0.0)
        << "collision at s = " << s << " (" << p.x << ", " << p.y << ")";
  }
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Pose2 a = path.segment(i - 1).end_pose();
    const Segment& b = path.segment(i);
    EXPECT_LT((a.position() - b.start).norm(), 1e-6) << i;
    EXPECT_LT(std::abs(std::remainder(a.heading - b.start_heading, 2 * kPi)), 1e-6) << i;
  }
}

TEST(Planner, EmptyRoomPathIsWithinFivePercentOfDubins) {
  const estimation::ObjectMap map = room(14, 10);
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const Pose2 start{2.0, 2.5, 0.0};
  for (const Pose2& goal :
       {Pose2{11.0, 7.0, kPi / 2}, Pose2{10.0, 3.0, 0.0}, Pose2{4.0, 7.0, kPi}}) {
    const PlanResult r = planner.plan(start, {goal.x, goal.y, goal.heading});
    ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
    const double dubins = dubins_shortest(start, goal, planner.params().turning_radius_m).length();
    EXPECT_LE(r.path.length(), 1.05 * dubins) << goal.x << "," << goal.y;
    EXPECT_GE(r.path.length(), dubins - 1e-6);
    const Pose2 end = r.path.end_pose();
    EXPECT_NEAR(end.x, goal.x, 1e-6);
    EXPECT_NEAR(end.y, goal.y, 1e-6);
    expect_drivable(planner, r.path);
  }
}

TEST(Planner, GoalWithoutHeadingIsReachedByANearlyStraightPath) {
  const estimation::ObjectMap map = room(14, 10);
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const PlanResult r = planner.plan({2.0, 5.0, 0.0}, {11.0, 6.0, std::nullopt});
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  const double euclid = std::hypot(9.0, 1.0);
  EXPECT_LE(r.path.length(), 1.02 * euclid);
  EXPECT_NEAR(r.path.end_pose().x, 11.0, 1e-6);
  expect_drivable(planner, r.path);
}

TEST(Planner, GoesAroundABoxCloseToTheShortestWay) {
  estimation::ObjectMap map = room(14, 10);
  test::add_box(map, {6.0, 3.0}, {8.0, 7.0});
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const PlanResult r = planner.plan({2.0, 5.0, 0.0}, {12.0, 5.0, 0.0});
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  std::printf("box: %zu expansions, %zu analytic, %.1f ms, search %.2f m, path %.2f m\n",
              r.stats.expansions, r.stats.analytic_attempts, r.stats.time_ms,
              r.stats.search_length_m, r.path.length());
  expect_drivable(planner, r.path);
  // Around a 4 m tall box from its mid-height: at least 10 m; a detour bounded well below
  // going around the room.
  EXPECT_GT(r.path.length(), 10.5);
  EXPECT_LT(r.path.length(), 14.0) << "search " << r.stats.search_length_m;
  EXPECT_LT(r.path.length(), r.stats.search_length_m + 1e-9);  // shortening never lengthens
  EXPECT_LE(r.path.size(), 12u);                               // lines and arcs, not a polyline
}

// A goal at the back of a pocket 2.4 m wide, any heading: both search directions find a
// drivable path of about the same length; the search from the goal, which meets the pocket
// first, expands fewer nodes (a count, not a time: deterministic).
TEST(Planner, GoalInAPocketIsFoundFromEitherEndAndFasterFromTheGoal) {
  estimation::ObjectMap map = room(14, 10);
  test::add_wall(map, {9.0, 10.0}, {9.0, 5.0});
  test::add_wall(map, {11.4, 10.0}, {11.4, 5.0});
  const GridMap grid = test::build_grid(map);
  PlannerParams from_goal = params();
  from_goal.search_from_goal = true;
  PlannerParams from_start = params();
  from_start.search_from_goal = false;
  Planner backward(grid, from_goal);
  Planner forward(grid, from_start);
  const Pose2 start{2.0, 2.5, 0.0};
  const Goal goal{10.2, 8.8, std::nullopt};
  const PlanResult b = backward.plan(start, goal);
  const PlanResult f = forward.plan(start, goal);
  ASSERT_TRUE(b.ok()) << plan_status_name(b.status);
  ASSERT_TRUE(f.ok()) << plan_status_name(f.status);
  std::printf("pocket: from the goal %zu expansions, %.2f m; from the start %zu, %.2f m\n",
              b.stats.expansions, b.path.length(), f.stats.expansions, f.path.length());
  expect_drivable(backward, b.path);
  expect_drivable(forward, f.path);
  EXPECT_NEAR(b.path.end_pose().x, goal.x, 1e-6);
  EXPECT_NEAR(b.path.end_pose().y, goal.y, 1e-6);
  EXPECT_NEAR(b.path.start_pose().x, start.x, 1e-6);
  EXPECT_LT(std::abs(std::remainder(b.path.start_pose().heading - start.heading, 2 * kPi)), 1e-6);
  EXPECT_LT(b.path.length(), 1.1 * f.path.length());
  EXPECT_LT(b.stats.expansions, f.stats.expansions);
}

TEST(Planner, PassesBetweenWallsThroughAGap) {
  // A wall across the room with a 1.6 m gap; the robot (0.6 m + 2 x 0.2 m) fits.
  estimation::ObjectMap map = room(14, 10);
  test::add_wall(map, {7.0, 0.0}, {7.0, 4.2});
  test::add_wall(map, {7.0, 5.8}, {7.0, 10.0});
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const PlanResult r = planner.plan({2.0, 2.0, 0.0}, {12.0, 8.0, 0.0});
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  expect_drivable(planner, r.path);
  // It crosses x = 7 inside the gap.
  bool crossed = false;
  for (double s = 0.0; s < r.path.length(); s += 0.01) {
    const Pose2 p = r.path.pose_at(s);
    if (std::abs(p.x - 7.0) < 0.01) {
      crossed = true;
      EXPECT_GT(p.y, 4.2 + 0.5);
      EXPECT_LT(p.y, 5.8 - 0.5);
    }
  }
  EXPECT_TRUE(crossed);
  // A gap narrower than w + 2a = 1.0 m: no path, named, not a hang.
  estimation::ObjectMap closed = room(14, 10);
  test::add_wall(closed, {7.0, 0.0}, {7.0, 4.6});
  test::add_wall(closed, {7.0, 5.4}, {7.0, 10.0});
  const GridMap grid2 = test::build_grid(closed);
  Planner planner2(grid2, params());
  const PlanResult none = planner2.plan({2.0, 2.0, 0.0}, {12.0, 8.0, 0.0});
  // The 2-D heuristic's relaxation lets the gap through, so the lattice search either runs
  // dry or meets its expansion limit: both are named refusals.
  EXPECT_TRUE(none.status == PlanStatus::kNoPath || none.status == PlanStatus::kLimitReached)
      << plan_status_name(none.status);
}

TEST(Planner, NamesEveryFailure) {
  estimation::ObjectMap map = room(14, 10);
  test::add_box(map, {6.0, 3.0}, {8.0, 7.0});
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  EXPECT_EQ(planner.plan({6.0, 5.0, kPi / 2}, {12, 5, std::nullopt}).status,
            PlanStatus::kStartInObstacle);
  EXPECT_EQ(planner.plan({2.0, 5.0, 0.0}, {6.0, 5.0, std::nullopt}).status,
            PlanStatus::kGoalInObstacle);
  EXPECT_EQ(planner.plan({2.0, 5.0, 0.0}, {40.0, 5.0, std::nullopt}).status,
            PlanStatus::kGoalOutsideMap);
  EXPECT_EQ(planner.plan({-30.0, 5.0, 0.0}, {12.0, 5.0, std::nullopt}).status,
            PlanStatus::kStartOutsideMap);
  EXPECT_EQ(planner.plan({std::nan(""), 5.0, 0.0}, {12.0, 5.0, std::nullopt}).status,
            PlanStatus::kInvalidInput);
  // A goal sealed off by a ring of walls: the search runs dry.
  estimation::ObjectMap sealed = room(14, 10);
  test::add_box(sealed, {9.5, 3.0}, {13.0, 7.0});
  const GridMap grid2 = test::build_grid(sealed);
  Planner p2(grid2, params());
  EXPECT_EQ(p2.plan({2.0, 5.0, 0.0}, {11.25, 5.0, std::nullopt}).status, PlanStatus::kNoPath);
  // The expansion limit stops it with its own name.
  PlannerParams tight = params();
  tight.max_expansions = 10;
  Planner p3(grid, tight);
  EXPECT_EQ(p3.plan({2.0, 5.0, 0.0}, {12.0, 5.0, std::nullopt}).status, PlanStatus::kLimitReached);
  EXPECT_STREQ(plan_status_name(PlanStatus::kGoalInObstacle), "goal_in_obstacle");
}

// Regression (lab world, seed 1, the integrating renderer): the teach run ended 0.56 m short of
// a desk with a stray map point 0.37 m to its left. A few headings keep the margin a at the
// goal, so it was not relaxed, but none of them can be reached with the margin: the search
// ended at once with no_path. Such a goal is approached without the margin, as one where no
// heading keeps it.
TEST(Planner, AGoalWhoseFreeHeadingsCannotBeReachedIsApproachedWithoutTheMargin) {
  estimation::ObjectMap map = room(14, 10);
  test::add_box(map, {11.06, 4.4}, {11.8, 6.0});  // the desk ahead of the goal
  // South of the approach (in the lab: a desk and space the teach run never saw): the
  // headings that keep the margin at the goal (70-90 deg) need room there to turn into.
  test::add_wall(map, {8.0, 3.6}, {11.06, 3.6});
  estimation::MapPoint stray;
  stray.position = {10.6, 5.63};
  stray.covariance = Eigen::Matrix2d::Identity() * 0.006 * 0.006;
  map.insert(stray);
  const GridMap grid = test::build_grid(map);
  const Pose2 start{2.0, 5.26, 0.0};
  const Goal goal{10.5, 5.26, std::nullopt};
  Planner planner(grid, params());
  // Some heading keeps the margin at the goal, the taught one (0) does not.
  double best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < 72; ++k) {
    best = std::max(best, planner.footprint_excess({goal.x, goal.y, k * 2.0 * kPi / 72}));
  }
  ASSERT_GT(best, 0.0);
  ASSERT_LE(planner.footprint_excess({goal.x, goal.y, 0.0}), 0.0);
  ASSERT_GT(planner.footprint_excess({goal.x, goal.y, 0.0}, true), 0.0);
  // With the margin everywhere there is no way to the goal.
  PlannerParams strict = params();
  strict.goal_escape_m = 0.0;
  Planner refusing(grid, strict);
  EXPECT_EQ(refusing.plan(start, goal).status, PlanStatus::kNoPath);
  // Without it near the goal there is, and it keeps the margin farther out.
  const PlanResult r = planner.plan(start, goal);
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  EXPECT_TRUE(r.stats.goal_relaxed);
  const PlannerParams& pp = planner.params();
  for (double s = 0.0; s <= r.path.length(); s += 0.01) {
    const Pose2 p = r.path.pose_at(s);
    const bool near_goal = std::hypot(p.x - goal.x, p.y - goal.y) < pp.goal_escape_m;
    ASSERT_GT(planner.footprint_excess(planner.body_pose(p, r.path.curvature_at(s)), near_goal),
              0.0)
        << "at s = " << s;
  }
  EXPECT_TRUE(planner.path_free(r.path, 0.0, r.path.length()));
  // A goal reached with the margin is not relaxed (the strict search comes first).
  const PlanResult open = planner.plan(start, {8.0, 5.26, std::nullopt});
  ASSERT_TRUE(open.ok());
  EXPECT_FALSE(open.stats.goal_relaxed);
}

// A goal of any heading (a repeat's usual one) is reached by a turn and a straight line in free
// space, the shortest path to a point: not by the last primitives of the search from the goal,
// which turned one way and back in 0.15 m steps (replan scenario: a tricycle cannot steer that
// fast, and the path ended 0.11 m to the side of the goal).
TEST(Planner, AGoalOfAnyHeadingIsReachedByTheShortestPathToAPoint) {
  const estimation::ObjectMap map = room(14, 10);
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const double r = planner.params().turning_radius_m;
  for (const Pose2& start : {Pose2{2.0, 2.5, 0.0}, Pose2{3.0, 6.0, -0.4}, Pose2{6.0, 3.0, 1.2}}) {
    for (const Eigen::Vector2d& goal :
         {Eigen::Vector2d(11.0, 7.0), Eigen::Vector2d(10.0, 3.0), Eigen::Vector2d(9.0, 4.2)}) {
      const PlanResult res = planner.plan(start, {goal.x(), goal.y(), std::nullopt});
      ASSERT_TRUE(res.ok()) << plan_status_name(res.status);
      EXPECT_LE(res.path.length(), dubins_to_point(start, goal, r) + 0.01)
          << "from (" << start.x << ", " << start.y << ") to (" << goal.x() << ", " << goal.y()
          << ")";
    }
  }
}

TEST(Planner, StartCloserThanTheMarginMayDriveOut) {
  // Parked with the rear bumper 0.15 m from a wall: inside the margin a, clear of the wall
  // itself. The planner drives out of it; a start through the wall is refused.
  const estimation::ObjectMap map = room(14, 10);
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const PlanResult r = planner.plan({1.3, 5.0, 0.0}, {10.0, 5.0, 0.0});
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  EXPECT_EQ(planner.plan({1.1, 5.0, 0.0}, {10.0, 5.0, 0.0}).status, PlanStatus::kStartInObstacle);
}

// Regression (lab world): the goal is where the teach run stopped, 0.1 m closer to a desk
// than the margin a allows at every heading. It is approached without the margin over the
// last goal_escape_m, the rest of the path keeps it; with goal_escape_m = 0 it is refused.
TEST(Planner, AGoalInsideTheMarginIsApproachedWithoutIt) {
  estimation::ObjectMap map = room(14, 10);
  test::add_box(map, {10.3, 3.0}, {11.3, 7.0});  // the desk: the front bumper 0.05 m off it
  test::add_box(map, {9.0, 5.4}, {9.6, 6.0});    // and something beside the approach
  const GridMap grid = test::build_grid(map);
  const Pose2 start{2.0, 5.0, 0.0};
  const Goal goal{10.1, 5.0, std::nullopt};
  Planner planner(grid, params());
  const PlanResult r = planner.plan(start, goal);
  ASSERT_TRUE(r.ok()) << plan_status_name(r.status);
  EXPECT_TRUE(r.stats.goal_relaxed);
  const PlannerParams& pp = planner.params();
  for (double s = 0.0; s <= r.path.length(); s += 0.01) {
    const Pose2 p = r.path.pose_at(s);
    const bool near_goal = std::hypot(p.x - goal.x, p.y - goal.y) < pp.goal_escape_m;
    ASSERT_GT(planner.footprint_excess(planner.body_pose(p, r.path.curvature_at(s)), near_goal),
              0.0)
        << "at s = " << s;
  }
  EXPECT_TRUE(planner.path_free(r.path, 0.0, r.path.length()));
  PlannerParams strict = params();
  strict.goal_escape_m = 0.0;
  Planner refusing(grid, strict);
  EXPECT_EQ(refusing.plan(start, goal).status, PlanStatus::kGoalInObstacle);
  // The body itself never overlaps the desk: a goal that would is refused either way.
  EXPECT_EQ(planner.plan(start, {10.25, 5.0, std::nullopt}).status, PlanStatus::kGoalInObstacle);
}

// The any-heading half of the heuristic: the shortest bounded-curvature path to a point
// never exceeds the best Dubins path over final headings (it is a lower bound), and equals it
// where the point is outside both turning circles.
TEST(Planner, DubinsToAPointIsTheBestOverFinalHeadings) {
  const double r = 1.71;
  int exact = 0;
  for (int i = 0; i < 300; ++i) {
    const Pose2 p{std::fmod(i * 0.37, 6.0) - 3.0, std::fmod(i * 0.73, 6.0) - 3.0,
                  std::fmod(i * 1.31, 2 * kPi) - kPi};
    const Eigen::Vector2d q(std::fmod(i * 1.13, 8.0) - 4.0, std::fmod(i * 0.59, 8.0) - 4.0);
    double best = 1e9;
    for (int k = 0; k < 1440; ++k) {
      best = std::min(best, dubins_shortest(p, {q.x(), q.y(), k * 2 * kPi / 1440}, r).length());
    }
    const double d = dubins_to_point(p, q, r);
    ASSERT_LE(d, best + 1e-6) << i;
    const Eigen::Vector2d left(-std::sin(p.heading), std::cos(p.heading));
    if ((q - (p.position() + r * left)).norm() > r && (q - (p.position() - r * left)).norm() > r) {
      EXPECT_NEAR(d, best, 0.01) << i;  // 0.25 deg heading sampling
      ++exact;
    }
  }
  EXPECT_GT(exact, 100);
}

// segment_free skips ahead by the clearance it reads (sphere tracing); against checking every
// collision_step it must agree, and it never passes a segment whose dense check collides.
TEST(Planner, SegmentCheckSkippingAgreesWithDenseSampling) {
  estimation::ObjectMap map = room(14, 10);
  test::add_box(map, {4.0, 2.0}, {5.0, 6.0});
  test::add_box(map, {8.0, 4.0}, {10.0, 5.0});
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  const double r = planner.params().turning_radius_m;
  int disagree = 0, total = 0, passed = 0;
  for (int i = 0; i < 2000; ++i) {
    const Pose2 p{1.0 + std::fmod(i * 0.61, 12.0), 1.0 + std::fmod(i * 0.43, 8.0),
                  std::fmod(i * 0.97, 2 * kPi)};
    const int kind = i % 3;
    const double len = 0.5 + std::fmod(i * 0.29, 4.0);
    const Segment seg = kind == 0 ? Segment::line(p.position(), p.heading, len)
                                  : Segment::arc_from(p, r, (kind == 1 ? 1 : -1) * len / r);
    double cost = 0.0;
    const bool fast = planner.segment_free(seg, &cost);
    bool dense = true;
    const int n = static_cast<int>(std::ceil(seg.length / 0.005));
    for (int k = 0; k <= n && dense; ++k) {
      const double u = seg.length * k / n;
      const double e = planner.footprint_excess(planner.body_pose(seg.pose_at(u), seg.curvature()));
      dense = e > 0.0;
    }
    ++total;
    if (fast != dense) ++disagree;
    if (fast) {
      ++passed;
      EXPECT_GE(cost, seg.length - 1e-9);
      EXPECT_LE(cost, seg.length * (1.0 + planner.params().clearance_cost_weight) + 1e-9);
    }
  }
  EXPECT_GT(passed, 200);
  // Sampling every 5 cm and every 5 mm differ only where a segment grazes an obstacle.
  EXPECT_LT(disagree, total / 50) << disagree << " of " << total;
}

TEST(Replan, DeviationAndBlockedPath) {
  const estimation::ObjectMap map = room(14, 10);
  const GridMap grid = test::build_grid(map);
  Planner planner(grid, params());
  Path straight;
  straight.append(Segment::line({2.0, 5.0}, 0.0, 8.0));
  ReplanParams rp;
  EXPECT_EQ(replan_check(planner, straight, 0.0, 0.1, rp), ReplanReason::kNone);
  EXPECT_EQ(replan_check(planner, straight, 0.0, 0.6, rp), ReplanReason::kDeviation);
  // A box appears on the path (a newer grid).
  estimation::ObjectMap moved = room(14, 10);
  test::add_box(moved, {6.0, 4.5}, {6.5, 5.5});
  const GridMap grid2 = test::build_grid(moved);
  Planner planner2(grid2, params());
  EXPECT_EQ(replan_check(planner2, straight, 0.0, 0.0, rp), ReplanReason::kBlocked);
  // Beyond the lookahead it is not yet a reason.
  rp.lookahead_m = 1.0;
  EXPECT_EQ(replan_check(planner2, straight, 0.0, 0.0, rp), ReplanReason::kNone);
}

}  // namespace
}  // namespace scooter::planning
