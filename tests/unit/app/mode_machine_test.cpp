#include "app/mode_machine.hpp"

#include <gtest/gtest.h>

namespace scooter::app {
namespace {

ArmingState ready() {
  return {.sensors_healthy = true, .map_valid = true, .config_valid = true};
}

ModeMachine idle() {
  ModeMachine m;
  EXPECT_TRUE(m.booted().accepted);
  return m;
}

TEST(ModeMachine, BootsIntoIdleOnlyOnce) {
  ModeMachine m;
  EXPECT_EQ(m.mode(), Mode::kBoot);
  EXPECT_FALSE(m.teach_start().accepted);
  EXPECT_TRUE(m.booted().accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
  EXPECT_FALSE(m.booted().accepted);
}

TEST(ModeMachine, TeachStartsAndStopsFromIdle) {
  ModeMachine m = idle();
  EXPECT_TRUE(m.teach_start().accepted);
  EXPECT_EQ(m.mode(), Mode::kTeach);
  EXPECT_FALSE(m.teach_start().accepted);
  EXPECT_FALSE(m.repeat_start(ready()).accepted);
  EXPECT_TRUE(m.teach_stop().accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
}

TEST(ModeMachine, RepeatNeedsEveryArmingCondition) {
  ModeMachine m = idle();
  auto no_map = ready();
  no_map.map_valid = false;
  auto r = m.repeat_start(no_map);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, "no valid map loaded");
  auto sick = ready();
  sick.sensors_healthy = false;
  EXPECT_EQ(m.repeat_start(sick).reason, "sensors not healthy");
  auto bad_config = ready();
  bad_config.config_valid = false;
  EXPECT_EQ(m.repeat_start(bad_config).reason, "configuration not valid");
  EXPECT_EQ(m.mode(), Mode::kIdle);
  EXPECT_TRUE(m.repeat_start(ready()).accepted);
  EXPECT_EQ(m.mode(), Mode::kRepeat);
  EXPECT_TRUE(m.arrived().accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
  // A path ended outside the goal tolerance ends the run too; outside a run it means nothing.
  EXPECT_FALSE(m.missed_goal().accepted);
  EXPECT_TRUE(m.repeat_start(ready()).accepted);
  EXPECT_TRUE(m.missed_goal().accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
}

TEST(ModeMachine, ExploreDoesNotNeedAMap) {
  ModeMachine m = idle();
  auto no_map = ready();
  no_map.map_valid = false;
  EXPECT_TRUE(m.explore_start(no_map).accepted);
  EXPECT_EQ(m.mode(), Mode::kExplore);
  EXPECT_TRUE(m.stop().accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
}

TEST(ModeMachine, EstopLatchesUntilReleasedAndReset) {
  ModeMachine m = idle();
  ASSERT_TRUE(m.repeat_start(ready()).accepted);
  m.estop(true);
  EXPECT_EQ(m.mode(), Mode::kEstop);
  HealthFlags healthy;
  EXPECT_EQ(m.reset(healthy, true).reason, "e-stop still asserted");
  EXPECT_FALSE(m.stop().accepted);
  EXPECT_EQ(m.mode(), Mode::kEstop);
  m.estop(false);
  EXPECT_EQ(m.mode(), Mode::kEstop);  // released, but still latched
  EXPECT_TRUE(m.reset(healthy, false).accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
}

TEST(ModeMachine, ArmingRequiresEstopReleasedSinceLastStop) {
  ModeMachine m = idle();
  m.estop(true);
  HealthFlags healthy;
  ASSERT_FALSE(m.reset(healthy, true).accepted);
  EXPECT_FALSE(m.estop_released_since_stop());
  m.estop(false);
  EXPECT_TRUE(m.estop_released_since_stop());
  ASSERT_TRUE(m.reset(healthy, false).accepted);
  EXPECT_TRUE(m.repeat_start(ready()).accepted);
}

TEST(ModeMachine, FaultLatchesAndResetIsRefusedWhileTheCauseRemains) {
  ModeMachine m = idle();
  ASSERT_TRUE(m.repeat_start(ready()).accepted);
  m.latch_fault(Health::kCanFault);
  EXPECT_EQ(m.mode(), Mode::kFault);
  EXPECT_EQ(m.fault_cause(), Health::kCanFault);
  HealthFlags flags;
  flags.set(Health::kCanFault, true);
  auto r = m.reset(flags, false);
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, "CAN fault");
  flags.set(Health::kCanFault, false);
  EXPECT_TRUE(m.reset(flags, false).accepted);
  EXPECT_EQ(m.mode(), Mode::kIdle);
}

TEST(ModeMachine, EstopWinsOverFault) {
  ModeMachine m = idle();
  m.estop(true);
  m.latch_fault(Health::kOdometryStale);
  EXPECT_EQ(m.mode(), Mode::kEstop);
}

TEST(HealthPolicy, CanLossIsAFaultEvenWhenIdle) {
  EXPECT_EQ(action_for(Health::kCanFault, Mode::kIdle), Action::kBrakeAndLatch);
  EXPECT_EQ(action_for(Health::kOdometryStale, Mode::kTeach), Action::kBrakeAndLatch);
  EXPECT_EQ(action_for(Health::kOdometryStale, Mode::kBoot), Action::kWarn);
}

TEST(HealthPolicy, CameraLossSlowsWhileDrivingAndOnlyWarnsOtherwise) {
  EXPECT_EQ(action_for(Health::kCameraStale, Mode::kRepeat), Action::kSlow);
  EXPECT_EQ(action_for(Health::kCameraStale, Mode::kIdle), Action::kWarn);
  EXPECT_EQ(action_for(Health::kLocalization, Mode::kRepeat), Action::kBrakeAndLatch);
}

TEST(HealthPolicy, DecisionIsTheLargestActionWithItsCause) {
  HealthFlags flags;
  EXPECT_EQ(decide(flags, Mode::kRepeat).action, Action::kNone);
  EXPECT_TRUE(flags.set(Health::kCameraStale, true));
  EXPECT_FALSE(flags.set(Health::kCameraStale, true));  // no second "lost" event
  EXPECT_TRUE(flags.set(Health::kHeadStale, true));
  auto d = decide(flags, Mode::kRepeat);
  EXPECT_EQ(d.action, Action::kStop);
  EXPECT_EQ(d.cause, Health::kHeadStale);
  EXPECT_EQ(flags.heartbeat_bits(), (1u << 1) | (1u << 3));
}

}  // namespace
}  // namespace scooter::app
