// The log-spaced latency histogram: bucket layout, exact extremes, percentiles within
// the bucket resolution.
#include "rt/histogram.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

namespace scooter::rt {
namespace {

TEST(Histogram, BucketsTileTheRangeWithoutGapsOrOverlap) {
  int64_t expected_lower = 0;
  for (int i = 0; i < Histogram::kBuckets; ++i) {
    EXPECT_EQ(Histogram::bucket_lower_ns(i), expected_lower) << "bucket " << i;
    EXPECT_EQ(Histogram::bucket_index(expected_lower), i);
    const int64_t upper = expected_lower + Histogram::bucket_width_ns(i);
    EXPECT_EQ(Histogram::bucket_index(upper - 1), i);
    // Relative width at most 1/16 above the exact range.
    if (expected_lower >= Histogram::kSubBuckets) {
      EXPECT_LE(Histogram::bucket_width_ns(i) * Histogram::kSubBuckets, expected_lower);
    }
    expected_lower = upper;
  }
  EXPECT_EQ(expected_lower, int64_t{1} << Histogram::kTopBit);
  EXPECT_EQ(Histogram::bucket_index(int64_t{1} << 40), Histogram::kBuckets - 1);
  EXPECT_EQ(Histogram::bucket_index(-5), 0);
}

TEST(Histogram, EmptyGivesZeros) {
  Histogram h;
  const LatencySummary s = h.summary();
  EXPECT_EQ(s.count, 0u);
  EXPECT_EQ(s.p99_ns, 0);
  EXPECT_EQ(s.max_ns, 0);
}

TEST(Histogram, SmallValuesAreExact) {
  Histogram h;
  for (int64_t v : {3, 7, 7, 9}) h.record(v);
  EXPECT_EQ(h.min_ns(), 3);
  EXPECT_EQ(h.max_ns(), 9);
  EXPECT_EQ(h.percentile_ns(0.5), 7);
  EXPECT_EQ(h.percentile_ns(1.0), 9);
  EXPECT_EQ(h.percentile_ns(0.0), 3);
  EXPECT_DOUBLE_EQ(h.mean_ns(), 6.5);
}

TEST(Histogram, PercentilesOfAWideDistributionAreWithinTheBucketResolution) {
  std::mt19937_64 rng(42);
  std::lognormal_distribution<double> dist(11.0, 1.5);  // around 60 us, spread over decades
  std::vector<int64_t> values;
  Histogram h;
  for (int i = 0; i < 100000; ++i) {
    const auto v = static_cast<int64_t>(dist(rng));
    values.push_back(v);
    h.record(v);
  }
  std::sort(values.begin(), values.end());
  for (double q : {0.5, 0.9, 0.99, 0.999}) {
    const auto exact = static_cast<double>(
        values[static_cast<size_t>(q * static_cast<double>(values.size())) - 1]);
    EXPECT_NEAR(static_cast<double>(h.percentile_ns(q)), exact, exact / 16.0) << "q " << q;
  }
  EXPECT_EQ(h.min_ns(), values.front());
  EXPECT_EQ(h.max_ns(), values.back());
  EXPECT_EQ(h.count(), values.size());
}

TEST(Histogram, StandardDeviationMatchesTheDefinition) {
  Histogram h;
  for (int64_t v : {1000, 2000, 3000, 4000}) h.record(v);
  EXPECT_NEAR(h.stddev_ns(), 1290.99, 0.01);  // sample standard deviation
  h.reset();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.stddev_ns(), 0.0);
}

}  // namespace
}  // namespace scooter::rt
