// "After warm-up the loop does no heap allocation" for the daemon's own stages: the whole
// core on the virtual clock, with its CAN traffic, health checks, events and status.
#include <gtest/gtest.h>

#include "tests/support/alloc_guard.hpp"
#include "tests/unit/app/daemon_fixture.hpp"

namespace scooter::app {
namespace {

TEST(DaemonAllocation, CyclesAfterWarmUpAllocateNothing) {
  test::DaemonFixture f;
  f.daemon().request_booted();
  f.cycles(20);  // warm-up
  f.drives.reserve(1000);
  f.heartbeats.reserve(1000);
  {
    scooter::test::ExpectNoAllocations guard("daemon cycles");
    f.cycles(40);
    f.ecu_alive = false;  // faults, events, mode change
    f.cycles(10);
    f.ecu_alive = true;
    f.daemon().submit({.kind = DaemonCommand::Kind::kReset, .id = 1});
    f.cycles(10);
  }
  CommandResult r;
  ASSERT_TRUE(f.daemon().next_result(r));
  EXPECT_TRUE(r.accepted) << r.reason;
  EXPECT_EQ(f.daemon().mode(), Mode::kIdle);
  // The FAULT entry froze the black box inside the guard: that allocated nothing either.
  EXPECT_EQ(f.daemon().black_box().dumps(), 1u);
  EXPECT_NE(f.daemon().black_box().pending(), nullptr);
}

}  // namespace
}  // namespace scooter::app
