#include "app/daemon.hpp"

#include <gtest/gtest.h>

#include "tests/unit/app/daemon_fixture.hpp"

namespace scooter::app {
namespace {

using test::DaemonFixture;
using test::kMs;

TEST(Daemon, StaysInBootUntilStartUpIsDoneAndTheEcuIsHeard) {
  DaemonFixture f;
  f.cycles(3);
  EXPECT_EQ(f.daemon().mode(), Mode::kBoot);
  f.daemon().request_booted();
  f.cycles(1);
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);
}

TEST(Daemon, BootGivesUpWaitingForASilentEcuAndFaults) {
  DaemonFixture f;
  f.ecu_alive = false;
  f.daemon().request_booted();
  f.cycles(5);
  EXPECT_EQ(f.daemon().mode(), Mode::kBoot);
  f.cycles(20);  // past the 1 s grace
  EXPECT_EQ(f.daemon().mode(), Mode::kFault);
  EXPECT_TRUE(f.daemon().health().raised(Health::kOdometryStale));
}

TEST(Daemon, SendsBrakeEveryCycleAndHeartbeatAtTenHertz) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(40);  // 2 s at 20 Hz
  ASSERT_EQ(f.drives.size(), 40u);
  for (const auto& d : f.drives) {
    EXPECT_TRUE(d.brake);
    EXPECT_FALSE(d.enable);
    EXPECT_EQ(d.speed_m_s, 0.0);
  }
  EXPECT_EQ(f.heartbeats.size(), 20u);
  EXPECT_EQ(f.heartbeats.back().mode, drivers::HeartbeatMode::kIdle);
}

TEST(Daemon, OdometryLossLatchesFaultUntilResetAfterItReturns) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(5);
  ASSERT_EQ(f.daemon().mode(), Mode::kIdle);
  f.ecu_alive = false;
  f.cycles(2);  // 100 ms: over the 50 ms limit
  EXPECT_EQ(f.daemon().mode(), Mode::kFault);
  EXPECT_EQ(f.heartbeats.back().fault_bits & 1u, 1u);
  f.ecu_alive = true;
  f.cycles(3);
  EXPECT_EQ(f.daemon().mode(), Mode::kFault);  // latched
  ASSERT_TRUE(f.daemon().submit({.kind = DaemonCommand::Kind::kReset, .id = 7}));
  f.cycles(1);
  CommandResult r;
  ASSERT_TRUE(f.daemon().next_result(r));
  EXPECT_EQ(r.id, 7u);
  EXPECT_TRUE(r.accepted) << r.reason;
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);
}

TEST(Daemon, ResetIsRefusedWhileTheCauseRemains) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(3);
  f.hub().set_connected(false);
  f.cycles(2);
  EXPECT_EQ(f.daemon().mode(), Mode::kFault);
  f.daemon().submit({.kind = DaemonCommand::Kind::kReset, .id = 1});
  f.cycles(1);
  CommandResult r;
  ASSERT_TRUE(f.daemon().next_result(r));
  EXPECT_FALSE(r.accepted);
  EXPECT_FALSE(r.reason.empty());
  f.hub().set_connected(true);
  f.cycles(2);
  f.daemon().submit({.kind = DaemonCommand::Kind::kReset, .id = 2});
  f.cycles(1);
  ASSERT_TRUE(f.daemon().next_result(r));
  EXPECT_TRUE(r.accepted) << r.reason;
}

TEST(Daemon, ManualDrivingStartsAndEndsATeachRun) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(2);
  f.manual = true;
  f.cycles(1);
  EXPECT_EQ(f.daemon().mode(), Mode::kTeach);
  f.manual = false;
  f.cycles(1);
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);
}

TEST(Daemon, AccumulatesFrontWheelTravelAcrossTheCounterWrap) {
  DaemonFixture f;
  f.travel_m = 214748.0;  // near the int32 wrap of 0.1 mm
  f.daemon().request_booted();
  f.cycles(1);
  for (int i = 0; i < 10; ++i) {
    f.travel_m += 0.05;
    if (f.travel_m > 214748.3647) f.travel_m -= 429496.7296;
    f.cycles(1);
  }
  DaemonStatus s;
  ASSERT_TRUE(f.daemon().read_status(s));
  EXPECT_NEAR(s.travel_m, 0.5, 1e-3);
}

TEST(Daemon, TeleopDrivesOnlyWhileRequestsKeepComing) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(2);
  DaemonCommand c{.kind = DaemonCommand::Kind::kTeleop, .id = 3};
  c.speed_m_s = 0.4;
  c.timeout_ns = 300 * kMs;
  ASSERT_TRUE(f.daemon().submit(c));
  f.drives.clear();
  f.cycles(10);  // 500 ms
  ASSERT_EQ(f.drives.size(), 10u);
  EXPECT_TRUE(f.drives.front().enable);
  EXPECT_NEAR(f.drives.front().speed_m_s, 0.4, 1e-3);
  EXPECT_TRUE(f.drives.back().brake);  // the request expired: dead man
  EXPECT_EQ(f.drives.back().speed_m_s, 0.0);
}

TEST(Daemon, ReportsHealthEventsForTheLog) {
  DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(3);
  DaemonEvent e;
  while (f.daemon().next_event(e)) {
  }
  f.head_alive = false;
  f.cycles(3);
  bool lost = false;
  while (f.daemon().next_event(e)) {
    if (e.kind == DaemonEvent::Kind::kHealthLost && e.health == Health::kHeadStale) lost = true;
  }
  EXPECT_TRUE(lost);
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);  // head loss only warns while idle
}

}  // namespace
}  // namespace scooter::app
