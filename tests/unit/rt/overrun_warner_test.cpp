// Overrun warnings: one per interval at most, naming what overran, with the counts held
// back in between carried into the next warning; silence when nothing grew.
#include "rt/overrun_warner.hpp"

#include <gtest/gtest.h>

#include <string>

#include "rt/clock.hpp"
#include "rt/executive.hpp"

namespace scooter::rt {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kSecond = 1000 * kMs;

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(OverrunWarner, WarnsAtMostOncePerIntervalWithTheCountsInBetween) {
  VirtualClock clock;
  ExecutiveOptions options;
  options.period_ns = 50 * kMs;
  options.cycle_budget_ns = 40 * kMs;
  Executive executive(clock, options);
  bool slow = false;
  executive.add_stage({"stereo", 15 * kMs}, [&](const Deadline&) {
    if (slow) clock.advance(60 * kMs);
  });
  executive.add_stage({"localize", 5 * kMs}, [](const Deadline&) {});
  executive.add_stage({"actuate", 1 * kMs, true}, [](const Deadline&) {});
  OverrunWarner warner(kSecond);

  executive.run_once();
  EXPECT_EQ(warner.check(executive.stats(), clock.now_ns()), "");  // baseline
  executive.run_once();
  EXPECT_EQ(warner.check(executive.stats(), clock.now_ns()), "");  // nothing grew

  slow = true;
  executive.run_once();
  const std::string first = warner.check(executive.stats(), clock.now_ns());
  EXPECT_TRUE(contains(first, "1 deadline miss(es), 1 period(s) skipped")) << first;
  EXPECT_TRUE(contains(first, "stage 'stereo' over its 15.0 ms budget 1 time(s) (max 60.0 ms)"))
      << first;
  EXPECT_TRUE(contains(first, "stage 'localize' skipped 1 time(s)")) << first;
  EXPECT_FALSE(contains(first, "actuate")) << first;

  // Two more overruns within the second: held back, then reported together.
  executive.run_once();
  EXPECT_EQ(warner.check(executive.stats(), clock.now_ns()), "");
  executive.run_once();
  EXPECT_EQ(warner.check(executive.stats(), clock.now_ns()), "");
  slow = false;
  for (int i = 0; i < 20; ++i) executive.run_once();
  const std::string second = warner.check(executive.stats(), clock.now_ns());
  EXPECT_TRUE(contains(second, "2 deadline miss(es)")) << second;
  EXPECT_TRUE(contains(second, "stage 'stereo' over its 15.0 ms budget 2 time(s)")) << second;

  for (int i = 0; i < 40; ++i) executive.run_once();
  EXPECT_EQ(warner.check(executive.stats(), clock.now_ns()), "");  // a quiet 2 s
}

}  // namespace
}  // namespace scooter::rt
