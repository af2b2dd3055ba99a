// The executive on CLOCK_MONOTONIC: a 100 Hz loop keeps its mean period, and the
// monotonic clock's sleep returns no earlier than its deadline.
#include <gtest/gtest.h>

#include <atomic>

#include "rt/clock.hpp"
#include "rt/executive.hpp"
#include "rt/rt_setup.hpp"

namespace scooter::rt {
namespace {

constexpr int64_t kMs = 1'000'000;

TEST(MonotonicClock, SleepReturnsAtOrAfterTheDeadline) {
  MonotonicClock clock;
  const int64_t deadline = clock.now_ns() + 2 * kMs;
  clock.sleep_until_ns(deadline);
  EXPECT_GE(clock.now_ns(), deadline);
  const int64_t before = clock.now_ns();
  clock.sleep_until_ns(before - kMs);  // already past: returns at once
  EXPECT_GE(clock.now_ns(), before);
}

TEST(ExecutiveRealClock, HundredHertzLoopKeepsItsMeanPeriod) {
  // As the daemon does: SCHED_FIFO where permitted (a warning and on where not), so
  // the loop competes less with whatever else keeps this machine busy.
  RtOptions rt;
  rt.priority = 10;
  ASSERT_TRUE(apply_rt_setup(rt).ok());
  MonotonicClock clock;
  ExecutiveOptions options;
  options.period_ns = 10 * kMs;
  Executive executive(clock, options);
  std::atomic<bool> stop{false};
  int runs = 0;
  // Critical, so a wake-up later than the cycle budget on a busy machine does not skip it.
  executive.add_stage({"actuate", kMs, true}, [&](const Deadline&) {
    if (++runs == 200) stop.store(true);
  });
  EXPECT_EQ(executive.run(stop), 200u);
  const ExecutiveStats stats = executive.stats();
  EXPECT_EQ(stats.cycles, 200u);
  // Loose (+-20 %): a busy shared 2-core machine. A wake-up later than a whole period
  // drops that release time, which lengthens the mean.
  EXPECT_NEAR(stats.period.mean_ns, 10.0 * kMs, 2.0 * kMs)
      << stats.skipped_periods << " periods skipped";
  EXPECT_GE(stats.wake_latency.min_ns, 0);
}

}  // namespace
}  // namespace scooter::rt
