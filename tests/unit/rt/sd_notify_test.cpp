// sd_notify through a NOTIFY_SOCKET the test binds itself: READY, WATCHDOG (only while
// healthy, every half interval) and STOPPING arrive in order; STATUS stays one line.
#include "rt/sd_notify.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "tests/unit/rt/notify_socket.hpp"

namespace scooter::rt {
namespace {

constexpr int64_t kMs = 1'000'000;

TEST(SdNotify, ReadyWatchdogAndStoppingArriveInOrder) {
  testing::NotifySocket socket(100'000);  // WATCHDOG_USEC = 100 ms
  SystemdNotifier notifier;
  ASSERT_TRUE(notifier.enabled());
  EXPECT_EQ(notifier.watchdog_interval_ns(), 100 * kMs);
  WatchdogPinger pinger(notifier);
  ASSERT_TRUE(pinger.active());

  EXPECT_GT(notifier.ready(), 0);
  // A 20 ms loop: a ping at 0, then once 50 ms (half the interval) have passed.
  int pings = 0;
  for (int64_t t = 0; t <= 200 * kMs; t += 20 * kMs) pings += pinger.on_cycle(t, true) ? 1 : 0;
  EXPECT_GT(notifier.stopping(), 0);

  EXPECT_EQ(pings, 4);  // 0, 60, 120, 180 ms
  EXPECT_EQ(pinger.pings(), 4u);
  EXPECT_EQ(pinger.failures(), 0u);
  const std::vector<std::string> expected = {"READY=1",    "WATCHDOG=1", "WATCHDOG=1",
                                             "WATCHDOG=1", "WATCHDOG=1", "STOPPING=1"};
  EXPECT_EQ(socket.drain(), expected);
}

TEST(SdNotify, UnhealthyLoopWithholdsThePing) {
  testing::NotifySocket socket(100'000);
  SystemdNotifier notifier;
  WatchdogPinger pinger(notifier);
  EXPECT_TRUE(pinger.on_cycle(0, true));
  EXPECT_FALSE(pinger.on_cycle(60 * kMs, false));  // due, but the loop is unhealthy
  EXPECT_FALSE(pinger.on_cycle(80 * kMs, false));
  EXPECT_TRUE(pinger.on_cycle(100 * kMs, true));  // healthy again: pings at once
  EXPECT_EQ(pinger.withheld(), 2u);
  const std::vector<std::string> expected = {"WATCHDOG=1", "WATCHDOG=1"};
  EXPECT_EQ(socket.drain(), expected);
}

TEST(SdNotify, PingNeverWaitsForAFullReceiverQueue) {
  testing::NotifySocket socket(100'000);  // nobody reads it during the loop
  SystemdNotifier notifier;
  WatchdogPinger pinger(notifier);
  for (int64_t t = 0; t < 100 * 50 * kMs; t += 50 * kMs) EXPECT_TRUE(pinger.on_cycle(t, true));
  EXPECT_EQ(pinger.pings(), 100u);
  // The queue holds net.unix.max_dgram_qlen messages; the others were refused, counted.
  EXPECT_GT(pinger.failures(), 0u);
  EXPECT_EQ(socket.drain().size() + pinger.failures(), 100u);
}

TEST(SdNotify, StatusIsOneLineAndBounded) {
  testing::NotifySocket socket(0);
  SystemdNotifier notifier;
  EXPECT_EQ(notifier.watchdog_interval_ns(), 0);
  EXPECT_GT(notifier.status("mode idle\ncycles 12"), 0);
  EXPECT_GT(notifier.status(std::string(300, 'x')), 0);
  const auto messages = socket.drain();
  ASSERT_EQ(messages.size(), 2u);
  EXPECT_EQ(messages[0], "STATUS=mode idle cycles 12");
  EXPECT_EQ(messages[1], "STATUS=" + std::string(200, 'x'));
}

TEST(SdNotify, WithoutSystemdEverythingIsANoOp) {
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  SystemdNotifier notifier;
  EXPECT_FALSE(notifier.enabled());
  EXPECT_EQ(notifier.ready(), 0);
  EXPECT_EQ(notifier.watchdog(), 0);
  WatchdogPinger pinger(notifier);
  EXPECT_FALSE(pinger.active());
  EXPECT_FALSE(pinger.on_cycle(0, true));
  EXPECT_EQ(pinger.pings(), 0u);
}

}  // namespace
}  // namespace scooter::rt
