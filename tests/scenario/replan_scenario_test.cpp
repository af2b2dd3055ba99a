// Replanning in repeat (issue 7 item 2): the scooter is pushed off its path partway, as by a
// person or a skid; the daemon, told the truth (so the test is about replanning, not about
// relocalization), plans again from where it is and still arrives.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "app/daemon.hpp"
#include "config/loader.hpp"
#include "sim/scooter_sim/lockstep.hpp"
#include "sim/world.hpp"

namespace scooter::sim {
namespace {

std::string source_dir() {
  const char* dir = std::getenv("SCOOTER_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

struct Push {
  double after_progress_m = 0.0;  // of the path being followed
  double left_m = 0.0;            // sideways, + to the left of the heading
  double before_end_m = -1.0;     // >= 0: instead, once this little of the path remains
};

LockstepResult run_pushed(const Push& push) {
  const config::Config config = config::load_config(source_dir() + "/config/sim.toml");
  const World world = load_world(source_dir() + "/sim/worlds/partition.toml");
  LockstepOptions options;
  options.scenario = Scenario::kTeachRepeat;
  options.seed = 1;
  bool pushed = false;
  options.repeat_disturbance = [&](double, Plant& plant, app::Daemon& daemon) {
    if (pushed || daemon.repeat_path() == nullptr) return;
    const planning::FollowerOutput& f = daemon.follower_output();
    if (push.before_end_m >= 0.0 ? f.remaining_m > push.before_end_m
                                 : f.progress_m < push.after_progress_m) {
      return;
    }
    pushed = true;
    Pose2 p = plant.pose();
    p.x -= push.left_m * std::sin(p.theta);
    p.y += push.left_m * std::cos(p.theta);
    plant.place(p);
    estimation::PoseEstimate estimate = daemon.robot_state().pose();
    const double theta = estimate.mean(2);
    estimate.mean(0) -= push.left_m * std::sin(theta);
    estimate.mean(1) += push.left_m * std::cos(theta);
    daemon.set_pose(estimate);
  };
  LockstepResult r = run_lockstep(world, config, options, nullptr);
  EXPECT_TRUE(pushed) << "the repeat run never got to the push";
  return r;
}

TEST(ReplanScenario, APushOffThePathIsAnsweredWithANewPlanAndTheGoalIsStillReached) {
  const LockstepResult r = run_pushed({1.5, 0.7});
  const PhaseResult& rp = r.repeat;
  ASSERT_TRUE(rp.ran);
  EXPECT_GE(rp.replans, 1u);
  EXPECT_EQ(rp.replans_failed, 0u);
  EXPECT_TRUE(rp.reached_goal) << (rp.faults.empty() ? "" : rp.faults.front());
  EXPECT_LE(rp.final_error_m, 0.10);
  EXPECT_EQ(rp.collisions, 0u);
}

TEST(ReplanScenario, ASmallDeviationIsSteeredOutWithoutReplanning) {
  const LockstepResult r = run_pushed({1.5, 0.2});  // below planning.replan_deviation_m
  EXPECT_EQ(r.repeat.replans, 0u);
  EXPECT_TRUE(r.repeat.reached_goal);
}

// Pushed sideways just short of the goal, the scooter cannot steer back before the path ends
// and passes the goal outside the tolerance. The run ends there, back in IDLE with the miss
// said, instead of braking in REPEAT until the operator gives up.
TEST(ReplanScenario, APathEndedOutsideTheGoalToleranceEndsTheRepeatRun) {
  Push push;
  push.before_end_m = 0.1;
  push.left_m = 0.2;  // below planning.replan_deviation_m: no replan
  const LockstepResult r = run_pushed(push);
  const PhaseResult& rp = r.repeat;
  ASSERT_TRUE(rp.ran);
  EXPECT_FALSE(rp.reached_goal);
  EXPECT_EQ(rp.replans, 0u);
  ASSERT_EQ(rp.faults.size(), 1u) << rp.faults.back();
  EXPECT_NE(rp.faults.front().find("repeat missed the goal"), std::string::npos)
      << rp.faults.front();
  EXPECT_GT(rp.final_error_m, 0.1);
  EXPECT_LT(rp.final_error_m, 0.4);
  ASSERT_FALSE(rp.trajectory.empty());
  EXPECT_EQ(rp.trajectory.back().mode, static_cast<int>(app::Mode::kIdle));
  // It ended at the path's end, not at the time cap of the run.
  EXPECT_LT(rp.duration_s, 40.0);
  EXPECT_EQ(rp.collisions, 0u);
}

}  // namespace
}  // namespace scooter::sim
