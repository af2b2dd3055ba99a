#include "rt/log.hpp"

#include <gtest/gtest.h>

namespace scooter::rt {
namespace {

constexpr int64_t kSecond = 1'000'000'000;

TEST(RateLimiter, LetsTheFirstThroughThenOncePerIntervalWithTheCount) {
  RateLimiter limiter(kSecond);
  auto first = limiter.allow(0);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(*first, 1u);
  for (int i = 1; i < 20; ++i) EXPECT_FALSE(limiter.allow(i * kSecond / 20).has_value());
  auto second = limiter.allow(kSecond);
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(*second, 20u);  // 19 suppressed + this one
  EXPECT_EQ(limiter.total(), 21u);
}

TEST(RateLimiter, QuietPeriodDoesNotCarryOverCounts) {
  RateLimiter limiter(kSecond);
  ASSERT_TRUE(limiter.allow(0));
  auto later = limiter.allow(10 * kSecond);
  ASSERT_TRUE(later.has_value());
  EXPECT_EQ(*later, 1u);
}

TEST(LogLevel, ParsesKnownNamesAndRejectsOthers) {
  EXPECT_EQ(parse_log_level("debug"), spdlog::level::debug);
  EXPECT_EQ(parse_log_level("warn"), spdlog::level::warn);
  EXPECT_EQ(parse_log_level("error"), spdlog::level::err);
  EXPECT_FALSE(parse_log_level("loud").has_value());
  EXPECT_FALSE(parse_log_level("").has_value());
}

TEST(Journal, StderrIsNotTheJournalWithoutJournalStream) {
  unsetenv("JOURNAL_STREAM");
  EXPECT_FALSE(stderr_is_journal());
  setenv("JOURNAL_STREAM", "1:2", 1);
  EXPECT_FALSE(stderr_is_journal());
  unsetenv("JOURNAL_STREAM");
}

}  // namespace
}  // namespace scooter::rt
