// The loop-side calls of planning allocate nothing after set-up: the follower's step and
// set_path within capacity, path projection, the replan check, and the worker's post/take.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <numbers>
#include <thread>

#include "planning/follower.hpp"
#include "planning/planner_worker.hpp"
#include "test_worlds.hpp"
#include "tests/support/alloc_guard.hpp"

namespace scooter::planning {
namespace {

TEST(PlanningAllocation, FollowerStepAndHandOverAllocateNothing) {
  estimation::ObjectMap map(test::map_params());
  test::add_box(map, {0, 0}, {12, 8});
  auto grid = std::make_shared<const GridMap>(test::build_grid(map));
  Planner planner(*grid, PlannerParams{});
  PlanResult plan = planner.plan({1.5, 2.0, 0.0}, {10.0, 6.0, std::numbers::pi / 2});
  ASSERT_TRUE(plan.ok());

  PlannerWorker worker(grid, PlannerParams{});
  PlanResult taken;
  taken.path.reserve(256);
  PathFollower follower(FollowerParams{}, 256);
  uint64_t id = 0;
  {
    scooter::test::ExpectNoAllocations guard("post and set_path");
    id = worker.post({1.5, 2.0, 0.0}, {10.0, 6.0, std::nullopt});
    ASSERT_TRUE(follower.set_path(plan.path));
  }
  Pose2 pose{1.5, 2.0, 0.0};
  {
    scooter::test::ExpectNoAllocations guard("follower cycles, projection, replan check");
    for (int i = 0; i < 200; ++i) {
      const FollowerOutput o = follower.step({pose, 0.5, 0.0, 0.05});
      const Projection pr = plan.path.project(pose.position(), o.progress_m, 0.5, 2.0);
      (void)replan_check(planner, plan.path, pr.s, pr.cross_track, ReplanParams{});
      pose = plan.path.pose_at(o.progress_m + 0.025);
    }
  }
  bool got = false;
  for (int i = 0; i < 6000 && !got; ++i) {
    {
      scooter::test::ExpectNoAllocations guard("try_take");
      uint64_t answer = 0;
      got = worker.try_take(taken, &answer) && answer == id;
    }
    if (!got) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(got);
  EXPECT_TRUE(taken.ok());
}

}  // namespace
}  // namespace scooter::planning
