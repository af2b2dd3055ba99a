// The planning thread: requests posted and results taken without blocking, the newest
// request wins, and shutdown while planning is clean (run under TSan: label concurrency).
#include "planning/planner_worker.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <thread>

#include "test_worlds.hpp"

namespace scooter::planning {
namespace {

std::shared_ptr<const GridMap> room_grid() {
  estimation::ObjectMap map(test::map_params());
  test::add_box(map, {0, 0}, {12, 8});
  test::add_box(map, {5.0, 2.5}, {7.0, 5.5});
  return std::make_shared<const GridMap>(test::build_grid(map));
}

PlanResult wait_for(PlannerWorker& worker, uint64_t want, uint64_t* got) {
  PlanResult out;
  out.path.reserve(256);
  for (int i = 0; i < 6000; ++i) {  // up to a minute on a busy machine
    uint64_t id = 0;
    if (worker.try_take(out, &id) && id >= want) {
      *got = id;
      return out;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ADD_FAILURE() << "no answer to request " << want;
  return out;
}

TEST(PlannerWorker, AnswersARequestPostedWithoutBlocking) {
  PlannerWorker worker(room_grid(), PlannerParams{});
  PlanResult none;
  EXPECT_FALSE(worker.try_take(none));
  const uint64_t id = worker.post({1.5, 4.0, 0.0}, {10.5, 4.0, 0.0});
  uint64_t got = 0;
  const PlanResult r = wait_for(worker, id, &got);
  EXPECT_EQ(got, id);
  EXPECT_TRUE(r.ok()) << plan_status_name(r.status);
  EXPECT_GT(r.path.length(), 9.0);
  EXPECT_FALSE(worker.busy());
}

TEST(PlannerWorker, NewestRequestWinsAndFailuresComeBackNamed) {
  PlannerWorker worker(room_grid(), PlannerParams{});
  uint64_t last = 0;
  for (int i = 0; i < 20; ++i) last = worker.post({1.5, 4.0, 0.0}, {10.5, 2.0 + 0.1 * i, 0.0});
  uint64_t got = 0;
  PlanResult r = wait_for(worker, last, &got);
  EXPECT_EQ(got, last);
  EXPECT_TRUE(r.ok());
  EXPECT_NEAR(r.path.end_pose().y, 2.0 + 0.1 * 19, 1e-6);
  const uint64_t bad = worker.post({1.5, 4.0, 0.0}, {5.0, 4.0, std::nullopt});
  r = wait_for(worker, bad, &got);
  EXPECT_EQ(r.status, PlanStatus::kGoalInObstacle);
}

TEST(PlannerWorker, ShutsDownCleanlyWhilePlanning) {
  for (int i = 0; i < 3; ++i) {
    PlannerWorker worker(room_grid(), PlannerParams{});
    worker.post({1.5, 4.0, 0.0}, {10.5, 4.0, 0.0});
  }
  SUCCEED();
}

}  // namespace
}  // namespace scooter::planning
