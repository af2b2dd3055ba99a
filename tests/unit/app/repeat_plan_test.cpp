// The repeat plan built from a teach result, and the daemon's refusals of a repeat it cannot
// drive: no map, a goal outside the map or on an obstacle (issue 7, bad input). Each refusal
// leaves the daemon in IDLE with the brake on.
#include "app/repeat_plan.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include "app/daemon_options.hpp"
#include "tests/unit/app/daemon_fixture.hpp"

namespace scooter::app {
namespace {

// A room 6 m x 4 m seen from a path along y = 2: walls of points every 10 cm.
estimation::MapContents room() {
  estimation::MapContents c;
  auto wall = [&](Eigen::Vector2d a, Eigen::Vector2d b) {
    const int n = static_cast<int>((b - a).norm() / 0.1);
    for (int i = 0; i <= n; ++i) {
      estimation::MapPoint p;
      p.position = a + (b - a) * (static_cast<double>(i) / n);
      p.covariance = Eigen::Matrix2d::Identity() * 1e-4;
      c.points.push_back(p);
    }
  };
  wall({0, 0}, {6, 0});
  wall({6, 0}, {6, 4});
  wall({6, 4}, {0, 4});
  wall({0, 4}, {0, 0});
  for (int i = 0; i <= 40; ++i) {
    const Eigen::Vector3d pose(1.5 + 0.1 * i, 2.0, 0.0);
    c.path.push_back({i * 100'000'000LL, pose});
    estimation::StoredViewpoint v;
    v.pose.mean = pose;
    for (uint32_t k = 0; k < c.points.size(); ++k) v.seen.push_back(k);
    c.viewpoints.push_back(v);
  }
  return c;
}

std::unique_ptr<RepeatPlan> make_plan(const estimation::MapContents& contents) {
  const DaemonOptions o;
  return std::make_unique<RepeatPlan>(contents, o.map, o.viewpoints, o.stereo, o.repeat);
}

TEST(RepeatPlan, NamesAGoalOutsideTheMapOrOnAnObstacle) {
  const auto plan = make_plan(room());
  EXPECT_STREQ(plan->goal_problem(4.5, 2.0), "");
  EXPECT_NE(std::string(plan->goal_problem(40.0, 2.0)).find("outside the map"), std::string::npos);
  EXPECT_NE(std::string(plan->goal_problem(3.0, 0.0)).find("inside an obstacle"),
            std::string::npos);
  EXPECT_NE(std::string(plan->goal_problem(std::nan(""), 2.0)).find("not finite"),
            std::string::npos);
  EXPECT_NEAR(plan->default_goal().x(), 5.5, 1e-9);
}

// Regression (lab, exploration_room, corridor worlds): stereo mismatches left map points on
// the floor where the teach run then drove; their enlarged regions cut the taught route, so
// no path was found. Where the body was during teach is free: such points are left out.
TEST(RepeatPlan, MapPointsWhereTheBodyWasDuringTeachAreLeftOut) {
  estimation::MapContents c = room();
  estimation::MapPoint phantom;
  phantom.position = Eigen::Vector2d(3.2, 2.1);  // on the taught path (y = 2), 0.1 m aside
  phantom.covariance = Eigen::Matrix2d::Identity() * 1e-4;
  c.points.push_back(phantom);
  const auto plan = make_plan(c);
  EXPECT_EQ(plan->points_in_swept_area(), 1u);
  EXPECT_GT(plan->grid().clearance(Eigen::Vector2d(3.2, 2.1)), 0.5);
  planning::Planner planner(plan->grid(), DaemonOptions{}.repeat.planner);
  const planning::PlanResult r = planner.plan({1.5, 2.0, 0.0}, {5.5, 2.0, std::nullopt});
  EXPECT_TRUE(r.ok()) << planning::plan_status_name(r.status);
  // The same point beside the route (1 m off it) is an obstacle the planner keeps clear of.
  estimation::MapContents beside = room();
  phantom.position = Eigen::Vector2d(3.2, 3.0);
  beside.points.push_back(phantom);
  const auto plan2 = make_plan(beside);
  EXPECT_EQ(plan2->points_in_swept_area(), 0u);
  EXPECT_LT(plan2->grid().clearance(Eigen::Vector2d(3.2, 3.0)), 0.06);
}

TEST(RepeatPlan, AnEmptyMapIsRefused) {
  estimation::MapContents empty;
  try {
    make_plan(empty);
    FAIL() << "an empty map made a plan";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no object points"), std::string::npos) << e.what();
  }
}

TEST(RepeatPlan, TheDaemonRefusesRepeatWithoutAMapAndBadGoalsAndStaysStopped) {
  test::DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(3);
  ASSERT_EQ(f.daemon().mode(), Mode::kIdle);
  auto ask = [&](DaemonCommand c) {
    EXPECT_TRUE(f.daemon().submit(c));
    f.cycles(1);
    CommandResult r;
    EXPECT_TRUE(f.daemon().next_result(r));
    return r;
  };
  DaemonCommand repeat;
  repeat.kind = DaemonCommand::Kind::kRepeat;
  CommandResult r = ask(repeat);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("map"), std::string::npos) << r.reason;

  ASSERT_TRUE(f.daemon().offer_repeat_plan(make_plan(room())));
  DaemonCommand go;
  go.kind = DaemonCommand::Kind::kGoto;
  go.x_m = 40.0;
  go.y_m = 2.0;
  r = ask(go);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("outside the map"), std::string::npos) << r.reason;
  go.x_m = 3.0;
  go.y_m = 4.0;
  r = ask(go);
  EXPECT_FALSE(r.accepted);
  EXPECT_NE(std::string(r.reason).find("inside an obstacle"), std::string::npos) << r.reason;
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);
  ASSERT_FALSE(f.drives.empty());
  EXPECT_TRUE(f.drives.back().brake);
  EXPECT_FALSE(f.drives.back().enable);
}

}  // namespace
}  // namespace scooter::app
