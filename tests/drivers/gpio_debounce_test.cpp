// The debounce rule both GPIO backends share, and the pending-event ring's overflow.
#include "drivers/gpio_debounce.hpp"

#include <gtest/gtest.h>

#include <array>

namespace scooter::drivers {
namespace {

constexpr int64_t kMs = 1'000'000;

TEST(GpioDebounce, LevelCountsOnlyAfterHoldingForTheDebounceTime) {
  Debouncer d(10 * kMs, false, 0);
  EXPECT_FALSE(d.feed(true, 100 * kMs));
  EXPECT_FALSE(d.settle(109 * kMs));
  EXPECT_FALSE(d.level());
  const auto settled = d.settle(110 * kMs);
  ASSERT_TRUE(settled);
  EXPECT_TRUE(settled->active);
  EXPECT_EQ(settled->since_ns, 100 * kMs);
  EXPECT_TRUE(d.level());
  EXPECT_FALSE(d.settle(500 * kMs));  // once
}

TEST(GpioDebounce, AnEdgeAfterAStablePeriodReportsThatPeriodFirst) {
  Debouncer d(10 * kMs, false, 0);
  EXPECT_FALSE(d.feed(true, 100 * kMs));
  const auto settled = d.feed(false, 150 * kMs);  // the high level held 50 ms
  ASSERT_TRUE(settled);
  EXPECT_TRUE(settled->active);
  EXPECT_EQ(settled->since_ns, 100 * kMs);
  const auto released = d.settle(160 * kMs);
  ASSERT_TRUE(released);
  EXPECT_FALSE(released->active);
}

TEST(GpioDebounce, EdgesOutOfOrderAreTakenAtThePreviousEdgesTime) {
  Debouncer d(10 * kMs, false, 0);
  d.feed(true, 100 * kMs);
  d.feed(false, 90 * kMs);  // older than the previous edge
  EXPECT_EQ(d.raw_since_ns(), 100 * kMs);
  EXPECT_FALSE(d.settle(200 * kMs));  // back to the debounced level: nothing to report
}

TEST(GpioDebounce, ZeroDebounceReportsAtOnce) {
  Debouncer d(0, false, 0);
  d.feed(true, 5);
  const auto settled = d.settle(5);
  ASSERT_TRUE(settled);
  EXPECT_TRUE(settled->active);
}

TEST(GpioDebounce, FullEventQueueDropsTheOldestAndCountsIt) {
  GpioEventQueue q;
  for (size_t i = 0; i < GpioEventQueue::kCapacity + 3; ++i) {
    q.push(GpioEvent{GpioLine::kTeachButton, i % 2 == 0, static_cast<int64_t>(i)});
  }
  EXPECT_EQ(q.dropped(), 3U);
  EXPECT_EQ(q.size(), GpioEventQueue::kCapacity);
  std::array<GpioEvent, 4> out{};
  ASSERT_EQ(q.pop(out), 4U);
  EXPECT_EQ(out[0].timestamp_ns, 3);  // the three oldest are gone
  EXPECT_EQ(out[3].timestamp_ns, 6);
  EXPECT_EQ(q.size(), GpioEventQueue::kCapacity - 4);
}

}  // namespace
}  // namespace scooter::drivers
